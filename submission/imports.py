"""The import graph of an experiment and the allowed-library check.

An experiment script imports ``rps_compat`` (rewritten to the server's ``rps``),
``rmpp`` modules (embedded in the bundle, found transitively through the AST
import graph: nothing else is embedded), the standard library and the server's
third-party libraries.  Everything else makes the bundle fail on the server, so
it is a :class:`~rmpp.errors.BundleError` here.

Rules for an import of a module the server does not have:

* inside ``try: ... except ImportError`` (or ``ModuleNotFoundError``,
  ``Exception``): allowed anywhere, it degrades on the server as written;
* a solver package (``highspy``, ``osqp``, ``cvxpy``) imported inside a function
  of an embedded ``rmpp`` module: allowed, because the bundle forces the MILP
  backend to ``scipy`` (``RMPP_MILP_BACKEND=scipy``) so that function never runs,
  and the verification run blocks those imports to prove it;
* anything else (module level, or the experiment itself): rejected.
"""

from __future__ import annotations

import ast
import importlib.util
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from rmpp.errors import BundleError
from submission.libraries import SOLVER_PACKAGES, module_origin

_GUARD_EXCEPTIONS = frozenset({"ImportError", "ModuleNotFoundError", "Exception", "BaseException"})


@dataclass(frozen=True)
class ImportRecord:
    """One imported module as written in one file.

    Attributes
    ----------
    module:
        Absolute dotted module name (relative imports resolved).
    names:
        For ``from module import a, b``: ``("a", "b")``; ``()`` for ``import module``.
    lineno, col:
        Position of the statement (1-based line, 0-based column).
    in_function:
        The statement is inside a function body (runs only when called).
    guarded:
        The statement is inside ``try`` with an ``except ImportError`` handler.
    """

    module: str
    names: tuple[str, ...]
    lineno: int
    col: int
    in_function: bool
    guarded: bool

    @property
    def top(self) -> str:
        return self.module.split(".", 1)[0]


def _handler_names(handler: ast.ExceptHandler) -> set[str]:
    if handler.type is None:
        return {"BaseException"}
    nodes = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    out = set()
    for node in nodes:
        if isinstance(node, ast.Name):
            out.add(node.id)
        elif isinstance(node, ast.Attribute):
            out.add(node.attr)
    return out


def resolve_relative(module: str | None, level: int, package: str) -> str:
    """Absolute name of ``from <level dots><module> import ...`` inside ``package``."""
    if level == 0:
        return module or ""
    parts = package.split(".") if package else []
    if level - 1 > len(parts):
        raise BundleError(f"relative import beyond the top-level package in {package!r}")
    base = parts[: len(parts) - (level - 1)]
    if module:
        base.append(module)
    return ".".join(base)


def version_test_on_310(test: ast.expr) -> bool | None:
    """Value of ``sys.version_info >= (3, 11)``-style tests on Python 3.10; None if unknown.

    Imports under ``if sys.version_info >= (3, 11):`` never run on the server, so
    ``import tomllib`` there is fine when the ``else`` branch imports ``tomli``.
    """
    import operator

    if not (isinstance(test, ast.Compare) and len(test.ops) == 1):
        return None
    left, right = test.left, test.comparators[0]
    if not (
        isinstance(left, ast.Attribute)
        and left.attr == "version_info"
        and isinstance(left.value, ast.Name)
        and left.value.id == "sys"
    ):
        return None
    try:
        bound = ast.literal_eval(right)
    except ValueError:
        return None
    if not isinstance(bound, tuple):
        return None
    ops = {ast.GtE: operator.ge, ast.Gt: operator.gt, ast.Lt: operator.lt, ast.LtE: operator.le}
    op = ops.get(type(test.ops[0]))
    return None if op is None else bool(op((3, 10, 0)[: len(bound)], bound))


def scan_imports(tree: ast.AST, package: str = "") -> list[ImportRecord]:
    """Every import statement of ``tree`` with its context.

    Parameters
    ----------
    tree:
        A parsed module.
    package:
        The package the module belongs to (``"rmpp.milp"`` for
        ``rmpp/milp/model.py``, ``"rmpp.milp"`` for ``rmpp/milp/__init__.py``),
        used to resolve relative imports; ``""`` for a script.
    """
    records: list[ImportRecord] = []

    def visit(node: ast.AST, in_function: bool, guarded: bool) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                records.append(
                    ImportRecord(alias.name, (), node.lineno, node.col_offset, in_function, guarded)
                )
            return
        if isinstance(node, ast.ImportFrom):
            name = resolve_relative(node.module, node.level, package)
            names = tuple(a.name for a in node.names)
            records.append(
                ImportRecord(name, names, node.lineno, node.col_offset, in_function, guarded)
            )
            return
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            for child in ast.iter_child_nodes(node):
                visit(child, True, guarded)
            return
        if isinstance(node, ast.If):
            on_310 = version_test_on_310(node.test)
            if on_310 is not False:
                for child in node.body:
                    visit(child, in_function, guarded)
            if on_310 is not True:
                for child in node.orelse:
                    visit(child, in_function, guarded)
            return
        if isinstance(node, ast.Try):
            catches = (
                set().union(*(_handler_names(h) for h in node.handlers))
                if (node.handlers)
                else set()
            )
            body_guarded = guarded or bool(catches & _GUARD_EXCEPTIONS)
            for child in node.body:
                visit(child, in_function, body_guarded)
            for child in [*node.handlers, *node.orelse, *node.finalbody]:
                visit(child, in_function, guarded)
            return
        for child in ast.iter_child_nodes(node):
            visit(child, in_function, guarded)

    visit(tree, False, False)
    return records


@dataclass(frozen=True)
class ModuleSource:
    """One ``rmpp`` module to embed.

    Attributes
    ----------
    name:
        Dotted module name, e.g. ``"rmpp.planner"``.
    path:
        The file it was read from.
    relpath:
        Path relative to the project root, ``"rmpp/planner.py"`` (shown in tracebacks).
    source:
        The module's text.
    is_package:
        True for ``__init__.py`` files.
    """

    name: str
    path: Path
    relpath: str
    source: str
    is_package: bool

    @property
    def package(self) -> str:
        return self.name if self.is_package else self.name.rpartition(".")[0]


def default_root() -> Path:
    """The directory holding the ``rmpp`` package in this installation."""
    spec = importlib.util.find_spec("rmpp")
    if spec is None or not spec.submodule_search_locations:
        raise BundleError("the rmpp package is not importable here; cannot bundle")
    return Path(next(iter(spec.submodule_search_locations))).resolve().parent


def _locate(name: str, root: Path) -> tuple[Path, bool] | None:
    base = root.joinpath(*name.split("."))
    if (base / "__init__.py").is_file():
        return base / "__init__.py", True
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py"), False
    return None


def parse_file(source: str, display: str) -> ast.Module:
    """Parse ``source`` with the grammar of Python 3.10, naming ``display`` on failure."""
    try:
        return ast.parse(source, filename=display, feature_version=(3, 10))
    except SyntaxError as exc:
        error = exc
    # Newer syntax that this interpreter knows: name the construct and its own line.
    try:
        newer = ast.parse(source, filename=display)
    except SyntaxError:
        newer = None
    if newer is not None:
        from submission.checks import check_python_310

        check_python_310(newer, display)
    raise BundleError(
        f"{display}, line {error.lineno}: does not parse as Python 3.10 (the Robotarium "
        f"server's version): {error.msg}"
    )


@dataclass
class ImportGraph:
    """The experiment's imports and the ``rmpp`` modules it needs.

    Attributes
    ----------
    script_imports:
        The experiment's own import records.
    modules:
        ``{name: ModuleSource}`` of every embedded ``rmpp`` module, parents first.
    imports:
        ``{display name: records}`` for the script (key ``"<experiment>"``) and
        each embedded module.
    edges:
        ``{module: set of rmpp modules it imports}`` ("<experiment>" for the script).
    trees:
        ``{module name: parsed AST}`` of the embedded modules.
    """

    script_imports: list[ImportRecord]
    modules: dict[str, ModuleSource] = field(default_factory=dict)
    imports: dict[str, list[ImportRecord]] = field(default_factory=dict)
    edges: dict[str, set[str]] = field(default_factory=dict)
    trees: dict[str, ast.Module] = field(default_factory=dict)

    def rps_compat_imports(self) -> Iterable[tuple[str, ImportRecord]]:
        for owner, recs in self.imports.items():
            for rec in recs:
                if rec.top == "rps_compat":
                    yield owner, rec


def _rmpp_targets(rec: ImportRecord, root: Path) -> list[str]:
    """The rmpp modules a record loads: the module, and submodules named in ``from``."""
    out = [rec.module]
    for name in rec.names:
        if name != "*" and _locate(f"{rec.module}.{name}", root) is not None:
            out.append(f"{rec.module}.{name}")
    return out


def build_graph(
    script_tree: ast.Module, *, root: Path | None = None, script_name: str = "<experiment>"
) -> ImportGraph:
    """Collect every ``rmpp`` module reachable from the script's imports.

    Function-level imports count (they run when the function is called); parent
    packages are embedded with their children because Python imports them first.
    """
    root = default_root() if root is None else root
    script_imports = scan_imports(script_tree)
    graph = ImportGraph(script_imports=script_imports)
    graph.imports[script_name] = script_imports
    todo: list[tuple[str, str, ImportRecord | None]] = []

    def want(owner: str, rec: ImportRecord) -> None:
        if rec.top != "rmpp":
            return
        for target in _rmpp_targets(rec, root):
            graph.edges.setdefault(owner, set()).add(target)
            todo.append((target, owner, rec))

    for imp in script_imports:
        want(script_name, imp)
    while todo:
        name, owner, rec = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            sub = ".".join(parts[:i])
            if sub in graph.modules:
                continue
            found = _locate(sub, root)
            if found is None:
                where = f"{owner}, line {rec.lineno}" if rec is not None else owner
                raise BundleError(
                    f"{where}: imports {name!r}, but there is no such module under {root / 'rmpp'}"
                )
            path, is_pkg = found
            source = path.read_text(encoding="utf-8")
            relpath = path.relative_to(root).as_posix()
            mod = ModuleSource(sub, path, relpath, source, is_pkg)
            tree = parse_file(source, relpath)
            graph.modules[sub] = mod
            graph.trees[sub] = tree
            recs = scan_imports(tree, mod.package)
            graph.imports[sub] = recs
            graph.edges.setdefault(sub, set())
            for r in recs:
                want(sub, r)
    # Parents before children, so the listing in the bundle reads top-down.
    graph.modules = dict(sorted(graph.modules.items(), key=lambda kv: kv[0].split(".")))
    return graph


def server_libraries(graph: ImportGraph) -> list[str]:
    """Top-level third-party modules the bundle imports unconditionally (all on the server)."""
    return sorted(
        {
            rec.top
            for recs in graph.imports.values()
            for rec in recs
            if not rec.guarded and module_origin(rec.top) == "server"
        }
    )


def check_libraries(graph: ImportGraph, script_name: str = "<experiment>") -> list[str]:
    """Reject imports the server cannot satisfy; return notes on tolerated ones.

    Raises
    ------
    BundleError
        Naming the file, line and module of the first forbidden import, and why.
    """
    notes: list[str] = []
    for owner, recs in graph.imports.items():
        display = owner if owner == script_name else graph.modules[owner].relpath
        for rec in recs:
            origin = module_origin(rec.top)
            if origin != "missing":
                continue
            where = f"{display}, line {rec.lineno}"
            if rec.guarded:
                notes.append(
                    f"{where}: optional import of {rec.module!r} (absent on the "
                    "server; guarded by except ImportError)"
                )
                continue
            if rec.top in SOLVER_PACKAGES and rec.in_function and owner != script_name:
                notes.append(
                    f"{where}: lazy import of solver {rec.module!r} (unreachable: "
                    "the bundle forces the scipy MILP backend)"
                )
                continue
            why = (
                (
                    "it is a solver the server does not have; use scipy.optimize.milp "
                    "(the planner's scipy backend)"
                )
                if rec.top in SOLVER_PACKAGES
                else (
                    "it is neither in the Robotarium server's library list nor in the "
                    "Python 3.10 standard library"
                )
            )
            raise BundleError(f"{where}: imports {rec.module!r}, but {why}.")
    return notes
