"""Which Robotarium API generation a script is written for, read from the script itself.

The evidence comes in three tiers; the first tier in which exactly one
generation has evidence decides (a tier with evidence for both is skipped):

1. the constructor call: ``Robotarium(...)`` with positional arguments is v1
   (v2 takes keywords only); one with a v2-only keyword (``skip_initialization``,
   ``use_distance_sensors``, ``obstacles``, ``show_*``) is v2;
2. the end-of-script report: ``r.call_at_scripts_end()`` is v1, ``r.debug()``
   (no arguments, so ``logger.debug("...")`` does not count) is v2;
3. names only one generation has: its utility functions (``create_uni_to_si_dynamics``,
   ``create_single_integrator_barrier_certificate``, ``at_pose``, ``cycle_GL`` ... v1;
   ``create_uni_to_si_mapping``, ``create_si_barrier_certificate``, ``create_at_pose``,
   ``cycleGL`` ... v2), unless the script defines the name itself (v2 examples
   define their own ``determine_marker_size``); and Robotarium members
   (``r.axes``, ``r.figure``, ``r.poses``, ``r.time_step`` ... v1; ``r._axes_handle``,
   ``r._fig``, ``r.TIME_STEP``, ``r.get_gyros()`` ... v2), read on the variables
   the script assigns a ``Robotarium(...)`` to when it has such an assignment
   (so ``fig.axes`` or ``plt.figure()`` do not count), else on any name that is
   not an imported module.

The whole module is read (functions included), from its source when there is
one (``python script.py``, ``runpy``, an import, ``exec`` of code compiled from
a file), else from its code objects (``exec`` of a string): then tier 1 and the
member names read on a known Robotarium variable are not available, the rest is.
"""

from __future__ import annotations

import ast
import dis
import linecache
import os
import sys
import types
from dataclasses import dataclass
from typing import Literal, TypeGuard

from rps_compat._star import exclusive_names

#: Keywords only the v2 constructor accepts (v1 raises TypeError on them).
V2_ONLY_KEYWORDS = frozenset(
    {
        "skip_initialization",
        "use_distance_sensors",
        "obstacles",
        "show_arena_boundaries",
        "show_robot_patches",
        "show_distance_endpoints",
        "show_distance_rays",
        "show_obstacles",
    }
)
#: Robotarium members of one generation only (robotarium_api.md A2, B2, C1).
MEMBERS = {
    "v1": frozenset(
        {
            "axes",
            "figure",
            "poses",
            "velocities",
            "boundaries",
            "time_step",
            "base_length",
            "robot_diameter",
            "wheel_radius",
            "max_linear_velocity",
            "max_angular_velocity",
            "max_wheel_velocity",
            "collision_diameter",
            "collision_offset",
        }
    ),
    "v2": frozenset(
        {
            "_axes_handle",
            "_fig",
            "_poses",
            "_velocities",
            "TIME_STEP",
            "BOUNDARIES",
            "BASE_LENGTH",
            "ROBOT_DIAMETER",
            "WHEEL_RADIUS",
            "MAX_LINEAR_VELOCITY",
            "MAX_ANGULAR_VELOCITY",
            "MAX_WHEEL_VELOCITY",
            "COLLISION_DIAMETER",
            "COLLISION_OFFSET",
            "initialize",
            "robot_colormap",
            "get_distances",
            "get_distance_endpoints",
            "get_encoders",
            "get_accelerations",
            "get_gyros",
            "get_magnetic_fields",
            "get_orientations",
        }
    ),
}
FUNCTIONS = exclusive_names()
_TIERS = ("constructor", "report", "names")


@dataclass(frozen=True)
class Evidence:
    """What one script shows: per tier, the v1 and v2 clues (as they read in the script)."""

    where: str
    clues: dict[str, dict[str, tuple[str, ...]]]

    @property
    def verdict(self) -> Literal["v1", "v2"] | None:
        """``'v1'``/``'v2'`` from the first tier with evidence for one generation only."""
        for tier in _TIERS:
            v1, v2 = self.clues[tier]["v1"], self.clues[tier]["v2"]
            if v1 and not v2:
                return "v1"
            if v2 and not v1:
                return "v2"
        return None

    def summary(self) -> str:
        """The clues in one line, for warnings and error hints."""
        parts = []
        for gen in ("v1", "v2"):
            clues = [c for tier in _TIERS for c in self.clues[tier][gen]]
            if clues:
                parts.append(f"{gen}: {', '.join(sorted(set(clues))[:6])}")
        return "; ".join(parts) or "no clue either way"


class _Collector:
    def __init__(self) -> None:
        self.clues: dict[str, dict[str, set[str]]] = {t: {"v1": set(), "v2": set()} for t in _TIERS}

    def add(self, tier: str, gen: str, clue: str) -> None:
        self.clues[tier][gen].add(clue)

    def evidence(self, where: str) -> Evidence:
        return Evidence(
            where,
            {t: {g: tuple(sorted(c)) for g, c in per.items()} for t, per in self.clues.items()},
        )


def _is_robotarium_call(node: ast.AST | None) -> TypeGuard[ast.Call]:
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    return (isinstance(f, ast.Name) and f.id == "Robotarium") or (
        isinstance(f, ast.Attribute) and f.attr == "Robotarium"
    )


def from_source(tree: ast.AST, where: str) -> Evidence:
    """Evidence from a module's syntax tree (the whole module, functions included)."""
    out = _Collector()
    imported: set[str] = set()
    defined: set[str] = set()
    robotarium_vars: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                if alias.name != "*":
                    imported.add((alias.asname or alias.name).split(".")[0])
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)) and _is_robotarium_call(node.value):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            robotarium_vars.update(t.id for t in targets if isinstance(t, ast.Name))

    def on_robotarium(base: ast.AST) -> bool:
        if not isinstance(base, ast.Name):
            return not robotarium_vars  # r.x only when r is unknown; never plt.gcf().axes
        if robotarium_vars:
            return base.id in robotarium_vars
        return base.id not in imported

    for node in ast.walk(tree):
        if _is_robotarium_call(node):
            if any(not isinstance(a, ast.Starred) for a in node.args):
                out.add("constructor", "v1", "Robotarium(positional arguments)")
            for kw in node.keywords:
                if kw.arg in V2_ONLY_KEYWORDS:
                    out.add("constructor", "v2", f"Robotarium({kw.arg}=...)")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            f = node.func
            if f.attr == "debug" and not node.args and not node.keywords and on_robotarium(f.value):
                out.add("report", "v2", ".debug()")
        if isinstance(node, ast.Attribute):
            if node.attr == "call_at_scripts_end":
                out.add("report", "v1", ".call_at_scripts_end()")
            for gen in ("v1", "v2"):
                if node.attr in MEMBERS[gen] and on_robotarium(node.value):
                    out.add("names", gen, f".{node.attr}")
                if node.attr in FUNCTIONS[gen]:
                    out.add("names", gen, node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            for gen in ("v1", "v2"):
                if node.id in FUNCTIONS[gen] and node.id not in defined:
                    out.add("names", gen, node.id)
    return out.evidence(where)


_LOAD_NAME = frozenset({"LOAD_NAME", "LOAD_GLOBAL", "LOAD_FAST", "LOAD_DEREF"})
_STORE_NAME = frozenset({"STORE_NAME", "STORE_GLOBAL", "STORE_FAST", "STORE_DEREF"})
_ATTR = frozenset({"LOAD_ATTR", "LOAD_METHOD"})
_SKIP = frozenset({"CACHE", "PRECALL", "PUSH_NULL", "EXTENDED_ARG"})


def _codes(code: types.CodeType):
    yield code
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _codes(const)


def from_code(code: types.CodeType, where: str) -> Evidence:
    """Evidence from a module's code objects when no source exists (``exec`` of a string)."""
    out = _Collector()
    loaded: set[str] = set()
    stored: set[str] = set()
    imported: set[str] = set()
    for c in _codes(code):
        stored.add(c.co_name)  # functions and classes the script defines
        ins = [i for i in dis.get_instructions(c) if i.opname not in _SKIP]
        for k, i in enumerate(ins):
            if i.opname in _STORE_NAME:
                stored.add(i.argval)
                if k and ins[k - 1].opname in ("IMPORT_NAME", "IMPORT_FROM"):
                    imported.add(i.argval)
            elif i.opname in _LOAD_NAME:
                loaded.add(i.argval)
    for c in _codes(code):
        ins = [i for i in dis.get_instructions(c) if i.opname not in _SKIP]
        for k, i in enumerate(ins):
            if i.opname not in _ATTR:
                continue
            name = i.argval
            prev = ins[k - 1] if k else None
            base_ok = not (prev and prev.opname in _LOAD_NAME and prev.argval in imported)
            nxt = ins[k + 1] if k + 1 < len(ins) else None
            zero_arg_call = nxt is not None and nxt.opname.startswith("CALL") and nxt.arg == 0
            if name == "call_at_scripts_end":
                out.add("report", "v1", ".call_at_scripts_end()")
            elif name == "debug" and zero_arg_call and base_ok:
                out.add("report", "v2", ".debug()")
            for gen in ("v1", "v2"):
                if name in MEMBERS[gen] and base_ok:
                    out.add("names", gen, f".{name}")
                if name in FUNCTIONS[gen]:
                    out.add("names", gen, name)
    for gen in ("v1", "v2"):
        for name in (loaded - stored) & FUNCTIONS[gen]:
            out.add("names", gen, name)
    return out.evidence(where)


# --------------------------------------------------------------------------- frames

_cache: dict[tuple, Evidence] = {}
_kept: dict[int, types.CodeType] = {}  # code objects whose id keys _cache (ids stay unique)


def is_internal(frame: types.FrameType) -> bool:
    """Frames of rps_compat's own modules (its example scripts are scripts, not internals)."""
    name = frame.f_globals.get("__name__") or ""
    return (name == "rps_compat" or name.startswith("rps_compat.")) and not name.startswith(
        "rps_compat.examples"
    )


def is_script(frame: types.FrameType) -> bool:
    """Code run as a script (``__main__``, ``runpy.run_path``, ``exec``), not an imported module."""
    g = frame.f_globals
    return g.get("__name__") == "__main__" or g.get("__spec__") is None


def caller(frame: types.FrameType | None) -> types.FrameType | None:
    """The first frame, from ``frame`` outwards, that is not rps_compat's own code."""
    while frame is not None and is_internal(frame):
        frame = frame.f_back
    return frame


def _module_code(frame: types.FrameType) -> types.CodeType:
    """The module-level code of ``frame``'s module when it is on the stack, else ``frame``'s."""
    code = frame.f_code
    f: types.FrameType | None = frame
    while f is not None:
        if f.f_globals is frame.f_globals and f.f_code.co_name == "<module>":
            code = f.f_code
        f = f.f_back
    return code


def _source(filename: str, module_globals: dict) -> tuple[tuple, str] | None:
    """``(cache key, text)`` of a module's source, or None when it has none."""
    try:
        st = os.stat(filename)
    except (OSError, ValueError):
        st = None
    if st is not None:
        key = (filename, st.st_mtime_ns, st.st_size)
        if key in _cache:
            return key, ""
        try:
            with open(filename, "rb") as fh:
                raw = fh.read()
            return key, raw.decode("utf-8", errors="replace")
        except OSError:
            pass
    lines = linecache.getlines(filename, module_globals)  # a loader's get_source, IPython cells
    if not lines:
        return None
    text = "".join(lines)
    return (filename, hash(text)), text


def evidence_of(frame: types.FrameType) -> Evidence:
    """What the module of ``frame`` shows (cached per file version or module code object)."""
    filename = frame.f_code.co_filename
    found = _source(filename, frame.f_globals)
    if found is not None:
        key, text = found
        if key not in _cache:
            try:
                _cache[key] = from_source(ast.parse(text), filename)
            except (SyntaxError, ValueError):
                found = None
        if found is not None:
            return _cache[key]
    code = _module_code(frame)
    key = ("code", id(code))
    if key not in _cache or _kept.get(id(code)) is not code:
        _cache[key] = from_code(code, filename)
        _kept[id(code)] = code
    return _cache[key]


def main_frame_evidence() -> Evidence | None:
    """What the ``__main__`` module's source shows (None when it has none)."""
    main = sys.modules.get("__main__")
    filename = getattr(main, "__file__", None)
    if not filename:
        return None
    found = _source(filename, vars(main))
    if found is None:
        return None
    key, text = found
    if key not in _cache:
        try:
            _cache[key] = from_source(ast.parse(text), filename)
        except (SyntaxError, ValueError):
            return None
    return _cache[key]
