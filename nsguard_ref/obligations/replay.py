"""Counterexamples as scenes: a finding replayed through the guard shows the violated property.

A sampled-data counterexample is a state (v, d) in the brake-safe set whose rule still lets the
car leave the set within one period. Turning it into evidence takes three steps:

1. *Witness.* z3's model often sits on a boundary (h = 0), where a float rounding could change
   the picture. The witness query adds margins (h >= 1 mm before, h' <= −1 cm after) and the
   obligation's replay conditions (no other rule binds first), then pins every input to a short
   decimal and checks the pinned query is still satisfiable.
2. *Scene.* The state becomes a scene on a straight path: ego speed v and, per rule, a static
   obstacle whose gap is d (R1), a red light whose stop line is d beyond the front bumper and the
   buffer (R3), or a standing pedestrian as far (R4); the proposal is full throttle.
3. *Replay.* ``Guard(profile).step`` runs the scene; its executed command acts after the delay,
   from the worst case of the commands in flight (full throttle for δ), and is held for one period
   with the actuation model (:mod:`~nsguard_ref.obligations.plant`); the margin h before (at
   decision) and h_act after is evaluated in exact rational arithmetic from the guard's own hazard
   distance.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import sympy as sp
import z3

import nsguard_ref.obligations.plant as plant
from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.symbols import QUANTITIES
from nsguard_ref.guard import Decision, Guard
from nsguard_ref.obligations.builder import ObligationError, exact
from nsguard_ref.obligations.catalogue import obligation
from nsguard_ref.obligations.discharge import Checker, build
from nsguard_ref.obligations.model import Obligation, Result
from nsguard_ref.obligations.sources import Sources
from nsguard_ref.params import Params, load_params, parameter_info
from nsguard_ref.scene import Scene

RULE_OF_REPLAY: dict[str, str] = {"r1": "R1", "r3": "R3", "r3_uncertain": "R3", "r4": "R4", "cap": "R3"}
"""Which rule's hazard a replay kind reads."""

_DIGITS = (3, 4, 6, 9, 12, 17)
WITNESS_STRATEGIES = ("default", "preprocess", "nlsat")
"""z3 strategies tried, in order, for a witness (each with the witness timeout)."""
_OBSTACLE_LENGTH_M = 1.0
_SCENE_INPUTS = ("v_mps", "d_m")
"""The model's inputs a replay scene carries (with the free parameters): ego speed, hazard distance."""


@dataclass(frozen=True)
class Counterexample:
    """A finding's replayable evidence.

    Attributes
    ----------
    obligation, profile
        The failing obligation and the profile it fails under.
    finding
        The catalogue's one-sentence explanation.
    model
        z3's counterexample from the run (exact or algebraic).
    witness
        The pinned inputs used for the scene, as float reprs.
    params_override
        Parameter values the replay sets on top of the profile (free-parameter obligations).
    scene
        The scene JSON (``spec/scene.schema.json``).
    """

    obligation: str
    profile: str
    finding: str
    model: dict[str, str]
    witness: dict[str, str]
    params_override: dict[str, float]
    scene: dict[str, Any]

    @property
    def stem(self) -> str:
        return f"{self.obligation}@{self.profile}"

    def params(self) -> Params:
        return load_params(self.profile, self.params_override or None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "obligation": self.obligation,
            "profile": self.profile,
            "finding": self.finding,
            "model": self.model,
            "witness": self.witness,
            "params_override": self.params_override,
            "scene_file": f"{self.stem}.scene.json",
            "replay": self.command(),
        }

    def command(self) -> str:
        """The shell command that replays the scene through ``nsguard-ref guard``."""
        cmd = f"nsguard-ref guard {self.stem}.scene.json --profile {self.profile}"
        if self.params_override:
            cmd += f" --params {self.stem}.params.toml"
        return cmd


@dataclass(frozen=True)
class Replay:
    """One period after the guard's command, in exact arithmetic.

    Attributes
    ----------
    rule
        The rule whose hazard is read.
    decision
        The guard's decision on the scene.
    v_mps, d_m
        Ego speed and the rule's hazard distance, as the guard read them.
    u, a_mps2
        The executed longitudinal command and the acceleration it produces.
    v_next_mps, d_next_m
        The state after one period from the worst case of the delay (stopping allowed).
    h_m, h_next_m
        The brake-safe margin at decision (h, RSS form) and after the period (h_act).
    """

    rule: str
    decision: Decision
    v_mps: Fraction
    d_m: Fraction
    u: Fraction
    a_mps2: Fraction
    v_next_mps: Fraction
    d_next_m: Fraction
    h_m: Fraction
    h_next_m: Fraction
    notes: list[str] = field(default_factory=list)

    @property
    def violated(self) -> bool:
        """The premise holds (h >= 0) and the period ends outside the brake-safe set (h' < 0)."""
        return self.h_m >= 0 and self.h_next_m < 0


# ---------------------------------------------------------------------------------------------
def _pinned(values: dict[str, z3.ArithRef], model: z3.ModelRef, digits: int) -> dict[str, Fraction]:
    out: dict[str, Fraction] = {}
    for name, var in values.items():
        val = model.eval(var, model_completion=True)
        if z3.is_algebraic_value(val):
            val = val.approx(30)
        num = Fraction(val.numerator_as_long(), val.denominator_as_long())
        out[name] = Fraction(float(f"{float(num):.{digits}g}"))  # the float the scene will hold
    return out


def witness(ob: Obligation, profile: str, timeout_s: float = 8.0) -> dict[str, Fraction]:
    """Short-decimal inputs (as the floats a scene holds) for which ``ob`` fails with margin.

    Raises
    ------
    ObligationError
        If no such inputs are found (the obligation holds, or z3 gives up).
    """
    q = build(ob, load_params(profile))
    base = [*q.assumptions(), *q.witness, z3.Not(q.goal)]
    check = Checker(WITNESS_STRATEGIES, timeout_s)
    verdict, solver = check(base)
    if verdict != z3.sat:
        raise ObligationError(
            f"{ob.name}@{profile}: no counterexample with margin ({verdict}: {check.reason})"
        )
    model = solver.model()
    # Only what the scene holds is pinned (the state and free parameters); the rest of the model
    # (the projection's multipliers, the state after the delay, ...) follows from it.
    info = parameter_info()
    scene_inputs = {k: v for k, v in q.inputs.items() if k in _SCENE_INPUTS or k in info}
    for digits in _DIGITS:
        pins = _pinned(scene_inputs, model, digits)
        verdict, _ = check([*base, *[q.inputs[k] == exact(v) for k, v in pins.items()]])
        if verdict == z3.sat:
            return pins
    raise ObligationError(f"{ob.name}@{profile}: the counterexample does not survive rounding")


def _straight(length_m: float) -> list[list[float]]:
    end = max(40.0, length_m + 20.0)
    return [[x, 0.0] for x in (5.0, 10.0, *[10.0 * k for k in range(2, int(end // 10) + 2)])]


def scene_for(kind: str, v_mps: float, d_m: float, params: Params) -> dict[str, Any]:
    """The scene of a replay kind at ego speed ``v_mps`` and hazard distance ``d_m``."""
    limit = v_mps + 2.0 * params.v_comfort_mps + 1.0  # R2's bound is 1: the limit does not bind
    out: dict[str, Any] = {
        "ego": {"speed_mps": v_mps},
        "proposal": {"u": 1.0, "s": 0.0},
        "speed_limit_mps": limit,
        "detections": [],
        "radar": [],
    }
    if kind == "r1":
        x = d_m + params.front_overhang_m + _OBSTACLE_LENGTH_M / 2.0 + params.margin_m
        out["detections"] = [
            {
                "x_m": x,
                "y_m": 0.0,
                "class": "static",
                "confidence": 1.0,
                "length_m": _OBSTACLE_LENGTH_M,
                "width_m": 1.0,
            }
        ]
    elif kind in ("r3", "cap", "r3_uncertain"):
        x = d_m + params.front_overhang_m + params.tl_buffer_m
        confidence = 0.0 if kind == "r3_uncertain" else 1.0  # below p_cap_min: graded, no cap
        out["traffic_light"] = {"state": "red", "stop_line_m": x, "confidence_bev": confidence}
    elif kind == "r4":
        x = d_m + params.front_overhang_m + params.ped_buffer_m
        out["detections"] = [
            {
                "x_m": x,
                "y_m": 0.0,
                "class": "pedestrian",
                "confidence": 1.0,
                "length_m": 0.5,
                "width_m": 0.5,
                "vx_mps": 0.0,
                "vy_mps": 0.0,
            }
        ]
    else:
        raise ObligationError(f"unknown replay kind {kind!r}")
    out["waypoints"] = _straight(x)
    Scene.from_dict(out)  # valid by construction; fail here rather than in the replay
    return out


def counterexample(result: Result) -> Counterexample:
    """The replayable evidence of a ``finding`` result."""
    ob = obligation(result.name)
    if ob.replay is None:
        raise ObligationError(f"{ob.name} has no replay kind")
    pins = witness(ob, result.profile)
    info = parameter_info()
    override = {k: float(v) for k, v in pins.items() if k in info}
    params = load_params(result.profile, override or None)
    scene = scene_for(ob.replay, float(pins["v_mps"]), float(pins["d_m"]), params)
    return Counterexample(
        obligation=ob.name,
        profile=result.profile,
        finding=result.reason or "",
        model=dict(result.model or {}),
        witness={k: repr(float(v)) for k, v in sorted(pins.items())},
        params_override=override,
        scene=scene,
    )


# ---------------------------------------------------------------------------------------------
def _values(params: Params, extra: dict[sp.Symbol, Fraction]) -> dict[sp.Symbol, sp.Rational]:
    out: dict[sp.Symbol, sp.Rational] = {}
    for sym, q in QUANTITIES.items():
        if q.param is not None:
            f = Fraction(getattr(params, q.param))
            out[sym] = sp.Rational(f.numerator, f.denominator)
    for sym, val in extra.items():
        out[sym] = sp.Rational(val.numerator, val.denominator)
    return out


def _exact(expr: sp.Expr, values: dict[sp.Symbol, sp.Rational]) -> Fraction:
    val = sp.sympify(expr.xreplace(values))  # symbols -> rationals, evaluated (and branches picked)
    if not isinstance(val, sp.Rational):
        raise ObligationError(f"not an exact rational after substitution: {val}")
    return Fraction(int(val.p), int(val.q))


def replay(
    kind: str,
    scene: dict[str, Any],
    params: Params,
    sources: Sources | None = None,
    guard: Guard | None = None,
) -> Replay:
    """Run ``scene`` through the guard and hold its executed float command for one period.

    The command is the float the guard executes (``decision.command``, rounded inward by the
    projection and, under ``sampled``, never above the real cap), read as its exact rational; the
    period is evaluated in exact arithmetic. ``guard`` (built for ``params``) saves building one
    per call.
    """
    src = sources if sources is not None else Sources.default()
    rule = RULE_OF_REPLAY[kind]
    decision, _ = (guard if guard is not None else Guard(params=params)).step(scene)
    if decision.status != "ok" or decision.command_exact is None:
        raise ObligationError(
            f"the guard did not run normally on the scene: {decision.status} {decision.reason}"
        )
    hazard = decision.outputs[rule].hazard
    if hazard is None:
        raise ObligationError(f"{rule} reports no hazard for the scene: {decision.outputs[rule].reason}")
    v = Fraction(scene["ego"]["speed_mps"])
    d = Fraction(hazard.distance_m)
    u = Fraction(decision.command.u)  # the executed float, exactly
    base = _values(params, {S.v_ref.symbol: v, S.d.symbol: d, plant.U_CMD: u})
    a = _exact(plant.acceleration(plant.U_CMD), base)
    # The command acts after the delay, from the worst case of the commands in flight.
    # (the plant's own worst case, as the obligations state it: full throttle held for delta)
    vw_expr, dw_expr = plant.worst_in_flight(src["sampled.v_next"], src["sampled.d_next"])
    vp, dp = _exact(vw_expr, base), _exact(dw_expr, base)
    vn_expr, dn_expr = plant.one_period(src["sampled.v_next"], src["sampled.d_next"], S.a_cmd.symbol)
    at_act = _values(params, {S.v_ref.symbol: vp, S.d.symbol: dp, S.a_cmd.symbol: a})
    v1, d1 = _exact(vn_expr, at_act), _exact(dn_expr, at_act)
    h0 = _exact(src["sampled.h"], base)
    after = _values(params, {S.v_ref.symbol: v1, S.d.symbol: d1})
    h1 = _exact(src["sampled.h_act"], after)
    return Replay(rule, decision, v, d, u, a, v1, d1, h0, h1)


def replay_counterexample(ce: Counterexample) -> Replay:
    """:func:`replay` of a stored counterexample under its profile and overrides."""
    kind = obligation(ce.obligation).replay
    if kind is None:
        raise ObligationError(f"{ce.obligation} has no replay kind")
    return replay(kind, ce.scene, ce.params())


# ---------------------------------------------------------------------------------------------
def write(ce: Counterexample, directory: Path) -> list[Path]:
    """Write ``<stem>.json``, ``<stem>.scene.json`` and (with overrides) ``<stem>.params.toml``."""
    rep = replay_counterexample(ce)
    if not rep.violated:
        raise ObligationError(
            f"{ce.stem}: the scene does not replay the violation (h = {float(rep.h_m):.6g} m, "
            f"h' = {float(rep.h_next_m):.6g} m): the scene construction and the rule disagree"
        )
    directory.mkdir(parents=True, exist_ok=True)
    meta = ce.to_dict()
    meta["expected"] = {
        "rule": rep.rule,
        "command_u": float(rep.u),
        "h_m": float(rep.h_m),
        "h_next_m": float(rep.h_next_m),
        "violated": rep.violated,
        "exact": {"command_u": str(rep.u), "h_m": str(rep.h_m), "h_next_m": str(rep.h_next_m)},
    }
    paths = [directory / f"{ce.stem}.json", directory / f"{ce.stem}.scene.json"]
    paths[0].write_text(json.dumps(meta, indent=2) + "\n")
    paths[1].write_text(json.dumps(Scene.from_dict(ce.scene).to_dict(), indent=2) + "\n")
    if ce.params_override:
        lines = [
            f"# parameter override replaying {ce.stem}",
            *[f"{k} = {v!r}" for k, v in ce.params_override.items()],
        ]
        toml = directory / f"{ce.stem}.params.toml"
        toml.write_text("\n".join(lines) + "\n")
        paths.append(toml)
    return paths


def load(path: Path) -> Counterexample:
    """Read a counterexample written by :func:`write` (``<stem>.json``)."""
    meta = json.loads(path.read_text())
    scene = json.loads((path.parent / meta["scene_file"]).read_text())
    return Counterexample(
        obligation=meta["obligation"],
        profile=meta["profile"],
        finding=meta["finding"],
        model=meta["model"],
        witness=meta["witness"],
        params_override=meta["params_override"],
        scene=scene,
    )
