"""The derivations' self-check: every lowering against sympy, identities, exact projections.

``nsguard-ref selfcheck`` runs it. Each check evaluates on a fixed grid spanning the valid ranges
of ``spec/params.toml`` (edges included), so the result is the same on every machine.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from nsguard_ref import formulas as FM
from nsguard_ref.constraints import TABLE
from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.compositions import BUILDERS, Choices, composition
from nsguard_ref.lower.agreement import close, compare, sympy_value, z3_value
from nsguard_ref.lower.numeric import Lowered, lower_composition
from nsguard_ref.lower.registry import FORMULAS
from nsguard_ref.params import PROFILES, load_params, parameter_info
from nsguard_ref.projection import Projector


@dataclass(frozen=True)
class CheckResult:
    """One self-check: what, how many cases, the worst discrepancy, pass/fail, time."""

    name: str
    cases: int
    worst: float
    ok: bool
    seconds: float
    note: str = ""


def _grid(low: Lowered) -> Iterator[tuple[float, ...]]:
    """Three to five values per argument: range ends, the middle, and the delicate edges."""
    info = parameter_info()
    by_symbol = {q.symbol: q for d in DERIVATIONS.values() for q in d.quantities}
    scene_values = {
        "v_ego": (0.0, 1e-9, 12.0, 40.0),
        "v_obs": (-15.0, 0.0, 8.0),
        "gap": (0.0, 1e-12, 30.0),
        "d": (-5.0, 0.0, 40.0),
        "v_stop": (0.0, 9.0),
        "v_ref": (0.0, 12.0),
        "u_min": (-1.0, -0.3),
        "s": (-1.0, 0.5),
        "a_brake": (4.0,),
    }
    axes: list[tuple[float, ...]] = []
    for sym in low.args:
        q = by_symbol[sym]
        if q.param is not None:
            meta = info[q.param]
            assert meta.low is not None and meta.high is not None
            default = getattr(load_params("paper"), q.param)
            axes.append((meta.low, float(default), meta.high))
        else:
            axes.append(scene_values[str(sym)])
    yield from itertools.product(*axes)


def _agreement(low: Lowered, z3_every: int) -> CheckResult:
    t0 = time.perf_counter()
    worst, n, ok = 0.0, 0, True
    for i, values in enumerate(_grid(low)):
        res = compare(low, values, with_z3=i % z3_every == 0)
        worst, n, ok = max(worst, res.max_error), n + 1, ok and res.ok
    return CheckResult(
        f"lowering {low.name}: sympy = math = numpy = z3", n, worst, ok, time.perf_counter() - t0
    )


def _identity(name: str, expr: Callable[[], sp.Expr]) -> CheckResult:
    t0 = time.perf_counter()
    residual = sp.simplify(expr())
    return CheckResult(
        f"identity {name}",
        1,
        0.0 if residual == 0 else float("inf"),
        residual == 0,
        time.perf_counter() - t0,
        "" if residual == 0 else f"residual {residual}",
    )


_COMPOSITION_INPUTS: dict[str, tuple[float, ...]] = {
    "gap_path": (-2.0, 0.0, 1.5, 30.0),
    "v_obs": (-15.0, 0.0, 8.0),
    "v_ego": (0.0, 1e-9, 12.0, 40.0),
    "v_limit": (8.3, 13.9),
    "stop_line": (-5.0, 3.0, 40.0),
    "P": (0.0, 0.5, 1.0),
    "x_ped": (0.5, 8.0, 40.0),
    "y_ped": (0.0, 3.0, 10.0),
    "v_toward": (-1.0, 0.0, 1.5),
    "L": (2.5, 3.5),
}
"""Grid values of every composition input: both signs, zero, the singular v -> 0, far ranges."""


def _composition_agreement(
    rule: str, profile: str, z3_every: int, override: dict[str, object] | None = None
) -> CheckResult:
    """A rule's composition as the guard runs it (math and numpy, stage by stage) against its
    inlined sympy expression (60-digit mpmath) and z3, at the profile's parameter values."""
    t0 = time.perf_counter()
    params = load_params(profile, override)
    comp = composition(rule, Choices.of(params))
    bound = lower_composition(comp).bind(params)
    fixed = {q.symbol: sp.Float(getattr(params, q.param), 30) for q in comp.parameters() if q.param}
    expr = comp.inlined().xreplace(fixed)
    args = tuple(q.symbol for q in comp.inputs)
    low = Lowered(f"{rule}@{profile}", expr, args, lambda *v: 0.0, lambda *v: 0.0, "")
    worst, n, ok = 0.0, 0, True
    axes = [_COMPOSITION_INPUTS[str(a)] for a in args]
    for i, values in enumerate(itertools.product(*axes)):
        scalar = float(bound.scalar(*values)[comp.output.name])
        vector = float(np.asarray(bound.vector(*[np.array([v]) for v in values])[comp.output.name])[0])
        exact = float(sympy_value(low, values))
        others = [scalar, vector]
        if i % z3_every == 0:
            others.append(float(z3_value(low, values)))
        err = max(abs(o - exact) / max(1.0, abs(exact)) for o in others)
        worst, n, ok = max(worst, err), n + 1, ok and all(close(o, exact) for o in others)
    label = f"{rule}@{profile}" + "".join(f" {k}={v}" for k, v in (override or {}).items())
    return CheckResult(
        f"composition {label}: sympy = math = numpy = z3", n, worst, ok, time.perf_counter() - t0
    )


def _inverse_residual() -> sp.Expr:
    rss = DERIVATIONS["rss"]
    p = sp.Symbol("p", positive=True)
    same = rss.result("d_safe_rss").subs(S.v_obs.symbol, p)
    v_allow = rss.result("v_allow_rss").subs(S.v_obs.symbol, p)
    # v_allow = max(0, root); where the root is >= 0 it inverts d_safe
    root = next(a for a in v_allow.args if a != 0) if isinstance(v_allow, sp.Max) else v_allow
    return same.subs(S.v_ego.symbol, root) - S.gap.symbol


def _continuity_residual() -> sp.Expr:
    d = DERIVATIONS["rss"].result("d_safe_rss")
    return d.args[0][0].subs(S.v_obs.symbol, 0) - d.args[1][0].subs(S.v_obs.symbol, 0)


def _projection_clamp() -> CheckResult:
    t0 = time.perf_counter()
    proj = Projector(TABLE.D)
    rng = np.random.default_rng(0)
    ok, n = True, 0
    for _ in range(200):
        x0 = rng.uniform(-1, 1, 2)
        u_bounds = rng.uniform(-1, 1, 4)
        s_max = float(rng.uniform(0.05, 1))
        g = [*u_bounds.tolist(), s_max, s_max]
        res = proj.project(x0.tolist(), g)
        clamp = (
            min(Fraction(x0[0]), *map(Fraction, u_bounds)),
            max(-Fraction(s_max), min(Fraction(s_max), Fraction(x0[1]))),
        )
        ok, n = ok and res.x_exact == clamp, n + 1
    return CheckResult(
        "projection = coordinate clamp (axis-aligned D), exact",
        n,
        0.0 if ok else 1.0,
        ok,
        time.perf_counter() - t0,
    )


def run_selfcheck(z3_every: int = 25) -> list[CheckResult]:
    """Run every self-check; ``z3_every`` thins the (slower) z3 evaluations on the grid."""
    results = [_agreement(getattr(FM, f.constant), z3_every) for f in FORMULAS]
    for profile in PROFILES:
        results.extend(_composition_agreement(rule, profile, z3_every) for rule in BUILDERS)
    results.append(_composition_agreement("R3", "paper", z3_every, {"dilemma_zone": True}))
    results.append(_identity("d_safe(v_allow(gap)) = gap", _inverse_residual))
    results.append(_identity("d_safe continuous at v_obs = 0", _continuity_residual))
    results.append(_projection_clamp())
    return results
