"""rps_compat: a faithful local re-implementation of the Robotarium simulator.

Module paths and names match the official ``rps`` package, so a script moves
between this simulator and the real testbed by changing ``rps_compat`` to
``rps`` in its imports (``submission`` does that rewrite for uploads).

Both API generations are served: v1 (2019-2025, the one the user guide
documents) and v2 (2026).  See :mod:`rps_compat.api` for how a script's
generation is chosen.

Modules (paths as in ``rps``): :mod:`~rps_compat.robotarium` (``Robotarium``,
v1 or v2 from the call), :mod:`~rps_compat.robotarium_abc` (``RobotariumABC``,
``ARobotarium``), ``utilities.transformations``, ``utilities.controllers``,
``utilities.misc``, ``utilities.graph``, ``utilities.barrier_certificates``,
``utilities.sensors`` (v2), ``patch_creation.gternal_patch`` (v2), and
``examples`` (scripts written like user scripts).

Reproducibility: the charger slots are drawn with Python's ``random.sample``
(as on the server), every other random draw (initial poses, the initialization
drive's waypoints, sensor noise, random graphs) from one numpy generator;
``rps_compat.seed(k)`` or ``RPS_COMPAT_SEED=k`` fixes both.

Each module's docstring lists where it differs from the original (only
defects no working script can rely on, plus the barrier QP failure line in
the end-of-script reports).
"""

from rps_compat.api import generation, seed, set_generation

__all__ = ["generation", "seed", "set_generation"]
