"""The code at the top of every bundle: the embedded-module importer.

This file is copied verbatim into each bundle (between the header and the
embedded modules), so it must stay standard-library only, Python 3.10, and keep
its global names prefixed ``_rmpp_bundle`` (the experiment's code shares the
namespace).  It is also importable here so the tests can exercise it directly.

What it does, in order:

1. forces the MILP backend to ``scipy.optimize.milp`` (``RMPP_MILP_BACKEND``),
   records the targeted API generation (``RMPP_RPS_API``);
2. installs a meta-path finder over the embedded module sources.  Each module is
   compiled with the bundle's own file name and its real line numbers inside the
   bundle, so a traceback in the Robotarium's log shows the bundle line (and its
   source text), and an exception hook then maps each bundle line back to the
   original file and line (``rmpp/planner.py line 42``);
3. refuses ``rmpp`` modules the packager did not embed, with a message saying so.
"""

import importlib.abc
import importlib.machinery
import os
import sys

# Without __file__ (a runner that exec()s the text), "main.py" in the working directory
# is still the uploaded file; sys.argv[0] could be the runner and show wrong lines.
_rmpp_bundle_file = globals().get("__file__") or "main.py"
#: (first bundle line, last bundle line, original file) of every embedded part.
_rmpp_bundle_spans: list[tuple[int, int, str]] = []
#: module name -> (original file, is a package, first bundle line, source text)
_rmpp_bundle_sources: dict[str, tuple[str, bool, int, str]] = {}


def _rmpp_bundle_where(lineno):
    """``'rmpp/planner.py line 42'`` for a line of the bundle file."""
    for first, last, rel in _rmpp_bundle_spans:
        if first <= lineno <= last:
            return f"{rel} line {lineno - first + 1}"
    return "bundle bootstrap"


def _rmpp_bundle_module(name, relpath, is_package, first_line, source):
    """Register one embedded module; ``source`` starts with the newline after ``r'''``."""
    source = source[1:]
    last = first_line + source.count("\n") - 1
    _rmpp_bundle_spans.append((first_line, last, relpath))
    _rmpp_bundle_sources[name] = (relpath, is_package, first_line, source)


class _RmppBundleImporter(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds and loads the modules embedded in this file."""

    def find_spec(self, fullname, path=None, target=None):
        entry = _rmpp_bundle_sources.get(fullname)
        if entry is None:
            if fullname == "rmpp" or fullname.startswith("rmpp."):
                raise ModuleNotFoundError(
                    f"{fullname} is not embedded in this bundle: the packager embeds only "
                    "the rmpp modules the experiment's import graph reaches",
                    name=fullname,
                )
            return None
        spec = importlib.machinery.ModuleSpec(
            fullname, self, origin=_rmpp_bundle_file, is_package=entry[1]
        )
        spec.has_location = True
        return spec

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        relpath, is_package, first_line, source = _rmpp_bundle_sources[module.__name__]
        module.__file__ = _rmpp_bundle_file
        module.__bundled_from__ = relpath
        if is_package:
            module.__path__ = []
        # Padding with newlines gives the code its real line numbers in this file.
        code = compile(
            "\n" * (first_line - 1) + source, _rmpp_bundle_file, "exec", dont_inherit=True
        )
        exec(code, module.__dict__)

    def get_source(self, fullname):
        return _rmpp_bundle_sources[fullname][3]


def _rmpp_bundle_excepthook(etype, value, tb, _previous=sys.excepthook):
    _previous(etype, value, tb)
    hops = []
    while tb is not None:
        code = tb.tb_frame.f_code
        if code.co_filename == _rmpp_bundle_file:
            hops.append(
                f"  bundle line {tb.tb_lineno} ({code.co_name}) = "
                f"{_rmpp_bundle_where(tb.tb_lineno)}"
            )
        tb = tb.tb_next
    if hops:
        print(
            "Bundle lines in this traceback, in the original files:",
            *hops,
            sep="\n",
            file=sys.stderr,
        )


def _rmpp_bundle_install(api):
    # The server has no highspy; forcing the backend keeps the local-only branches dead.
    os.environ["RMPP_MILP_BACKEND"] = "scipy"
    os.environ["RMPP_RPS_API"] = api
    sys.meta_path.insert(0, _RmppBundleImporter())
    sys.excepthook = _rmpp_bundle_excepthook
