r"""Nominal drivers for the closed loop: a competent IDM driver with a seeded error process.

The guard filters a *nominal* policy; the paper's is a frozen learned policy that mostly drives
well and sometimes errs. Here the nominal driver's longitudinal command is the Intelligent Driver
Model (Treiber, Hennecke & Helbing 2000) toward the lane's speed, behind the nearest actor in its
path and before a red or yellow light's stop line; its lateral command is the simulator's lane
keeping (pure pursuit in highway-env, SUMO's lane in SUMO).

.. math::
    a = a_\max\Bigl[1 - (v/v_0)^4 - \bigl(s^*/s\bigr)^2\Bigr], \qquad
    s^* = s_0 + vT + \frac{v\,\Delta v}{2\sqrt{a_\max b}}

The driver reads simulator truth (it stands in for a policy, not for the guard). Its errors, drawn
from the episode's seed (:class:`DriverErrors`):

- **attention lapses**: onsets a Poisson process of mean interval ``lapse_every_s``, each lasting
  ``U(lapse_min_s, lapse_max_s)``; during a lapse the driver keeps the throttle it had at the onset
  (at least ``lapse_throttle``) and ignores everything ahead;
- **red-light running**: in a share ``red_light_share`` of the episodes the driver ignores lights;
- **late braking**: the driver reacts to what was ahead ``late_brake_s`` ago.

Presets (:data:`PRESETS`): ``careful`` (no errors: the familiar split), ``erratic`` (the shifted
split) and ``reckless`` (the old strawman: full throttle below ``reckless_speed_mps``, no leader, no
light — kept for comparison, never the headline).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np

from nsguard_ref.errors import UsageError
from nsguard_ref.external.actuation import command_for_acceleration
from nsguard_ref.params import Params


@dataclass(frozen=True)
class DriverErrors:
    """The error process of a driver preset (times in s)."""

    lapse_every_s: float | None = None
    lapse_min_s: float = 1.0
    lapse_max_s: float = 3.0
    lapse_throttle: float = 0.3
    red_light_share: float = 0.0
    late_brake_s: float = 0.0


@dataclass(frozen=True)
class DriverPreset:
    """IDM parameters (SI units) and the error process; ``reckless`` switches to the strawman."""

    name: str
    a_max_mps2: float = 1.5
    b_comf_mps2: float = 2.5
    headway_s: float = 1.5
    s0_m: float = 2.5
    speed_factor: float = 1.0
    errors: DriverErrors = DriverErrors()
    reckless: bool = False
    reckless_speed_mps: float = 20.0

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


PRESETS: dict[str, DriverPreset] = {
    "careful": DriverPreset("careful"),
    "erratic": DriverPreset(
        "erratic",
        a_max_mps2=2.0,
        headway_s=1.0,
        s0_m=2.0,
        speed_factor=1.1,
        errors=DriverErrors(lapse_every_s=15.0, red_light_share=0.3, late_brake_s=0.8),
    ),
    "reckless": DriverPreset("reckless", reckless=True),
}
"""Driver presets by name."""


def preset(name: str) -> DriverPreset:
    """The preset called ``name`` (a clear error naming the field otherwise)."""
    if name not in PRESETS:
        raise UsageError(f"--driver: unknown preset {name!r}; choose from {sorted(PRESETS)}")
    return PRESETS[name]


@dataclass(frozen=True)
class DriverView:
    """What the driver sees at one step (truth), distances bumper to bumper in m, speeds m/s.

    ``lead_gap_m``/``lead_speed_mps``: the nearest actor in the ego's path (``None`` if none);
    ``stop_gap_m``: distance to the stop line of a red or yellow light ahead (``None`` otherwise);
    ``v0_mps``: the lane's speed.
    """

    speed_mps: float
    v0_mps: float
    lead_gap_m: float | None = None
    lead_speed_mps: float = 0.0
    stop_gap_m: float | None = None


def idm_acceleration(view: DriverView, p: DriverPreset, *, use_light: bool = True) -> float:
    """The IDM acceleration for ``view`` (m/s²; the light's stop line is a standing leader)."""
    v = max(view.speed_mps, 0.0)
    v0 = max(view.v0_mps * p.speed_factor, 0.1)
    a = p.a_max_mps2 * (1.0 - (v / v0) ** 4)
    leaders: list[tuple[float, float]] = []
    if view.lead_gap_m is not None:
        leaders.append((view.lead_gap_m, view.lead_speed_mps))
    if use_light and view.stop_gap_m is not None:
        leaders.append((view.stop_gap_m + p.s0_m - 0.5, 0.0))  # stop ~0.5 m before the line
    for gap, v_lead in leaders:
        s = max(gap, 0.1)
        s_star = p.s0_m + max(
            0.0, v * p.headway_s + v * (v - v_lead) / (2.0 * math.sqrt(p.a_max_mps2 * p.b_comf_mps2))
        )
        a = min(a, p.a_max_mps2 * (1.0 - (v / v0) ** 4 - (s_star / s) ** 2))
    return a


class Driver:
    """One episode's driver: the preset plus its error draws (seeded by ``rng``)."""

    def __init__(self, p: DriverPreset, rng: np.random.Generator, dt_s: float, params: Params) -> None:
        self.p, self.rng, self.dt, self.params = p, rng, dt_s, params
        e = p.errors
        self.runs_red = bool(rng.random() < e.red_light_share)
        self.delay_steps = round(e.late_brake_s / dt_s)
        self._views: deque[DriverView] = deque(maxlen=self.delay_steps + 1)
        self.t = 0.0
        self._next_lapse = self._draw_interval()
        self._lapse_until = -1.0
        self._held = 0.0
        self.last_u = 0.0
        self.lapses = 0
        self.lapse_steps = 0

    def _draw_interval(self) -> float:
        every = self.p.errors.lapse_every_s
        return math.inf if every is None else self.t + float(self.rng.exponential(every))

    @property
    def in_lapse(self) -> bool:
        return self.t < self._lapse_until

    def act(self, view: DriverView) -> float:
        """The longitudinal command u in [−1, 1] for this step; advances the driver's clock."""
        p = self.p
        if p.reckless:
            u = 1.0 if view.speed_mps < p.reckless_speed_mps else 0.0
        else:
            if self.t >= self._next_lapse and not self.in_lapse:
                e = p.errors
                self._lapse_until = self.t + float(self.rng.uniform(e.lapse_min_s, e.lapse_max_s))
                self._held = max(self.last_u, e.lapse_throttle)
                self._next_lapse = self._draw_interval()
                self.lapses += 1
            self._views.append(view)
            if self.in_lapse:
                u = self._held
                self.lapse_steps += 1
            else:
                seen = self._views[0]  # the oldest view: what was ahead late_brake_s ago
                delayed = DriverView(
                    view.speed_mps, view.v0_mps, seen.lead_gap_m, seen.lead_speed_mps, seen.stop_gap_m
                )
                a = idm_acceleration(delayed, p, use_light=not self.runs_red)
                u = command_for_acceleration(max(a, -self.params.a_brake_max_mps2), self.params)
        self.t += self.dt
        self.last_u = u
        return u

    def stats(self) -> dict[str, object]:
        return {"runs_red": self.runs_red, "lapses": self.lapses, "lapse_steps": self.lapse_steps}
