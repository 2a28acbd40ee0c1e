r"""The fast guard: every rule and the projection over a batch of scenes (numpy, R1's geometry compiled).

This is the implementation the oracle certifies first (DESIGN.md §8). It computes, for B scenes at
once, what :meth:`nsguard_ref.guard.Guard.step` computes for one: the five bounds of g (paper
Eq. 4) from R1–R5 and the executed command x* (paper Eq. 11), with the binding rules and the R1
coast/recovery state. It mirrors the reference procedures branch for branch — the path gate to
the obstacle's near side with the bypass-intent corridor (Eq. 6), channels A and B with radar
fusion to the detection's box and, without a fused return, its reported velocity along the path,
the gap, under ``r1_velocity_hold`` the track's radar speed through missed returns, v_allow (Eq. 7),
the template (Eq. 8), the emergency cap, the throttle block, the sampled-data cap, R2, R3 with
confidence grading, the dilemma zone and the yellow option, R4's corridor and worst-case closing
speed, R5 with the scene's wheelbase — and evaluates every formula through the ``vector`` twins
of :mod:`nsguard_ref.formulas` (generated from the sympy derivations; nothing is retyped here).
R1's geometry (the path, the gate, the gap, the obstacle's speed) is the reference's scalar
procedure compiled with numba and run lane by lane on every core (:mod:`nsguard_ref.fast.r1_lanes`).

Projection. For an axis-aligned rules table the Euclidean projection onto C is the coordinate
clamp (paper Eqs. 10–11, :mod:`nsguard_ref.fast.guard`); a coupled table is refused with
:class:`FastGuardError`. Distances are computed as :func:`math.hypot` computes them
(:func:`math_hypot`, :mod:`nsguard_ref.fast.hypot`), so gates, ties and gaps agree with the
reference bit for bit; the ``vector`` twins of the formulas differ from their ``math`` twins by at
most an ulp (≈1e-14 m/s in v_allow, rarely), which the oracle's tolerance absorbs.

Layout. :func:`pack` turns scenes into a :class:`SceneBatch` (padded arrays with masks for the
variable numbers of waypoints, detections and radar returns); :meth:`FastGuard.step_batch` steps
every lane at once and threads a :class:`FastState` (R1's track per lane), so B parallel episodes
advance together; :meth:`FastGuard.run_episode` runs one sequence. The package's modules follow
that data flow:

- :mod:`nsguard_ref.fast.floats` — Python's float semantics over arrays (``min``, ``x**2``);
- :mod:`nsguard_ref.fast.batch` — :class:`SceneBatch` (its checks) and :func:`pack`;
- :mod:`nsguard_ref.fast.hypot` — :func:`math_hypot` (CPython's algorithm, compiled);
- :mod:`nsguard_ref.fast.r1_lanes` — R1's geometry per lane, compiled;
- :mod:`nsguard_ref.fast.kernels` — every stateless part of R1–R5 over a batch;
- :mod:`nsguard_ref.fast.state` — :class:`FastState` (R1's track) and :class:`BatchDecision`;
- :mod:`nsguard_ref.fast.guard` — :class:`FastGuard`: the track, the projection, the step.

Examples
--------
Known answer, by hand: a vehicle (length 4 m) 30 m ahead on a straight path, the ego at 10 m/s
proposing u = 1. The gap is 30 − 2.5 (front overhang) − 2 (half length) − 1 (margin) = 24.5 m;
with v_obs = 0 (no radar), v_allow solves 0.3 v + v²/8 = 24.5, v = −1.2 + √(1.44 + 196) =
12.8513 m/s; the template gives (12.8513 − 10)/2 = 1.4256 → 1, but the throttle block
(0 − 10 <= 1) caps it at 0, so u* = 0.

>>> from nsguard_ref.scene import Command, Detection, Ego, Scene
>>> sc = Scene(Ego(10.0), Command(1.0, 0.0), ((10.0, 0.0), (40.0, 0.0)),
...            (Detection(30.0, 0.0, "vehicle", 0.9, 4.0, 1.8),))
>>> d, state = FastGuard("paper").step_batch(pack([sc]))
>>> float(d.u[0]), float(d.coll[0]), d.binding_names(0), float(state.gap_m[0])
(0.0, 0.0, ('R1',), 24.5)
"""

from nsguard_ref.fast.batch import LIGHT_ABSENT, SceneBatch, pack
from nsguard_ref.fast.guard import FastGuard, FastGuardError
from nsguard_ref.fast.hypot import math_hypot
from nsguard_ref.fast.state import RULE_NAMES, BatchDecision, FastState

__all__ = [
    "LIGHT_ABSENT",
    "RULE_NAMES",
    "BatchDecision",
    "FastGuard",
    "FastGuardError",
    "FastState",
    "SceneBatch",
    "math_hypot",
    "pack",
]
