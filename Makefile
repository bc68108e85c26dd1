# Two entry points: `make demo` (the full mission, headless, outputs in out/demo)
# and `make test` (ruff + mypy + the whole pytest suite). Both build .venv on first use.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lint typecheck bench docs system-deps clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,eval]'
	touch $(STAMP)

# Debian's `lbt` is the external LTL oracle of the test suite; install it when
# we are allowed to (root with apt), otherwise the oracle tests say they skip.
system-deps:
	@command -v lbt >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq lbt) >/dev/null; \
	  else echo "note: lbt not installed (needs root + apt); its oracle tests will skip"; fi; }

demo: $(STAMP)
	MPLBACKEND=Agg $(PY) -m rmpp run experiments/large_mission/scenario.toml --out out/demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The annotations are checked, not only written ([tool.mypy] in pyproject.toml).
typecheck: $(STAMP)
	$(PY) -m mypy

# One worker per core (pytest-xdist); worksteal keeps both busy to the end, since
# a few end-to-end tests take far longer than the rest; the 15 slowest are listed at
# the end, so the suite's time stays in view.
test: $(STAMP) system-deps lint typecheck
	MPLBACKEND=Agg $(PY) -m pytest -n auto --dist worksteal --durations=15

# The API reference from the docstrings (Sphinx + numpydoc, the docs extra).
docs: $(STAMP)
	$(PY) -m pip install --quiet -e '.[docs]'
	MPLBACKEND=Agg $(PY) -m sphinx -W -q -b html docs/api out/docs/api
	@echo "API reference: out/docs/api/index.html"

bench: $(STAMP)
	for f in bench/bench_*.py; do MPLBACKEND=Agg $(PY) $$f || exit 1; done

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache .hypothesis
