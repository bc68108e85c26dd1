"""Assembling the bundle: one Python file the Robotarium server runs.

Layout of the file (every part keeps its original line structure):

1. a header comment: source experiment, API generation, scenario hash, and a
   map of bundle lines to original files;
2. the experiment's ``from __future__`` imports, hoisted (they must come first);
3. the bootstrap (:mod:`submission.bootstrap`), verbatim;
4. one ``_rmpp_bundle_module(...)`` call per embedded ``rmpp`` module, its
   source verbatim inside a raw string;
5. the scenario as JSON, registered with ``rmpp.scenario.register_embedded``;
6. the experiment's code, with ``rps_compat`` rewritten to ``rps`` and the API
   generation's names.
"""

from __future__ import annotations

import ast
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rmpp.errors import BundleError
from submission import bootstrap
from submission.imports import ModuleSource
from submission.rewrite import Api

_BOOTSTRAP_SOURCE = Path(bootstrap.__file__).read_text(encoding="utf-8")


def string_literal(text: str) -> str:
    """A triple-quoted literal whose value is exactly ``text``, as readable as possible.

    Prefers a raw string (the text appears verbatim, so the bundle reads like the
    original file); falls back to an escaped one that still keeps one line per
    line.  The result is verified by evaluating it back.
    """
    for quote in ("'''", '"""'):
        lit = f"r{quote}{text}{quote}"
        if quote not in text and not text.endswith("\\"):
            try:
                if ast.literal_eval(lit) == text:
                    return lit
            except (SyntaxError, ValueError):
                pass
    escaped = "".join(_escape_char(ch) for ch in text).replace("'''", "\\'\\'\\'")
    lit = f"'''{escaped}'''"
    if ast.literal_eval(lit) != text:  # pragma: no cover - would be a bug here
        raise BundleError("internal error: cannot embed a source as a string literal")
    return lit


def _escape_char(ch: str) -> str:
    if ch == "\\":
        return "\\\\"
    if ch in "\n\t" or (ch.isprintable() and ch != "\x7f"):
        return ch
    return ch.encode("unicode_escape").decode("ascii")


def hoist_future_imports(source: str, tree: ast.Module) -> tuple[str, list[str]]:
    """Remove ``from __future__`` imports (keeping the line count); return them."""
    lines = source.split("\n")
    futures: list[str] = []
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module == "__future__":
            futures.append(ast.get_source_segment(source, node) or "")
            for ln in range(node.lineno, (node.end_lineno or node.lineno) + 1):
                lines[ln - 1] = "# (moved to the top of the bundle)" if ln == node.lineno else ""
    return "\n".join(lines), [f.replace("\n", " ") for f in futures]


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass
class BundleText:
    """The assembled file and where its parts are.

    Attributes
    ----------
    text:
        The whole bundle.
    spans:
        ``[(first line, last line, original file)]`` of each embedded part.
    """

    text: str
    spans: list[tuple[int, int, str]] = field(default_factory=list)


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []

    @property
    def next_line(self) -> int:
        return len(self.lines) + 1

    def add(self, text: str) -> int:
        """Append ``text`` (one or more lines); return its first line number."""
        first = self.next_line
        self.lines.extend(text.split("\n"))
        return first


def assemble(
    *,
    experiment_display: str,
    experiment_code: str,
    futures: list[str],
    modules: list[ModuleSource],
    module_sources: dict[str, str],
    api: Api,
    scenario_name: str | None,
    scenario_data: dict | None,
    scenario_sha: str | None,
    header_notes: list[str],
    libraries: Sequence[str] = (),
) -> BundleText:
    """Lay out the bundle (see the module docstring).

    ``module_sources`` maps module name to its (already rewritten) source text.
    The header's line map is computed in a first pass and the file rebuilt, so
    every recorded line number is final.
    """
    header_len = 0
    for _ in range(3):  # the header length depends on the map it contains
        w = _Writer()
        spans: list[tuple[int, int, str]] = []
        w.lines = [""] * header_len
        for fut in futures:
            w.add(fut)
        w.add("# " + "=" * 70 + "\n# Bundle bootstrap (submission/bootstrap.py)\n# " + "=" * 70)
        boot = _BOOTSTRAP_SOURCE.rstrip("\n")
        first = w.add(boot)
        spans.append((first, first + boot.count("\n"), "submission/bootstrap.py"))
        w.add(f"\n_rmpp_bundle_install({api!r})\n")
        for mod in modules:
            src = module_sources[mod.name]
            if not src.endswith("\n"):
                src += "\n"
            w.add("# " + "=" * 70 + f"\n# module {mod.name}  ({mod.relpath})\n# " + "=" * 70)
            opener = (
                f"_rmpp_bundle_module({mod.name!r}, {mod.relpath!r}, "
                f"{mod.is_package!r}, {w.next_line + 1}, "
            )
            lit = string_literal("\n" + src)
            # The literal opens on this line; the source's first line is the next one.
            w.add(opener + lit + ")")
            spans.append((w.next_line - 1 - src.count("\n"), w.next_line - 2, mod.relpath))
        if scenario_data is not None:
            w.add(
                "# " + "=" * 70 + f"\n# scenario {scenario_name}  (sha256 {scenario_sha})\n"
                "# " + "=" * 70
            )
            payload = json.dumps(scenario_data, indent=1, sort_keys=True, allow_nan=False)
            first = w.next_line
            w.add(
                "import json as _rmpp_bundle_json  # noqa: E402\n"
                "import rmpp.scenario as _rmpp_bundle_scenario  # noqa: E402\n\n"
                f"_rmpp_bundle_scenario.register_embedded({scenario_name!r}, "
                f"_rmpp_bundle_json.loads({string_literal(payload)}))\n"
                "del _rmpp_bundle_json, _rmpp_bundle_scenario"
            )
            spans.append((first, w.next_line - 1, f"scenario {scenario_name} (embedded)"))
        w.add("# " + "=" * 70 + f"\n# experiment  ({experiment_display})\n# " + "=" * 70)
        code = experiment_code.rstrip("\n")
        first = w.next_line + 1
        last = first + code.count("\n")
        w.add(f"_rmpp_bundle_spans.append(({first}, {last}, {experiment_display!r}))")
        w.add(code)
        spans.append((first, last, experiment_display))
        header = _header(
            experiment_display, api, scenario_name, scenario_sha, spans, header_notes, libraries
        )
        if len(header) == header_len:
            w.lines[:header_len] = header
            return BundleText("\n".join(w.lines) + "\n", spans)
        header_len = len(header)
    raise BundleError("internal error: the bundle header did not settle")  # pragma: no cover


def _header(
    experiment: str,
    api: Api,
    scenario: str | None,
    sha: str | None,
    spans: list[tuple[int, int, str]],
    notes: list[str],
    libraries: Sequence[str],
) -> list[str]:
    out = [
        "# Robotarium upload bundle, generated by `python -m submission` (rmpp).",
        f"# Experiment: {experiment}    API generation: {api}",
        f"# Scenario: {scenario or '(none)'}" + (f"  sha256 {sha}" if sha else ""),
        "# Upload this one file and tick it as the main file. Besides the Python 3.10",
        "# standard library it imports only the server's rps and: "
        + (", ".join(libraries) or "(nothing else)"),
        "# Map of bundle lines to original files (tracebacks also print this map):",
    ]
    out += [f"#   lines {a:>6}-{b:<6} {rel}" for a, b, rel in spans]
    out += [f"# note: {n}" for n in notes]
    out.append("# ruff: noqa")
    return out
