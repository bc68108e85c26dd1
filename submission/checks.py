"""Static checks a bundle must pass before it is written.

Each check raises :class:`~rmpp.errors.BundleError` naming the file, line and
offending code, and saying what to do instead.  What ``ast.parse(...,
feature_version=(3, 10))`` already rejects (``except*`` among others) is
reported by :func:`submission.imports.parse_file`; :func:`check_python_310`
adds what that parser lets through when it runs on a newer Python.
"""

from __future__ import annotations

import ast
from collections.abc import Collection
from pathlib import PurePosixPath

from rmpp.errors import BundleError
from submission.libraries import NEWER_STDLIB_NAMES

#: Robots the testbed accepts (robotarium_api.md part D).
MIN_ROBOTS, MAX_ROBOTS = 1, 20
#: The upload form's time slot, seconds (robotarium_api.md part D).
SLOT_S = 900.0
#: One Robotarium iteration, seconds.
ITERATION_S = 0.033

# Calls that read a file named by their first argument: attribute name -> what it is.
_PATH_READERS = {
    "load": "numpy.load",
    "loadtxt": "numpy.loadtxt",
    "genfromtxt": "numpy.genfromtxt",
    "fromfile": "numpy.fromfile",
    "memmap": "numpy.memmap",
    "imread": "imread",
    "read_csv": "pandas.read_csv",
    "read_json": "read_json",
    "read_text": "Path.read_text",
    "read_bytes": "Path.read_bytes",
    "load_movingai": "rmpp.movingai.load_movingai",
    "read_movingai": "rmpp.movingai",
    "load_map": "load_map",
}
# Calls whose first argument may name an embedded scenario (looked up by basename).
_SCENARIO_LOADERS = {"load_scenario"}
_WRITE_MODES = set("wax")


def check_python_310(tree: ast.Module, display: str) -> None:
    """Reject 3.11+ syntax and names that ``feature_version=(3, 10)`` does not catch.

    Raises
    ------
    BundleError
        For ``except*``, star-unpacking in subscripts or in ``*args`` annotations,
        and ``from typing import Self``-style names added after 3.10.
    """
    try_star = getattr(ast, "TryStar", None)
    imported_as: dict[str, str] = {}
    for node in ast.walk(tree):
        where = f"{display}, line {getattr(node, 'lineno', '?')}"
        if try_star is not None and isinstance(node, try_star):
            line = node.handlers[0].lineno if node.handlers else node.lineno
            raise BundleError(
                f"{display}, line {line}: 'except*' needs Python 3.11; the "
                "server runs 3.10 (does not parse as Python 3.10)"
            )
        if isinstance(node, ast.Subscript) and (
            isinstance(node.slice, ast.Starred)
            or (
                isinstance(node.slice, ast.Tuple)
                and any(isinstance(e, ast.Starred) for e in node.slice.elts)
            )
        ):
            raise BundleError(f"{where}: star-unpacking inside [] needs Python 3.11")
        if (
            isinstance(node, ast.arguments)
            and node.vararg is not None
            and isinstance(node.vararg.annotation, ast.Starred)
        ):
            raise BundleError(f"{where}: '*args: *Ts' needs Python 3.11")
        if (
            isinstance(node, ast.ImportFrom)
            and node.level == 0
            and node.module in (NEWER_STDLIB_NAMES)
        ):
            for alias in node.names:
                if alias.name in NEWER_STDLIB_NAMES[node.module]:
                    raise BundleError(
                        f"{where}: '{node.module}.{alias.name}' does not exist "
                        "in Python 3.10 (the server's version)"
                    )
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in NEWER_STDLIB_NAMES:
                    imported_as[alias.asname or alias.name] = alias.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and (node.value.id in imported_as)
        ):
            mod = imported_as[node.value.id]
            if node.attr in NEWER_STDLIB_NAMES[mod]:
                raise BundleError(
                    f"{display}, line {node.lineno}: '{mod}.{node.attr}' does "
                    "not exist in Python 3.10 (the server's version)"
                )


def _call_name(func: ast.expr) -> str:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return ""


def _strings(node: ast.AST) -> list[str]:
    return [
        n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    ]


def _first_arg(call: ast.Call, keyword: str) -> ast.expr | None:
    if call.args:
        return call.args[0]
    for kw in call.keywords:
        if kw.arg == keyword:
            return kw.value
    return None


def _mode(call: ast.Call, position: int) -> str | None:
    node = call.args[position] if len(call.args) > position else None
    for kw in call.keywords:
        if kw.arg == "mode":
            node = kw.value
    if node is None:
        return "r"
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    return None


def _walk_runtime(tree: ast.Module, module_level_only: bool):
    """Nodes that run: all of them for a script; outside function bodies for a module."""
    if not module_level_only:
        yield from ast.walk(tree)
        return
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                stack.append(child)


def check_file_reads(
    tree: ast.Module, display: str, embedded: Collection[str], *, module_level_only: bool = False
) -> None:
    """Reject run-time reads of files that are not embedded in the bundle.

    The server runs the bundle alone: a scenario file, a map or a CSV next to the
    experiment is not there.  ``load_scenario("<name>")`` is allowed when
    ``<name>``'s basename is embedded (the loader's registry answers it);
    writing files (``open(name, "w")``, ``np.save``) is allowed.

    Parameters
    ----------
    tree, display:
        The parsed file and its name for messages.
    embedded:
        Basenames of the embedded data files.
    module_level_only:
        For library modules: check only code that runs at import time (their
        functions read files only when the experiment asks them to, and the
        experiment's calls are what this check inspects).
    """
    for node in _walk_runtime(tree, module_level_only):
        if not isinstance(node, ast.Call):
            continue
        name = _call_name(node.func)
        where = f"{display}, line {node.lineno}"
        if name in _SCENARIO_LOADERS:
            arg = _first_arg(node, "path")
            names = [PurePosixPath(s).name for s in _strings(arg)] if arg is not None else []
            if not any(n in embedded for n in names):
                shown = names[-1] if names else ast.unparse(arg) if arg is not None else "?"
                raise BundleError(
                    f"{where}: {name}({shown!r}) reads a scenario that is not embedded in "
                    f"the bundle (embedded: {sorted(embedded) or 'none'}); pass the "
                    "scenario file's name as a string literal and give it with --scenario"
                )
            continue
        if name == "open":
            base = node.func.value if isinstance(node.func, ast.Attribute) else None
            # Path(...).open(mode) has the mode first; open(file, mode) second.
            path_method = base is not None and not (
                isinstance(base, ast.Name) and base.id in ("io", "codecs", "builtins")
            )
            mode = _mode(node, 0 if path_method else 1)
            if mode is not None and _WRITE_MODES & set(mode) and "+" not in mode:
                continue
            target = base if path_method else _first_arg(node, "file")
        elif name in _PATH_READERS:
            if (
                name == "load"
                and isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id in ("json", "pickle", "tomllib", "tomli", "yaml", "marshal")
            ):
                continue  # these read an already-open file object: open() is checked
            # Path(...).read_text() reads its receiver; a plain function of that
            # name (read_text("m.map")) is taken to read its first argument
            target = (
                node.func.value
                if name in ("read_text", "read_bytes") and isinstance(node.func, ast.Attribute)
                else _first_arg(node, "fname")
            )
        else:
            continue
        names = [PurePosixPath(s).name for s in _strings(target)] if target is not None else []
        if names and all(n in embedded for n in names[-1:]):
            continue
        shown = names[-1] if names else (ast.unparse(target) if target is not None else "?")
        raise BundleError(
            f"{where}: reads {shown!r} at run time ({ast.unparse(node.func)}), but that file "
            "is not embedded in the bundle and will not exist on the Robotarium server"
        )


def check_backend(tree: ast.Module, display: str) -> None:
    """Reject an explicit non-scipy MILP backend in the experiment (``backend="highs"``)."""
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.keyword)
            and node.arg == "backend"
            and isinstance(node.value, ast.Constant)
            and node.value.value not in ("scipy", "auto")
        ):
            raise BundleError(
                f"{display}, line {node.value.lineno}: backend={node.value.value!r} needs a "
                "solver the server does not have; use 'scipy' or 'auto' (the bundle forces "
                "scipy.optimize.milp)"
            )


def check_data_files(tree: ast.Module, display: str) -> list[str]:
    """Saved files must be plain names in the working directory; return their names.

    The Robotarium returns the files the script writes to its working directory
    as "Data Files"; a path into a sub-directory (``out/log.npz``) may not exist
    there.
    """
    savers = {"save", "savez", "savez_compressed", "savetxt", "savefig"}
    found: list[str] = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and _call_name(node.func) in savers):
            continue
        arg = _first_arg(node, "file")
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            if "/" in arg.value or "\\" in arg.value:
                raise BundleError(
                    f"{display}, line {node.lineno}: saves to {arg.value!r}; the Robotarium "
                    "returns files written to the working directory, so use a bare name "
                    f"such as {PurePosixPath(arg.value).name!r}"
                )
            found.append(arg.value)
    return found


def check_robots(n_robots: int, source: str) -> None:
    """The testbed runs 1 to 20 robots."""
    if not MIN_ROBOTS <= n_robots <= MAX_ROBOTS:
        raise BundleError(
            f"{source}: the scenario has {n_robots} robots; the Robotarium testbed runs "
            f"{MIN_ROBOTS} to {MAX_ROBOTS}"
        )


def duration_note(seconds: float | None) -> str | None:
    """A warning when the estimated duration exceeds the 15-minute slot, else None."""
    if seconds is not None and seconds > SLOT_S:
        return (
            f"estimated duration {seconds:.0f} s exceeds the Robotarium's 15-minute "
            f"({SLOT_S:.0f} s) experiment slot"
        )
    return None
