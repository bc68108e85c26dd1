"""Source rewrites: ``rps_compat`` -> ``rps``, and the API generation's names.

Rewrites are text edits at AST positions, not ``ast.unparse``: the bundle keeps
the author's comments, layout and line numbers, so a traceback in the
Robotarium's log points at a line the author recognises.
"""

from __future__ import annotations

import ast
import io
import tokenize
from dataclasses import dataclass
from typing import Literal

from rmpp.errors import BundleError
from rps_compat._star import server_names

Api = Literal["v1", "v2"]

#: Modules of the server's ``rps`` package, per generation (robotarium_api.md A1, B1).
RPS_MODULES: dict[str, frozenset[str]] = {
    "v1": frozenset(
        {
            "rps",
            "rps.robotarium",
            "rps.robotarium_abc",
            "rps.utilities",
            "rps.utilities.transformations",
            "rps.utilities.barrier_certificates",
            "rps.utilities.barrier_certificates2",
            "rps.utilities.controllers",
            "rps.utilities.misc",
            "rps.utilities.graph",
        }
    ),
    "v2": frozenset(
        {
            "rps",
            "rps.robotarium",
            "rps.robotarium_abc",
            "rps.utilities",
            "rps.utilities.transformations",
            "rps.utilities.barrier_certificates",
            "rps.utilities.controllers",
            "rps.utilities.misc",
            "rps.utilities.graph",
            "rps.utilities.sensors",
            "rps.patch_creation",
            "rps.patch_creation.gternal_patch",
        }
    ),
}

#: Names ``from rps.X import NAME`` finds on the server, per generation and module: its
#: own public names and what it imports itself (robotarium_api.md A1, B1 and the
#: appendix).  One table, rps_compat's (:func:`rps_compat._star.server_names`): the
#: simulator serves exactly what the packager lets a script import.  Packaging-time only:
#: nothing of rps_compat goes into a bundle (the server brings its own rps).
RPS_NAMES: dict[str, dict[str, frozenset[str]]] = {g: server_names(g) for g in ("v1", "v2")}
#: The same without the imported names: what an error message lists as the module's own.
_OWN_NAMES = {g: server_names(g, imported=False) for g in ("v1", "v2")}
#: Modules the rps modules import under a short name, reachable through ``from rps.x import``.
_INCIDENTAL = frozenset({"np", "plt", "math", "time", "random", "matplotlib", "patches"})

#: Constructor keywords only v2 accepts (v1's constructor raises TypeError on them).
V2_ONLY_KWARGS = frozenset(
    {
        "use_distance_sensors",
        "obstacles",
        "skip_initialization",
        "show_arena_boundaries",
        "show_robot_patches",
        "show_distance_endpoints",
        "show_distance_rays",
        "show_obstacles",
    }
)
#: v1's positional constructor order.
V1_POSITIONAL = ("number_of_robots", "show_figure", "sim_in_real_time", "initial_conditions")
#: Robotarium attribute names per generation (robotarium_api.md C1).
_ATTRS = {
    "v1": {"debug": "call_at_scripts_end", "_axes_handle": "axes", "_fig": "figure"},
    "v2": {"call_at_scripts_end": "debug", "axes": "_axes_handle", "figure": "_fig"},
}


#: Local-only fault injection (rps_compat.faults): a bundle must never carry it.
_FAULTS_MODULE = "rps_compat.faults"


def _fault_injection_error(display: str, lineno: int) -> BundleError:
    return BundleError(
        f"{display}, line {lineno}: uses {_FAULTS_MODULE}, the simulator's fault injection; "
        "it has no place in an upload: on the Robotarium the robots are real (and fail on "
        "their own). Remove it from the script; to test against faults locally, run the "
        "unchanged script with RPS_COMPAT_FAULTS set (docs/rps_compat.md)"
    )


@dataclass(frozen=True)
class _Edit:
    line: int  # 1-based
    start: int  # character column
    end: int
    text: str


def _char_col(lines: list[str], lineno: int, byte_col: int) -> int:
    """AST columns are UTF-8 byte offsets; edits need character offsets."""
    return len(lines[lineno - 1].encode("utf-8")[:byte_col].decode("utf-8", "replace"))


def _apply(source: str, edits: list[_Edit]) -> str:
    # Split on "\n" only: that is what the tokenizer counts (str.splitlines also
    # splits on form feeds and other separators, which would shift line numbers).
    lines = source.split("\n")
    for e in sorted(edits, key=lambda e: (e.line, e.start), reverse=True):
        s = lines[e.line - 1]
        lines[e.line - 1] = s[: e.start] + e.text + s[e.end :]
    return "\n".join(lines)


def _from_module_positions(source: str) -> dict[tuple[int, int], tuple[int, int]]:
    """``{(line, col) of a 'from' keyword: (line, col) of the module name after it}``."""
    out: dict[tuple[int, int], tuple[int, int]] = {}
    toks = [
        t
        for t in tokenize.generate_tokens(io.StringIO(source).readline)
        if t.type not in (tokenize.NL, tokenize.COMMENT)
    ]
    for i, tok in enumerate(toks[:-1]):
        if tok.type == tokenize.NAME and tok.string == "from":
            nxt = toks[i + 1]
            if nxt.type == tokenize.NAME:
                out[tok.start] = nxt.start
    return out


def rewrite_rps_compat(source: str, tree: ast.Module, *, api: Api, display: str) -> str:
    """Rewrite every ``rps_compat`` import to ``rps`` (see :func:`_rps_compat_edits`)."""
    return _apply(source, _rps_compat_edits(source, tree, api=api, display=display))


def rewrite_experiment(source: str, tree: ast.Module, *, api: Api, display: str) -> str:
    """Both rewrites in one pass (their edits can share a line)."""
    edits = _rps_compat_edits(source, tree, api=api, display=display)
    edits += _generation_edits(source, tree, api=api, display=display)
    return _apply(source, edits)


def _rps_compat_edits(source: str, tree: ast.Module, *, api: Api, display: str) -> list[_Edit]:
    """Edits rewriting every ``rps_compat`` import (and bare ``rps_compat.`` name) to ``rps``.

    Raises
    ------
    BundleError
        If a module has no counterpart in the server's ``rps`` of generation ``api``
        (e.g. ``rps_compat.api``, or ``rps.utilities.sensors`` under v1).
    """
    lines = source.split("\n")
    edits: list[_Edit] = []
    from_pos: dict[tuple[int, int], tuple[int, int]] | None = None

    def target(module: str, lineno: int) -> None:
        if module == _FAULTS_MODULE or module.startswith(_FAULTS_MODULE + "."):
            raise _fault_injection_error(display, lineno)
        mapped = "rps" + module[len("rps_compat") :]
        if mapped not in RPS_MODULES[api]:
            raise BundleError(
                f"{display}, line {lineno}: imports {module!r}, which has no counterpart "
                f"{mapped!r} in the Robotarium's {api} rps package; "
                "the server only has " + ", ".join(sorted(RPS_MODULES[api]))
            )

    def check_names(node: ast.ImportFrom, module: str) -> None:
        mapped = "rps" + module[len("rps_compat") :]
        known = RPS_NAMES[api].get(mapped)
        if known is None:
            return
        other = "v1" if api == "v2" else "v2"
        for alias in node.names:
            name = alias.name
            if name == "*" or name in known or name in _INCIDENTAL:
                continue
            hint = f" (it is the {other} name)" if name in RPS_NAMES[other].get(mapped, ()) else ""
            raise BundleError(
                f"{display}, line {node.lineno}: the Robotarium's {api} {mapped} has no "
                f"{name!r}{hint}; it has " + ", ".join(sorted(_OWN_NAMES[api][mapped]))
            )

    def edit_at(lineno: int, byte_col: int) -> None:
        col = _char_col(lines, lineno, byte_col)
        if lines[lineno - 1][col : col + 10] != "rps_compat":
            raise BundleError(
                f"{display}, line {lineno}: cannot locate 'rps_compat' to "
                "rewrite (unusual formatting of the import)"
            )
        edits.append(_Edit(lineno, col, col + 10, "rps"))

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "rps_compat" or alias.name.startswith("rps_compat."):
                    target(alias.name, node.lineno)
                    edit_at(alias.lineno, alias.col_offset)
        elif (
            isinstance(node, ast.ImportFrom)
            and node.level == 0
            and node.module
            and (node.module == "rps_compat" or node.module.startswith("rps_compat."))
        ):
            target(node.module, node.lineno)
            check_names(node, node.module)
            if node.module == "rps_compat":
                for alias in node.names:
                    if alias.name == "faults":
                        raise _fault_injection_error(display, node.lineno)
                    if alias.name == "*" or f"rps.{alias.name}" not in RPS_MODULES[api]:
                        raise BundleError(
                            f"{display}, line {node.lineno}: 'from rps_compat import "
                            f"{alias.name}' has no counterpart in the server's rps package"
                        )
            if from_pos is None:
                from_pos = _from_module_positions(source)
            byte_line = lines[node.lineno - 1].encode("utf-8")
            key = (node.lineno, len(byte_line[: node.col_offset].decode("utf-8")))
            if key not in from_pos:
                raise BundleError(
                    f"{display}, line {node.lineno}: cannot locate the module "
                    "name of this import to rewrite"
                )
            mline, mcol = from_pos[key]
            edits.append(_Edit(mline, mcol, mcol + 10, "rps"))
        elif (
            isinstance(node, ast.Attribute)
            and node.attr == "faults"
            and isinstance(node.value, ast.Name)
            and node.value.id == "rps_compat"
        ):
            raise _fault_injection_error(
                display, node.lineno
            )  # import rps_compat; rps_compat.faults
        elif isinstance(node, ast.Name) and node.id == "rps_compat":
            edit_at(node.lineno, node.col_offset)
    return edits


def _robotarium_names(tree: ast.Module) -> set[str]:
    """Names assigned from a ``Robotarium(...)`` call (``r = robotarium.Robotarium(...)``)."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and isinstance(node.value, ast.Call):
            func = node.value.func
            fname = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if fname != "Robotarium":
                continue
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(t.id for t in targets if isinstance(t, ast.Name))
    return names


def rewrite_generation(source: str, tree: ast.Module, *, api: Api, display: str) -> str:
    """Use generation ``api``'s names (see :func:`_generation_edits`)."""
    return _apply(source, _generation_edits(source, tree, api=api, display=display))


def _generation_edits(source: str, tree: ast.Module, *, api: Api, display: str) -> list[_Edit]:
    """Edits using generation ``api``'s end-of-script call, axes names and constructor form.

    Only attributes of names bound to a ``Robotarium(...)`` call are renamed, so
    ``fig.axes`` or ``logging.debug(...)`` are left alone.  Under v2, positional
    constructor arguments become keywords (v2 is keyword-only); under v1 a
    v2-only keyword is an error (v1 raises TypeError on it).
    """
    lines = source.split("\n")
    edits: list[_Edit] = []
    robots = _robotarium_names(tree)
    renames = _ATTRS[api]
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and (node.value.id in robots and node.attr in renames)
        ):
            # The attribute name is the last len(attr) characters of the node.
            # ast.parse sets the end positions on every expression node.
            assert node.end_lineno is not None and node.end_col_offset is not None
            end = _char_col(lines, node.end_lineno, node.end_col_offset)
            edits.append(_Edit(node.end_lineno, end - len(node.attr), end, renames[node.attr]))
        elif isinstance(node, ast.Call):
            func = node.func
            fname = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if fname != "Robotarium":
                continue
            if api == "v1":
                for kw in node.keywords:
                    if kw.arg in V2_ONLY_KWARGS:
                        raise BundleError(
                            f"{display}, line {kw.value.lineno}: Robotarium keyword "
                            f"{kw.arg!r} exists only in the v2 API; drop it for --api v1"
                        )
            else:
                if len(node.args) > len(V1_POSITIONAL) or any(
                    isinstance(a, ast.Starred) for a in node.args
                ):
                    raise BundleError(
                        f"{display}, line {node.lineno}: cannot turn this "
                        "Robotarium(...) call into v2 keywords"
                    )
                for name, arg in zip(V1_POSITIONAL, node.args):
                    col = _char_col(lines, arg.lineno, arg.col_offset)
                    edits.append(_Edit(arg.lineno, col, col, f"{name}="))
    return edits
