"""rps_compat: a faithful local re-implementation of the Robotarium simulator.

Module paths and names match the official ``rps`` package, so a script moves
between this simulator and the real testbed by changing ``rps_compat`` to
``rps`` in its imports (``submission`` does that rewrite for uploads).

Both API generations are served: v1 (2019-2025, the one the user guide
documents) and v2 (2026).  See :mod:`rps_compat.api` for how a script's
generation is chosen.
"""

from rps_compat.api import generation, seed, set_generation

__all__ = ["generation", "seed", "set_generation"]
