"""What ``from rps.<module> import *`` gives a script, per API generation.

No official ``rps`` module defines ``__all__``, so a star import hands the script
every public top-level name of the module: its own functions *and* the names it
imports itself (``np``, ``plt``, ``math``, ...). Scripts rely on that (``np``
after ``from rps.utilities.misc import *`` with no numpy import of their own).
The tables below are ``robotarium_api.md`` A1/B1 (public names) and its appendix
"what a star import brings" (top-level imports), per module and generation; they
are the single source of these facts (:func:`server_names` gives the packager the
names a script may import from each server module).

Each ``rps_compat`` module answers ``__all__`` through a module ``__getattr__``
(:func:`module_getattr`): the names of the generation the *importing* script
shows (:mod:`rps_compat._detect`; ``RPS_COMPAT_API`` / ``set_generation`` win),
or both generations' names when it shows nothing (a superset, so such a script
still finds every name). Imported names the ``rps_compat`` module does not hold
itself (``plt`` in ``misc``, ``comb`` in the barrier module, ...) are resolved on
first access from :data:`SOURCES`, so no module gains an import cycle or a heavy
import for them. cvxopt's names (``matrix``, ``qp``, ...) are left out: the
re-implementation does not use cvxopt and it may be absent.
"""

from __future__ import annotations

import importlib
import sys

_TF_V1 = (
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_to_si_dynamics",
)
_TF_V2 = (
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_to_si_mapping",
)

#: The official modules' own public names (robotarium_api.md A1, B1).
PUBLIC: dict[str, dict[str, tuple[str, ...]]] = {
    "robotarium": {"v1": ("Robotarium",), "v2": ("Robotarium",)},
    "robotarium_abc": {"v1": ("RobotariumABC",), "v2": ("ARobotarium",)},
    "utilities.transformations": {"v1": _TF_V1, "v2": _TF_V2},
    "utilities.barrier_certificates": {
        "v1": (
            "create_single_integrator_barrier_certificate",
            "create_single_integrator_barrier_certificate_with_boundary",
            "create_single_integrator_barrier_certificate2",
            "create_unicycle_barrier_certificate",
            "create_unicycle_barrier_certificate_with_boundary",
            "create_unicycle_barrier_certificate2",
            "create_unicycle_differential_drive_barrier_certificate",
            "create_unicycle_differential_drive_barrier_certificate_with_boundary",
        ),
        "v2": (
            "create_si_barrier_certificate",
            "create_si_barrier_certificate_with_boundary",
            "create_uni_barrier_certificate",
            "create_uni_barrier_certificate_with_boundary",
        ),
    },
    "utilities.controllers": {
        "v1": (
            "create_si_position_controller",
            "create_clf_unicycle_position_controller",
            "create_clf_unicycle_pose_controller",
            "create_hybrid_unicycle_pose_controller",
        ),
        "v2": (
            "create_si_position_controller",
            "create_uni_position_controller",
            "create_pose_controller_clf",
            "create_pose_controller_hybrid",
            "create_pose_parking_controller_clf",
            "create_pose_parking_controller_hybrid",
        ),
    },
    "utilities.misc": {
        "v1": (
            "generate_initial_conditions",
            "at_pose",
            "at_position",
            "determine_marker_size",
            "determine_font_size",
        ),
        "v2": (
            "determine_font_size",
            "generate_initial_poses",
            "generate_random_poses",
            "generate_random_positions",
            "create_at_pose",
            "create_at_position",
            "rotation_matrix",
            "unique_filename",
        ),
    },
    "utilities.graph": {
        "v1": (
            "cycle_GL",
            "lineGL",
            "completeGL",
            "random_connectedGL",
            "randomGL",
            "topological_neighbors",
            "delta_disk_neighbors",
        ),
        "v2": (
            "completeGL",
            "cycleGL",
            "lineGL",
            "random_connectedGL",
            "randomGL",
            "delta_disk_neighbors",
            "topological_neighbors",
        ),
    },
    "utilities.sensors": {
        "v1": (),  # no such module in v1
        "v2": ("simulate_distance_sensors", "simulate_distance_sensors_without_robots"),
    },
    "patch_creation.gternal_patch": {
        "v1": (),
        "v2": ("GTERNALPatchData", "gternal_patch", "GTERNALRobotPatch"),
    },
}

#: Names a script may import by name that no star import brings: a private helper
#: one official example uses, and the module rps_compat does not mirror
#: (``barrier_certificates2`` needs quadprog; robotarium_api.md A1).
NAMED_ONLY: dict[str, dict[str, tuple[str, ...]]] = {
    "utilities.barrier_certificates": {"v1": (), "v2": ("_solve_qp",)},
    "utilities.barrier_certificates2": {"v1": ("create_robust_barriers",), "v2": ()},
}

_ABC_V1 = ("time", "math", "ABC", "abstractmethod", "np", "plt", "patches", "misc")

#: Names the official modules import at top level (the appendix of robotarium_api.md).
IMPORTED: dict[str, dict[str, tuple[str, ...]]] = {
    "robotarium": {
        # v1: `from rps.robotarium_abc import *` brings the abc module's names too.
        "v1": ("math", "time", "np", "plt", "patches", "RobotariumABC", *_ABC_V1),
        # v2: the appendix lists these and "further rps.utilities names" it does not name.
        "v2": (
            "time",
            "np",
            "NDArray",
            "ARobotarium",
            "generate_random_poses",
            "generate_initial_poses",
            "create_at_pose",
            "determine_font_size",
            "create_uni_barrier_certificate",
            "create_pose_controller_hybrid",
        ),
    },
    "robotarium_abc": {
        "v1": _ABC_V1,
        "v2": (
            "math",
            "ABC",
            "abstractmethod",
            "Optional",
            "np",
            "NDArray",
            "plt",
            "patches",
            "Line2D",
            "gternal_patch",
            "GTERNALRobotPatch",
        ),
    },
    "utilities.barrier_certificates": {
        # cvxopt's matrix/dot/qp/options/sparse left out (see the module docstring).
        "v1": ("itertools", "np", "comb", *_TF_V1),
        # "the transformation names it imports": the unicycle certificates use both maps.
        "v2": ("warnings", "math", "np", "create_si_to_uni_mapping", "create_uni_to_si_mapping"),
    },
    "utilities.controllers": {"v1": ("np", *_TF_V1), "v2": ("np", *_TF_V2)},
    "utilities.graph": {"v1": ("np",), "v2": ("np",)},
    "utilities.misc": {
        "v1": ("np", "plt"),
        "v2": ("np", "NDArray", "datetime", "random", "ARobotarium"),
    },
    "utilities.transformations": {"v1": ("np",), "v2": ("np",)},
    "utilities.sensors": {"v1": (), "v2": ("np", "NDArray")},
}

_TF = "rps_compat.utilities.transformations"
#: Where an imported name comes from: (module, attribute or None for the module itself).
SOURCES: dict[str, tuple[str, str | None]] = {
    "np": ("numpy", None),
    "plt": ("matplotlib.pyplot", None),
    "patches": ("matplotlib.patches", None),
    "Line2D": ("matplotlib.lines", "Line2D"),
    "NDArray": ("numpy.typing", "NDArray"),
    "ABC": ("abc", "ABC"),
    "abstractmethod": ("abc", "abstractmethod"),
    "Optional": ("typing", "Optional"),
    "math": ("math", None),
    "time": ("time", None),
    "random": ("random", None),
    "datetime": ("datetime", None),
    "itertools": ("itertools", None),
    "warnings": ("warnings", None),
    "comb": ("scipy.special", "comb"),
    "misc": ("rps_compat.utilities.misc", None),
    "RobotariumABC": ("rps_compat.robotarium_abc", "RobotariumABC"),
    "ARobotarium": ("rps_compat.robotarium_abc", "ARobotarium"),
    "gternal_patch": ("rps_compat.patch_creation.gternal_patch", "gternal_patch"),
    "GTERNALRobotPatch": ("rps_compat.patch_creation.gternal_patch", "GTERNALRobotPatch"),
    "generate_random_poses": ("rps_compat.utilities.misc", "generate_random_poses"),
    "generate_initial_poses": ("rps_compat.utilities.misc", "generate_initial_poses"),
    "create_at_pose": ("rps_compat.utilities.misc", "create_at_pose"),
    "determine_font_size": ("rps_compat.utilities.misc", "determine_font_size"),
    "create_uni_barrier_certificate": (
        "rps_compat.utilities.barrier_certificates",
        "create_uni_barrier_certificate",
    ),
    "create_pose_controller_hybrid": (
        "rps_compat.utilities.controllers",
        "create_pose_controller_hybrid",
    ),
    **{name: (_TF, name) for name in (*_TF_V1, *_TF_V2)},
}


def _key(module_name: str) -> str:
    return module_name.removeprefix("rps_compat.").removeprefix("rps.")


def star_names(module_name: str, gen: str | None) -> list[str]:
    """The names ``from <module> import *`` binds under ``gen`` (``None``: both generations)."""
    key = _key(module_name)
    gens = (gen,) if gen else ("v1", "v2")
    names: dict[str, None] = {}  # ordered, no duplicates
    for g in gens:
        for table in (PUBLIC, IMPORTED):
            names.update(dict.fromkeys(table.get(key, {}).get(g, ())))
    return list(names)


def server_names(gen: str, *, imported: bool = True) -> dict[str, frozenset[str]]:
    """What ``from rps.<module> import NAME`` finds on the server under ``gen``.

    Keyed by the full module name (``"rps.utilities.misc"``); modules the
    generation lacks are left out.  ``imported=False``: the module's own names
    (public ones and :data:`NAMED_ONLY`), without what it imports itself.  This
    is the one table the packager (``submission.rewrite``) checks scripts against.
    """
    out: dict[str, frozenset[str]] = {}
    tables = (PUBLIC, NAMED_ONLY, IMPORTED) if imported else (PUBLIC, NAMED_ONLY)
    for key in dict.fromkeys([*PUBLIC, *NAMED_ONLY]):
        names = frozenset(n for t in tables for n in t.get(key, {}).get(gen, ()))
        own = any(t.get(key, {}).get(gen) for t in (PUBLIC, NAMED_ONLY))
        if own:  # a module with no name of its own does not exist in this generation
            out[f"rps.{key}"] = names
    return out


def exclusive_names() -> dict[str, frozenset[str]]:
    """Public names of the utility and Robotarium modules that exist in one generation only."""
    both = {g: {n for per in PUBLIC.values() for n in per[g]} for g in ("v1", "v2")}
    return {"v1": frozenset(both["v1"] - both["v2"]), "v2": frozenset(both["v2"] - both["v1"])}


def module_getattr(module_name: str, name: str, depth: int = 2):
    """Body of the ``__getattr__`` of an ``rps_compat`` module that mirrors ``rps``.

    ``__all__`` is computed for the frame that asks (``depth`` frames up: the
    script executing the star import); an imported name of the official module
    is resolved from :data:`SOURCES`.
    """
    if name == "__all__":
        from rps_compat import api

        gen = api.generation_shown_by(sys._getframe(depth))
        return star_names(module_name, gen)
    key = _key(module_name)
    listed = any(name in per.get(key, {}).get(g, ()) for per in (IMPORTED,) for g in ("v1", "v2"))
    if listed and name in SOURCES:
        module, attr = SOURCES[name]
        value = importlib.import_module(module)
        return value if attr is None else getattr(value, attr)
    raise AttributeError(f"module {module_name!r} has no attribute {name!r}")
