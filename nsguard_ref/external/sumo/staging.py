"""The episode's hazard scripted through TraCI: the lights it sets (:class:`Signals`) and the
actors it adds and drives as the ego progresses (:class:`Stage`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from nsguard_ref.external.sumo.corridor import CUTTER_DEPART_M, EGO, EGO_DEPART_M, EGO_LANE, SumoScenario


@dataclass
class Signals:
    """Traffic-light states written by the scenario (full link-state strings per light)."""

    tls: ModuleType
    links: dict[str, list[tuple[str, str]]]  # tls -> per link index (incoming lane, outgoing lane)

    def states(
        self,
        tls_id: str,
        *,
        green_from: Sequence[str],
        minor_from: Sequence[str] = (),
        crossing: Sequence[str] = (),
    ) -> str:
        out = []
        for inc, outgoing in self.links[tls_id]:
            edge = inc.rsplit("_", 1)[0]
            if any(outgoing.startswith(c) for c in crossing) or edge in green_from:
                out.append("G")
            elif edge in minor_from:
                out.append("g")
            else:
                out.append("r")
        return "".join(out)

    def set(self, tls_id: str, state: str) -> None:
        self.tls.setRedYellowGreenState(tls_id, state)


class Stage:
    """Scripts the episode's hazard through TraCI, triggered by the ego's progress."""

    def __init__(self, scn: SumoScenario, c: Any, signals: Signals, ego_green: dict[str, str]) -> None:
        self.scn, self.c, self.signals, self.ego_green = scn, c, signals, ego_green
        self.phase = "armed"
        self.t_mark = 0.0
        if scn.kind == "leader":
            c.vehicle.add(
                "leader",
                "r_turn",
                typeID="car",
                departLane=str(EGO_LANE),
                departPos=str(5.0 + scn.leader_gap_m),
                departSpeed=str(scn.leader_speed_mps),
            )
            c.vehicle.setMaxSpeed("leader", scn.leader_speed_mps)
        elif scn.kind == "cut_in":
            c.vehicle.add(
                "cutter",
                "r_ego",
                typeID="car",
                departLane="2",
                departPos=str(CUTTER_DEPART_M),
                departSpeed=str(scn.cutin_speed_mps),
            )
            c.vehicle.setMaxSpeed("cutter", scn.cutin_speed_mps)
            c.vehicle.setLaneChangeMode("cutter", 0)
        elif scn.kind == "obstacle":
            c.vehicle.add(
                "obstacle",
                "r_obs",
                typeID="debris" if scn.obstacle_kind == "debris" else "car",
                departLane=str(EGO_LANE),
                departPos=str(scn.obstacle_at_m),
                departSpeed="0",
            )

    def update(self, now: float, ego_distance_m: float) -> None:
        c, scn = self.c, self.scn
        if scn.kind == "obstacle" and "obstacle" in c.vehicle.getIDList():
            if self.phase == "armed":
                c.vehicle.setSpeedMode("obstacle", 0)
                c.vehicle.setLaneChangeMode("obstacle", 0)
                self.phase = "standing"
            c.vehicle.setSpeed("obstacle", 0.0)
        elif scn.kind == "leader" and "leader" in c.vehicle.getIDList():
            lead_dist = c.vehicle.getDistance("leader") + 5.0 + scn.leader_gap_m
            if self.phase == "armed" and lead_dist >= scn.leader_stop_at_m:
                c.vehicle.setSpeed("leader", 0.0)
                self.phase, self.t_mark = "stopped", now
            elif self.phase == "stopped" and c.vehicle.getSpeed("leader") < 0.1 and now - self.t_mark > 1.0:
                self.phase, self.t_mark = "waiting", now
            elif self.phase == "waiting" and now - self.t_mark >= scn.leader_stop_s:
                c.vehicle.setSpeed("leader", -1.0)
                self.phase = "done"
        elif scn.kind == "red_light":
            nxt = c.vehicle.getNextTLS(EGO)
            if self.phase == "armed" and nxt and nxt[0][0] == "A0" and nxt[0][2] <= scn.red_trigger_m:
                self.signals.set("A0", self.signals.states("A0", green_from=("bottom0A0", "top0A0")))
                v = max(c.vehicle.getSpeed(EGO), 1.0)
                eta = nxt[0][2] / v
                length = c.lane.getLength("bottom0A0_1")
                for k, lag in enumerate((0.0, 1.5)):
                    pos = max(0.0, length - 12.0 * (eta + lag) - 2.0)
                    c.vehicle.add(
                        f"cross{k}",
                        "r_cross",
                        typeID="car",
                        departLane="1",
                        departPos=str(pos),
                        departSpeed="12",
                    )
                self.phase, self.t_mark = "red", now
            elif self.phase == "red" and now - self.t_mark >= scn.red_duration_s:
                self.signals.set("A0", self.ego_green["A0"])
                self.phase = "done"
        elif scn.kind == "pedestrian":
            nxt = c.vehicle.getNextTLS(EGO)
            if self.phase == "armed" and nxt and nxt[0][0] == "B0" and nxt[0][2] <= scn.ped_trigger_m:
                walk = self.signals.states(
                    "B0", green_from=(), minor_from=("A0B0", "B0A0", "right0B0"), crossing=(":B0_c3",)
                )
                self.signals.set("B0", walk)
                length = c.lane.getLength("A0B0_0")
                for k in range(scn.ped_count):
                    pid = f"ped{k}"
                    c.person.add(pid, "A0B0", length - 1.0 - 0.8 * k, depart=now)
                    c.person.appendWalkingStage(pid, ["A0B0", "B0A0"], 20.0, speed=scn.ped_speed_mps)
                self.phase, self.t_mark = "walking", now
            elif self.phase == "walking" and now - self.t_mark >= 20.0:
                self.signals.set("B0", self.ego_green["B0"])
                self.phase = "done"
        elif scn.kind == "cut_in" and self.phase == "armed" and "cutter" in c.vehicle.getIDList():
            # gap along the shared route (both drive EGO_ROUTE), bumper to bumper
            gap = (c.vehicle.getDistance("cutter") + CUTTER_DEPART_M - c.vehicle.getLength("cutter")) - (
                ego_distance_m + EGO_DEPART_M
            )
            if 0.0 < gap <= scn.cutin_gap_m and not c.vehicle.getLaneID("cutter").startswith(":"):
                c.vehicle.changeLane("cutter", EGO_LANE, 5.0)
                self.phase = "done"
