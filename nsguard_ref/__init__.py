"""nsguard-ref: the reference implementation of the neuro-symbolic safety guard.

Each rule is derived symbolically (:mod:`nsguard_ref.derivations`), lowered to numpy, cvxpy, z3
and LaTeX (:mod:`nsguard_ref.lower`), and the executed command is the exact, certified Euclidean
projection of the proposal onto the feasible set (:mod:`nsguard_ref.projection`).
"""

from __future__ import annotations

from nsguard_ref.errors import (
    InfeasibleError,
    NsguardError,
    ParamError,
    ProjectionError,
    SceneError,
)

__version__ = "0.1.0"

__all__ = [
    "InfeasibleError",
    "NsguardError",
    "ParamError",
    "ProjectionError",
    "SceneError",
    "__version__",
]
