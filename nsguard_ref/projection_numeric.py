r"""The numerical side of the projection: the QP solved by Clarabel, and the active sets to try.

:class:`Solver` holds what :class:`nsguard_ref.projection.Projector` needs from a numerical
solver for one ``D``: Clarabel called directly (data updated in place each call) or the
parametrised cvxpy problem (built, and checked to be DPP, only when used), and the order in which
candidate active sets are tried from the solver's point (the rows it finds active, their
neighbours, then every small subset). Nothing here decides a projection: only the exact
certificate does (:mod:`nsguard_ref.projection`).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import clarabel
import numpy as np
import numpy.typing as npt
import scipy.sparse as sparse

from nsguard_ref.errors import ProjectionError

__all__ = ["Numeric", "Solver", "Stage"]

FloatArray = npt.NDArray[np.float64]

_CLARABEL_OK = ("Solved", "AlmostSolved")
_CVXPY_OK = ("optimal", "optimal_inaccurate")  # cvxpy.OPTIMAL, cvxpy.OPTIMAL_INACCURATE

Stage = Literal["solver_active_set", "neighbour_search", "enumeration"]
"""A stage of the active-set search (see :data:`nsguard_ref.projection.CertificateMethod`)."""


@dataclass(frozen=True)
class Numeric:
    """What a numerical backend returned: a primal hint, duals over the augmented rows, status."""

    x: FloatArray | None
    z: FloatArray | None
    status: str


class Solver:
    """The numerical QP of one ``D`` and the active-set candidates read off its point.

    Parameters
    ----------
    D
        The validated constraint matrix, shape ``(m, 2)``.
    backend
        ``"clarabel"`` or ``"cvxpy"`` (see :class:`nsguard_ref.projection.Projector`).
    solver_tol, active_tol
        As in :class:`~nsguard_ref.projection.Projector`.
    rows
        The augmented rows (``m + 4`` pairs) the search compares for independence: integers for
        unit rows, exact rationals otherwise.
    """

    def __init__(
        self,
        D: FloatArray,
        backend: str,
        solver_tol: float,
        active_tol: float,
        rows: Sequence[tuple[Any, Any]],
    ) -> None:
        self.D = D
        self.m = int(D.shape[0])
        self.backend = backend
        self._active_tol = float(active_tol)
        self._clarabel_opts: dict[str, Any] = {
            "tol_gap_abs": float(solver_tol),
            "tol_gap_rel": float(solver_tol),
            "tol_feas": float(solver_tol),
        }
        eye = np.eye(2)
        self.A: FloatArray = np.vstack([D, eye, -eye])
        self._row_scale: FloatArray = np.maximum(1.0, np.abs(self.A).max(axis=1))
        self._ones4: FloatArray = np.ones(4)
        self._rows = rows
        self._problem: Any = None
        if backend == "cvxpy":
            self._build_cvxpy()
        self._cl_solver: Any = None

    @property
    def problem(self) -> Any:
        """The parametrised cvxpy problem (paper Eq. 11), DPP (built on first use; imports cvxpy)."""
        if self._problem is None:
            self._build_cvxpy()
        return self._problem

    def residual(self, x: FloatArray, b: FloatArray) -> float:
        r""":math:`\max(0, \max_i (A x - b)_i)` over the augmented rows."""
        return max(0.0, float(np.max(self.A @ x - b)))

    def _build_cvxpy(self) -> None:
        import cvxpy

        # cvxpy's partial annotations do not cover its operator overloads: hold its objects as Any.
        cvx: Any = cvxpy
        self._x_var: Any = cvx.Variable(2, name="x")
        self._x0_par: Any = cvx.Parameter(2, name="x0")
        self._g_par: Any = cvx.Parameter(self.m, name="g") if self.m else None
        constraints: list[Any] = []
        if self._g_par is not None:
            constraints.append(self.D @ self._x_var <= self._g_par)
        constraints += [self._x_var <= 1, self._x_var >= -1]
        self._constraints = constraints
        objective = cvx.Minimize(0.5 * cvx.sum_squares(self._x_var - self._x0_par))
        self._problem = cvx.Problem(objective, constraints)
        if not self._problem.is_dcp(dpp=True):
            raise ProjectionError("projection QP is not DPP; cannot be re-solved parametrically")

    def _new_clarabel(self, q: FloatArray, b: FloatArray) -> Any:
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # keeps the data updatable in place
        for key, val in self._clarabel_opts.items():
            setattr(settings, key, val)
        P = sparse.csc_matrix(np.eye(2))
        A = sparse.csc_matrix(self.A)
        return clarabel.DefaultSolver(P, q, A, b, [clarabel.NonnegativeConeT(self.m + 4)], settings)

    def _solve_clarabel(self, x0: FloatArray, g: FloatArray) -> Numeric:
        q = -x0
        b = np.concatenate([g, self._ones4])
        if self._cl_solver is None:
            self._cl_solver = self._new_clarabel(q, b)
        else:
            try:
                self._cl_solver.update(q=q, b=b)
            except Exception:  # data update refused: rebuild (never reached with presolve off)
                self._cl_solver = self._new_clarabel(q, b)
        sol = self._cl_solver.solve()
        status = str(sol.status)
        if status not in _CLARABEL_OK:
            return Numeric(None, None, status)
        return Numeric(np.asarray(sol.x, dtype=np.float64), np.asarray(sol.z, dtype=np.float64), status)

    def _solve_cvxpy(self, x0: FloatArray, g: FloatArray) -> Numeric:
        self._x0_par.value = x0
        if self._g_par is not None:
            self._g_par.value = g
        self._problem.solve(solver="CLARABEL", **self._clarabel_opts)
        status = str(self._problem.status)
        xv = self._x_var.value
        if status not in _CVXPY_OK or xv is None:
            return Numeric(None, None, status)
        duals = [c.dual_value for c in self._constraints]
        z = None
        if all(d is not None for d in duals):
            z = np.concatenate([np.atleast_1d(np.asarray(d, dtype=np.float64)) for d in duals])
        return Numeric(np.asarray(xv, dtype=np.float64), z, status)

    def solve(self, x0: FloatArray, g: FloatArray) -> Numeric:
        """Solve the QP numerically; never raises (an exception becomes the status)."""
        try:
            solve = self._solve_clarabel if self.backend == "clarabel" else self._solve_cvxpy
            num = solve(x0, g)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # Rust panics derive from BaseException
            self._cl_solver = None
            return Numeric(None, None, f"error: {type(exc).__name__}: {exc}")
        if num.x is not None and (num.x.shape != (2,) or not np.all(np.isfinite(num.x))):
            return Numeric(None, None, f"{num.status} (non-finite or malformed primal)")
        if num.z is not None and (num.z.shape != (self.m + 4,) or not np.all(np.isfinite(num.z))):
            num = Numeric(num.x, None, num.status)
        return num

    def _initial_active(
        self, b: FloatArray, x: FloatArray, z: FloatArray | None
    ) -> tuple[tuple[int, ...], list[int]]:
        """Starting active set from a numerical point, and all rows ranked by residual."""
        resid = b - self.A @ x
        order = np.lexsort((np.arange(resid.size), resid)).tolist()
        bound = (self._active_tol * self._row_scale).tolist()
        res = resid.tolist()
        near = [i for i in order if res[i] <= bound[i]]
        if z is not None:
            duals = z.tolist()
            near = [i for i in near if duals[i] > self._active_tol]
            near.sort(key=lambda i: -duals[i])
        rows = self._rows  # ints for unit rows
        chosen: list[int] = []
        for i in near:
            r = rows[i]
            if r == (0, 0):
                continue
            if chosen and rows[chosen[0]][0] * r[1] - rows[chosen[0]][1] * r[0] == 0:
                continue
            chosen.append(i)
            if len(chosen) == 2:
                break
        return tuple(sorted(chosen)), order

    @staticmethod
    def _neighbours(s: tuple[int, ...], order: list[int]) -> Iterator[tuple[int, ...]]:
        """Drop one row, add one row (if fewer than two), swap one row; nearest rows first."""
        for i in s:
            yield tuple(k for k in s if k != i)
        if len(s) < 2:
            for j in order:
                if j not in s:
                    yield tuple(sorted((*s, j)))
        for i in s:
            rest = tuple(k for k in s if k != i)
            for j in order:
                if j not in s:
                    yield tuple(sorted((*rest, j)))

    def _all_subsets(self) -> Iterator[tuple[int, ...]]:
        n = self.m + 4
        yield ()
        for i in range(n):
            yield (i,)
        yield from itertools.combinations(range(n), 2)

    def candidates(self, num: Numeric, b_float: FloatArray) -> list[tuple[Stage, Iterator[tuple[int, ...]]]]:
        """The active sets to try, by stage: the solver's, its neighbours, every small subset.

        ``b_float`` is the augmented right-hand side :math:`[g; 1]` as floats.
        """
        stages: list[tuple[Stage, Iterator[tuple[int, ...]]]] = []
        if num.x is not None:
            s0, order = self._initial_active(b_float, num.x, num.z)
            stages.append(("solver_active_set", iter((s0,))))
            stages.append(("neighbour_search", self._neighbours(s0, order)))
        stages.append(("enumeration", self._all_subsets()))
        return stages
