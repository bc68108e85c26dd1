"""The planning MILP (``docs/method.md`` section 3): model, backends, result record.

``build_model`` turns an RMPN and a CNF goal into sparse arrays;
``solve_model`` solves them with ``highspy`` or ``scipy.optimize.milp`` and
returns a :class:`MilpResult`.  Neither backend is imported at module import.
"""

from rmpp.milp.incumbent import Incumbent, columns_inside
from rmpp.milp.model import (
    MilpModel,
    ModelStructure,
    build_model,
    jp_tangents,
    log_weights,
    model_structure_key,
)
from rmpp.milp.result import MilpResult, MilpStatus
from rmpp.milp.solve import BACKEND_ENV, resolve_backend, solve_model

__all__ = [
    "BACKEND_ENV",
    "Incumbent",
    "MilpModel",
    "MilpResult",
    "MilpStatus",
    "ModelStructure",
    "build_model",
    "columns_inside",
    "jp_tangents",
    "log_weights",
    "model_structure_key",
    "resolve_backend",
    "solve_model",
]
