"""rmpp: probabilistic, specification-driven multi-robot missions.

Robot Motion Petri Nets planned with a MILP (HiGHS), Boolean and LTL missions,
a Banker's-algorithm supervisor, dynamic replanning, and the runtime that drives
the missions on the Robotarium (or on :mod:`rps_compat`, its local simulator).
"""

__version__ = "0.1.0"
