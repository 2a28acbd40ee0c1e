"""The five safety rules (paper §3.2, Table 1), in a registry.

Adding a rule is one module with a class satisfying :class:`~nsguard_ref.rules.base.Rule` (its
``links`` declare the paper items it implements, the derivations it uses and its obligations) plus
one line in :data:`RULES` (and its row in ``spec/rules.toml``).
"""

from __future__ import annotations

from nsguard_ref.rules.base import Hazard, Rule, RuleContext, RuleOutput
from nsguard_ref.rules.r1_collision import R1Collision
from nsguard_ref.rules.r2_speed import R2SpeedLimit
from nsguard_ref.rules.r3_red_light import R3RedLight
from nsguard_ref.rules.r4_pedestrian import R4Pedestrian
from nsguard_ref.rules.r5_steering import R5Steering
from nsguard_ref.rules.track import Track

RULES: tuple[Rule, ...] = (R1Collision(), R2SpeedLimit(), R3RedLight(), R4Pedestrian(), R5Steering())
"""Every rule, in the order of the bound vector g_act (paper Eq. 4)."""

__all__ = ["RULES", "Hazard", "Rule", "RuleContext", "RuleOutput", "Track"]
