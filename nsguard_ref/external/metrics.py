r"""The closed-loop metrics computed the benchmark's way, and their confidence intervals.

The paper evaluates on Bench2Drive / Fail2Drive, whose scoring is the CARLA leaderboard's. The same
definitions are applied here to every episode of both simulators:

- **Route completion** ``RC`` in [0, 1]: distance travelled *along the route* (not time survived,
  not distance off the road) over the route's length. The episode ends at the ego's first
  collision, so a crashed car does not complete.
- **Infraction penalty** :math:`P = \prod_k c_k^{n_k}` over the infractions of the episode, with the
  CARLA leaderboard's coefficients (:data:`PENALTY`): collision with a pedestrian 0.50, with a
  vehicle 0.60, with a static object or the layout 0.65, running a red light 0.70, a scenario
  timeout 0.70, and for failing to keep a minimum speed :math:`0.7 + 0.3\,r` with ``r`` the ratio
  of the ego's mean speed to the reference speed (leaderboard 2.0's variable coefficient). These are
  the values of the leaderboard's ``PENALTY_VALUE_DICT`` (``leaderboard/utils/statistics_manager.py``
  in carla-simulator/leaderboard, leaderboard 1.0 and 2.0); its result files report them as
  ``score_penalty`` (a single vehicle collision on a completed route scores 60.0).
- **Driving score** of an episode :math:`DS = RC \cdot P`; the reported driving score is its mean.
- **Success**: the route completed (``RC = 1``) with no infraction at all — collisions, red lights,
  pedestrian conflicts, off-road, min-speed, timeout (Bench2Drive's success rate).
- **Harmonic mean** :math:`HM = 2\,DS\,SR/(DS + SR)` of the mean driving score and the success rate.
- **Infractions per km** by kind: their total count over the total route distance driven.

Off-road driving carries no coefficient in the leaderboard (it removes the off-road share from the
route completion instead), and so it does here: no progress is counted off the road; it does
count against success. A pedestrian conflict (the moving ego within 1 m of a person) has no
leaderboard coefficient either; it counts against success and per km.

Intervals (:func:`wilson`, :func:`t_interval`, :func:`bootstrap`) are 95%: Wilson score intervals
for rates, Student's t for means, a seeded percentile bootstrap over episodes for ratios (the
harmonic mean, infractions per km).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

INFRACTION_KINDS: tuple[str, ...] = (
    "collision_pedestrian",
    "collision_vehicle",
    "collision_layout",
    "red_light",
    "pedestrian_conflict",
    "off_road",
    "min_speed",
    "timeout",
)
"""Every infraction an episode can record (counts per episode)."""

PENALTY: dict[str, float] = {
    "collision_pedestrian": 0.50,
    "collision_vehicle": 0.60,
    "collision_layout": 0.65,
    "red_light": 0.70,
    "timeout": 0.70,
}
"""CARLA leaderboard penalty coefficients (``PENALTY_VALUE_DICT``); ``min_speed`` is variable
(:data:`MIN_SPEED_BASE` + (1 − base) · ratio), the other kinds carry none."""

MIN_SPEED_BASE = 0.70
MIN_SPEED_RATIO = 0.5
"""An episode whose mean speed is below this share of the reference speed has a min-speed infraction."""

Z95 = 1.959963984540054
"""The standard normal's 97.5% quantile."""


def penalty(infractions: Mapping[str, int], speed_ratio: float | None = None) -> float:
    """The infraction penalty :math:`\\prod_k c_k^{n_k}` of one episode.

    ``speed_ratio`` (the ego's mean speed over the reference speed) sets the min-speed coefficient.

    Examples
    --------
    ``penalty({"collision_vehicle": 1})`` is 0.6; ``penalty({"red_light": 2})`` is 0.49.
    """
    p = 1.0
    for kind, n in infractions.items():
        if kind not in INFRACTION_KINDS:
            raise ValueError(f"infractions: unknown kind {kind!r}; known: {list(INFRACTION_KINDS)}")
        if n < 0:
            raise ValueError(f"infractions.{kind}: must be >= 0, got {n}")
        if kind == "min_speed" and n:
            r = min(max(speed_ratio if speed_ratio is not None else 0.0, 0.0), 1.0)
            p *= (MIN_SPEED_BASE + (1.0 - MIN_SPEED_BASE) * r) ** n
        elif kind in PENALTY:
            p *= PENALTY[kind] ** n
    return p


def driving_score(
    route_completion: float, infractions: Mapping[str, int], speed_ratio: float | None = None
) -> float:
    """``RC × penalty`` of one episode, in [0, 1]."""
    if not 0.0 <= route_completion <= 1.0:
        raise ValueError(f"route_completion: must be in [0, 1], got {route_completion}")
    return route_completion * penalty(infractions, speed_ratio)


def success(route_completion: float, infractions: Mapping[str, int]) -> bool:
    """Route completed and no infraction of any kind."""
    return route_completion >= 1.0 and not any(infractions.get(k, 0) for k in INFRACTION_KINDS)


def harmonic_mean(ds: float, sr: float) -> float:
    """:math:`2\\,DS\\,SR / (DS + SR)` (0 when both are 0)."""
    return 2.0 * ds * sr / (ds + sr) if ds + sr > 0.0 else 0.0


# ------------------------------------------------------------------------------- intervals


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``.

    Examples
    --------
    ``wilson(0, 30)`` is (0, 0.1135…); ``wilson(15, 30)`` is (0.3315…, 0.6685…).
    """
    if n <= 0:
        raise ValueError(f"n: must be >= 1, got {n}")
    if not 0 <= k <= n:
        raise ValueError(f"k: must be in [0, n={n}], got {k}")
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Student's t interval of the mean of ``values`` (a single value: the value itself)."""
    from scipy import stats

    xs = np.asarray(values, dtype=float)
    if xs.size == 0:
        raise ValueError("values: empty")
    m = float(xs.mean())
    if xs.size == 1:
        return (m, m)
    se = float(xs.std(ddof=1)) / math.sqrt(xs.size)
    q = float(stats.t.ppf(0.5 + level / 2, xs.size - 1))
    return (m - q * se, m + q * se)


def bootstrap(
    rows: Sequence[Any],
    statistic: Callable[[Sequence[Any]], float],
    *,
    resamples: int = 1000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over ``rows`` resampled with replacement (seeded)."""
    if not rows:
        raise ValueError("rows: empty")
    rng = np.random.default_rng(seed)
    n = len(rows)
    stats = []
    for _ in range(resamples):
        idx = rng.integers(0, n, n)
        stats.append(statistic([rows[i] for i in idx]))
    lo, hi = np.quantile(np.asarray(stats, dtype=float), [(1 - level) / 2, (1 + level) / 2])
    return (float(lo), float(hi))


# ------------------------------------------------------------------------------- aggregation


def _clip01(ci: tuple[float, float]) -> tuple[float, float]:
    return (max(0.0, ci[0]), min(1.0, ci[1]))


def _per_km(rows: Sequence[Mapping[str, Any]], kind: str) -> float:
    km = sum(r["route_distance_m"] for r in rows) / 1000.0
    n = sum(r["infractions"].get(kind, 0) for r in rows)
    return n / km if km > 0 else 0.0


def _hm(rows: Sequence[Mapping[str, Any]]) -> float:
    ds = sum(r["driving_score"] for r in rows) / len(rows)
    sr = sum(1 for r in rows if r["success"]) / len(rows)
    return harmonic_mean(ds, sr)


def aggregate(rows: Sequence[Mapping[str, Any]], *, seed: int = 0) -> dict[str, Any]:
    """The benchmark metrics of a set of episodes, each with a 95% interval.

    Each row needs ``driving_score``, ``success``, ``route_completion``, ``infractions`` (kind →
    count), ``route_distance_m``, ``near_misses``, ``override_onsets``, ``time_s`` and
    ``collided``.

    Returns ``{"episodes", "driving_score", "driving_score_ci", "success_rate", "success_rate_ci",
    "harmonic_mean", "harmonic_mean_ci", "route_completion", "route_completion_ci",
    "collision_rate", "collision_rate_ci", "collisions", "infractions", "infractions_per_km",
    "infractions_per_km_ci", "near_misses_ttc1", "near_misses_per_km", "override_per_min",
    "mean_time_s", "km"}``.
    """
    if not rows:
        raise ValueError("rows: empty")
    n = len(rows)
    ds = [float(r["driving_score"]) for r in rows]
    rc = [float(r["route_completion"]) for r in rows]
    k_succ = sum(1 for r in rows if r["success"])
    k_col = sum(1 for r in rows if r["collided"])
    km = sum(float(r["route_distance_m"]) for r in rows) / 1000.0
    minutes = sum(float(r["time_s"]) for r in rows) / 60.0
    out: dict[str, Any] = {
        "episodes": n,
        "driving_score": sum(ds) / n,
        "driving_score_ci": _clip01(t_interval(ds)),
        "success_rate": k_succ / n,
        "success_rate_ci": wilson(k_succ, n),
        "harmonic_mean": _hm(rows),
        "harmonic_mean_ci": bootstrap(rows, _hm, seed=seed),
        "route_completion": sum(rc) / n,
        "route_completion_ci": _clip01(t_interval(rc)),
        "collision_rate": k_col / n,
        "collision_rate_ci": wilson(k_col, n),
        "collisions": sum(
            r["infractions"].get(k, 0)
            for r in rows
            for k in ("collision_pedestrian", "collision_vehicle", "collision_layout")
        ),
        "infractions": {k: sum(r["infractions"].get(k, 0) for r in rows) for k in INFRACTION_KINDS},
        "infractions_per_km": {k: _per_km(rows, k) for k in INFRACTION_KINDS},
        "infractions_per_km_ci": {
            k: bootstrap(rows, functools.partial(_per_km, kind=k), seed=seed) for k in INFRACTION_KINDS
        },
        "near_misses_ttc1": sum(int(r["near_misses"]) for r in rows),
        "near_misses_per_km": sum(int(r["near_misses"]) for r in rows) / km if km > 0 else 0.0,
        "override_per_min": sum(int(r["override_onsets"]) for r in rows) / minutes if minutes > 0 else 0.0,
        "mean_time_s": sum(float(r["time_s"]) for r in rows) / n,
        "km": km,
    }
    return out


def paired(unguarded: Sequence[Mapping[str, Any]], guarded: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Guarded minus unguarded on the same (seed, episode) pairs.

    Raises ``ValueError`` if the two arms were not run on the same pairs. Returns the mean paired
    difference of the driving score and of the episode time with t intervals, the collision
    reduction (1 − guarded/unguarded collisions; ``None`` without unguarded collisions) and the
    time cost (guarded/unguarded mean time − 1) over the pairs both completed.
    """

    def key(r: Mapping[str, Any]) -> tuple[int, int, str]:
        return (int(r["seed"]), int(r["episode"]), str(r["scenario"]))

    u = {key(r): r for r in unguarded}
    g = {key(r): r for r in guarded}
    if set(u) != set(g):
        missing = sorted(set(u) ^ set(g))[:3]
        raise ValueError(f"episodes: guarded and unguarded arms are not paired (e.g. {missing})")
    keys = sorted(u)
    d_ds = [float(g[k]["driving_score"]) - float(u[k]["driving_score"]) for k in keys]
    cu = sum(1 for k in keys if u[k]["collided"])
    cg = sum(1 for k in keys if g[k]["collided"])
    both = [k for k in keys if u[k]["success"] and g[k]["success"]]
    tu = sum(float(u[k]["time_s"]) for k in both)
    tg = sum(float(g[k]["time_s"]) for k in both)
    return {
        "pairs": len(keys),
        "driving_score_diff": sum(d_ds) / len(d_ds) if d_ds else 0.0,
        "driving_score_diff_ci": t_interval(d_ds) if d_ds else (0.0, 0.0),
        "collision_episodes": {"unguarded": cu, "guarded": cg},
        "collision_reduction": (1.0 - cg / cu) if cu else None,
        "time_cost_completed": (tg / tu - 1.0) if tu > 0 else None,
        "pairs_both_succeeded": len(both),
    }
