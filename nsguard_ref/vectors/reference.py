"""Running the reference for the vectors: guards per (profile, override), and one step or one
sequence of steps as a case with the reference's answer.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

from nsguard_ref.errors import NsguardError
from nsguard_ref.guard import Decision, Guard, GuardState
from nsguard_ref.params import Params, load_params
from nsguard_ref.scene import Scene


class Reference:
    """Guards per (profile, override), built once."""

    def __init__(self) -> None:
        self._guards: dict[tuple[str, str], Guard] = {}

    def params(self, profile: str, override: Mapping[str, Any] | None) -> Params:
        base = load_params(profile)
        return base.replace(**override) if override else base

    def guard(self, profile: str, override: Mapping[str, Any] | None) -> Guard:
        key = (profile, json.dumps(override or {}, sort_keys=True))
        if key not in self._guards:
            self._guards[key] = Guard(params=self.params(profile, override))
        return self._guards[key]


def fraction(q: Fraction) -> str:
    return str(q)


def _expected(d: Decision) -> dict[str, Any]:
    out: dict[str, Any] = {"status": d.status, "command": d.command.to_dict()}
    if d.certificate is not None:
        u, s = d.certificate.x_exact
        out["command_exact"] = {"u": fraction(u), "s": fraction(s)}
    out["bounds"] = dict(d.bounds)
    out["binding"] = list(d.binding)
    out["intervened"] = d.intervened
    details = d.to_dict()["details"]
    out["details"] = {k: v for k, v in details.items() if d.outputs[k].active}
    return out


def step_case(
    ref: Reference,
    name: str,
    description: str,
    scene: dict[str, Any],
    profile: str = "paper",
    override: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    guard = ref.guard(profile, override)
    decision, _ = guard.step(scene)
    if decision.status != "ok":
        raise NsguardError(f"vector {name}: the reference did not accept the scene: {decision.reason}")
    case: dict[str, Any] = {"name": name, "kind": "step", "description": description, "profile": profile}
    if override:
        case["params_override"] = dict(override)
    case["scene"] = Scene.from_dict(scene).to_dict()
    case["expected"] = _expected(decision)
    return case


def sequence_case(
    ref: Reference,
    name: str,
    description: str,
    scenes: Sequence[dict[str, Any]],
    profile: str = "paper",
) -> dict[str, Any]:
    guard = ref.guard(profile, None)
    state: GuardState | None = None
    steps = []
    for i, raw in enumerate(scenes):
        sc = Scene.from_dict({**raw, "episode": name, "step": i})
        decision, state = guard.step(sc, state)
        steps.append({"scene": sc.to_dict(), "expected": _expected(decision)})
    return {"name": name, "kind": "sequence", "description": description, "profile": profile, "steps": steps}
