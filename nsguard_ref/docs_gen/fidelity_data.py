"""The rows of the paper-fidelity table: each equation of §3, each line of Algorithm 1, each rule
of Table 1 and each sub-step of R1, with the code that implements it and the tests that hold it
there (``tests/test_docs.py`` checks every reference)."""

from __future__ import annotations

from nsguard_ref.docs_gen.fidelity_row import FidelityRow
from nsguard_ref.docs_gen.paper_equations import PAPER_EQUATIONS
from nsguard_ref.paper_refs import refs, render_refs
from nsguard_ref.rules import RULES, Rule

__all__ = ["FIDELITY", "RULE_TESTS"]


def _eq(n: int, tests: tuple[str, ...]) -> FidelityRow:
    eq = PAPER_EQUATIONS[n - 1]
    return FidelityRow("§3 equations", f"Eq. {n}", eq.title, eq.code, tests, refs(f"Eq. {n}"))


RULE_TESTS: dict[str, tuple[str, ...]] = {
    "R1": (
        "tests/test_rules.py::test_r1_v_allow_boundary_with_a_leader_pulling_away",
        "tests/test_examples.py::test_each_example_has_its_documented_outcome",
    ),
    "R2": (
        "tests/test_rules.py::test_r2_speed_limit_bound",
        "tests/test_rules.py::test_r2_uses_the_urban_ceiling_without_a_limit",
    ),
    "R3": (
        "tests/test_rules.py::test_r3_stop_boundary",
        "tests/test_rules.py::test_r3_confidence_grades_the_bound_and_falls_back_to_the_detector",
    ),
    "R4": (
        "tests/test_rules.py::test_r4_corridor_boundary",
        "tests/test_rules.py::test_r4_worst_case_closing_speed",
    ),
    "R5": (
        "tests/test_rules.py::test_r5_cap_boundary",
        "tests/test_derivations.py::test_lateral_acceleration_at_the_cap_is_the_limit",
    ),
}
"""The tests that hold each rule of Table 1 (the rest of its row comes from the rule's links)."""


def _rule_row(rule: Rule) -> FidelityRow:
    """The Table 1 row of ``rule``, from its declared links: the rule's class and the derivations
    its composition uses, the equations and lines of Algorithm 1 it implements."""
    cls = type(rule)
    where = render_refs(r for r in rule.links.paper if r.kind in ("eq", "alg"))
    return FidelityRow(
        "Table 1",
        rule.name,
        f"{rule.title.lower()} (g_{rule.bound}); {where}",
        (
            f"{cls.__module__}:{cls.__qualname__}",
            *(f"nsguard_ref.derivations.{d}:DERIVATION" for d in rule.links.derivations),
        ),
        RULE_TESTS.get(rule.name, ()),
        (rule.links.rule,),
    )


_TD = "tests/test_derivations.py::"
_TG = "tests/test_guard.py::"
_TR = "tests/test_rules.py::"
_TP = "tests/test_projection.py::"
_TS = "tests/test_scene.py::"
_TE = "tests/test_examples.py::"
_R1 = "nsguard_ref.rules.r1_collision:"
_R1O = "nsguard_ref.rules.r1_objects:"
_FK = "nsguard_ref.fast.kernels:RuleKernels."

FIDELITY: tuple[FidelityRow, ...] = (
    _eq(
        1,
        (
            "tests/test_commands.py::test_known_answers",
            "tests/test_commands.py::test_command_round_trips_exactly_through_controls",
        ),
    ),
    _eq(
        2,
        (
            _TS + "test_from_dict_reads_every_field_of_the_hand_written_scene",
            "tests/test_carla_adapter.py::test_carla_controls_round_trip_exactly",
        ),
    ),
    _eq(
        3,
        (
            _TS + "test_from_dict_reads_every_field_of_the_hand_written_scene",
            _TS + "test_invalid_input_raises_scene_error_naming_field_and_value",
        ),
    ),
    _eq(
        4,
        (
            _TG + "test_every_bound_is_in_range_and_full_brake_is_admissible",
            _TG + "test_decision_json_has_the_documented_keys",
        ),
    ),
    _eq(5, (_TR + "test_r1_gate_boundary_at_corridor_half_width",)),
    _eq(
        6,
        (
            _TR + "test_r1_gate_boundary_at_corridor_half_width",
            _TR + "test_r1_channel_b_alone_brakes_on_path_and_not_off_path",
        ),
    ),
    _eq(
        7,
        (
            _TD + "test_d_safe_known_answers_both_cases",
            _TD + "test_v_allow_known_answers_invert_d_safe",
            _TD + "test_d_safe_is_continuous_at_v_obs_zero",
            _TD + "test_eq7_is_rss_without_acceleration_during_the_delay",
        ),
    ),
    _eq(8, (_TD + "test_template_known_answers", _TR + "test_r3_stop_boundary")),
    _eq(
        9,
        (
            _TG + "test_the_same_scenes_in_the_same_order_give_the_same_decisions",
            _TG + "test_the_guard_only_slows_and_only_straightens",
        ),
    ),
    _eq(
        10,
        (
            "tests/test_lowerings.py::test_cvxpy_constraints_and_D_are_the_same_rows",
            "tests/test_plot.py::test_axis_aligned_polygon_is_the_rectangle_of_the_bounds",
            "tests/test_plot.py::test_coupled_rows_are_drawn_and_the_polygon_is_exactly_C",
        ),
    ),
    _eq(
        11,
        (
            _TP + "test_axis_aligned_projection_equals_coordinate_clamp_exactly",
            _TP + "test_random_coupled_projection_equals_brute_force",
        ),
    ),
    FidelityRow(
        "Algorithm 1",
        "require / ensure",
        "observation, proposal x0 and ego speed in; x* out",
        ("nsguard_ref.guard:Guard.step", "nsguard_ref.guard:Decision"),
        (_TG + "test_decision_json_has_the_documented_keys",),
        refs("Alg. 1"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 1",
        "extract the scene state (K, B, V, W)",
        ("nsguard_ref.scene:Scene.from_dict", "nsguard_ref.adapters.carla:GuardedAgent"),
        (
            _TS + "test_from_dict_reads_every_field_of_the_hand_written_scene",
            _TG + "test_bad_input_raises_in_the_api_and_fails_safe_at_runtime",
        ),
        refs("Alg. 1 line 1"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 2",
        "build the path polyline; test for bypass intent",
        ("nsguard_ref.geometry:Path.from_waypoints", _R1O + "bypass_intent"),
        (_TR + "test_r1_bypass_intent_tightens_the_corridor", _TE + "test_bypass_defers_to_the_evasive_plan"),
        refs("Alg. 1 line 2"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 3",
        "g_coll from the path-gated channels; coast / recovery",
        (_R1 + "R1Collision.evaluate", _R1 + "R1Collision.obstacles", "nsguard_ref.rules.track:Track"),
        (
            _TR + "test_r1_channel_b_alone_brakes_on_path_and_not_off_path",
            _TR + "test_r1_coast_holds_a_confirmed_obstacle_then_releases",
        ),
        refs("Alg. 1 line 3", "R1"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 4",
        "g_speed, g_red, g_ped",
        (
            "nsguard_ref.rules.r2_speed:R2SpeedLimit.evaluate",
            "nsguard_ref.rules.r3_red_light:R3RedLight.evaluate",
            "nsguard_ref.rules.r4_pedestrian:R4Pedestrian.evaluate",
        ),
        (_TR + "test_r2_speed_limit_bound", _TR + "test_r3_stop_boundary", _TR + "test_r4_corridor_boundary"),
        refs("Alg. 1 line 4", "R2", "R3", "R4"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 5",
        "g_lat = s_max(v_ego)",
        ("nsguard_ref.rules.r5_steering:R5Steering.evaluate", "nsguard_ref.formulas:Formulas.s_max"),
        (_TR + "test_r5_cap_boundary", _TD + "test_s_max_known_answers_and_singular_limit"),
        refs("Alg. 1 line 5", "R5"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 6",
        "assemble g(o) from the rule outputs and the actuator limits",
        ("nsguard_ref.guard:Guard.bounds", "nsguard_ref.constraints:RulesTable.g"),
        (_TG + "test_every_bound_is_in_range_and_full_brake_is_admissible",),
        refs("Alg. 1 line 6", "Eq. 10"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 7",
        "solve the projection onto C(o)",
        ("nsguard_ref.guard:Guard.restrict", "nsguard_ref.projection:Projector.project"),
        (
            _TP + "test_random_coupled_projection_equals_brute_force",
            _TG + "test_guarding_the_executed_command_again_changes_nothing",
        ),
        refs("Alg. 1 line 7", "Eq. 11"),
    ),
    FidelityRow(
        "Algorithm 1",
        "line 8",
        "return x*",
        ("nsguard_ref.guard:Guard.step", "nsguard_ref.guard:Decision.to_dict"),
        (
            _TG + "test_the_binding_rules_bound_equals_the_executed_command",
            _TE + "test_cli_guard_prints_the_documented_keys_for_every_example",
        ),
        refs("Alg. 1 line 8"),
    ),
    *(_rule_row(rule) for rule in RULES),
    FidelityRow(
        "R1 steps",
        "path (step 1)",
        "polyline from the waypoints (Eq. 5)",
        ("nsguard_ref.geometry:Path.from_waypoints", "nsguard_ref.guard:Guard.reason"),
        (_TR + "test_r1_gate_boundary_at_corridor_half_width",),
        refs("R1 path", "R1 step 1", "Eq. 5"),
    ),
    FidelityRow(
        "R1 steps",
        "gate (step 2)",
        "point-to-polyline distance within ω (Eq. 6)",
        ("nsguard_ref.geometry:Path.project", _R1 + "R1Collision._assess"),
        (_TR + "test_r1_gate_boundary_at_corridor_half_width",),
        refs("R1 gate", "R1 step 2", "Eq. 6"),
    ),
    FidelityRow(
        "R1 steps",
        "bypass",
        "sustained lateral excursion tightens the corridor",
        (_R1O + "bypass_intent", _R1 + "R1Collision._assess"),
        (_TR + "test_r1_bypass_intent_tightens_the_corridor", _TE + "test_bypass_defers_to_the_evasive_plan"),
        refs("R1 bypass"),
    ),
    FidelityRow(
        "R1 steps",
        "channel A (step 3)",
        "class-aware detections; v_obs from the radar return nearest the detection's box (within "
        "r_assoc), else its reported velocity along the path, else 0: the paper's static "
        "assumption (the sampled-data proofs take R1's obstacle as static; not conservative for "
        "an oncoming car seen without radar or velocity)",
        (
            _R1 + "R1Collision.obstacles",
            _R1O + "detection_speed",
            _R1O + "box_distance_m",
            _R1O + "path_tangent",
            _R1O + "obstacle_speed",
            _R1O + "SOLID_CLASSES",
        ),
        (
            _TR + "test_r1_detection_without_radar_is_static_and_radar_supplies_velocity",
            _TR + "test_r1_oncoming_car_without_radar_brakes_on_its_reported_velocity",
            _TR + "test_r1_reported_velocity_is_its_component_along_the_path",
            _TR + "test_r1_radar_at_the_rear_bumper_fuses_and_far_from_the_box_does_not",
            _TR + "test_r1_ignores_pedestrians_low_confidence_and_objects_behind",
        ),
        refs("R1 channel A", "R1 step 3"),
    ),
    FidelityRow(
        "R1 steps",
        "channel B (step 3)",
        "class-agnostic radar, path-gated",
        (_R1 + "R1Collision.obstacles", _R1O + "obstacle_speed"),
        (
            _TR + "test_r1_channel_b_alone_brakes_on_path_and_not_off_path",
            _TE + "test_radar_only_debris_is_caught_by_channel_b",
        ),
        refs("R1 channel B", "R1 step 3"),
    ),
    FidelityRow(
        "R1 steps",
        "safe distance to bound (step 4)",
        "gap, d_safe (Eq. 7) → v_allow → template",
        (
            _R1 + "R1Collision._assess",
            _R1 + "R1Collision._bound",
            "nsguard_ref.formulas:Formulas.v_allow_mps",
        ),
        (
            _TR + "test_r1_v_allow_boundary_with_a_leader_pulling_away",
            _TD + "test_v_allow_is_the_exact_inverse_of_d_safe_symbolically",
        ),
        refs("R1 v_allow", "R1 step 4"),
    ),
    FidelityRow(
        "R1 steps",
        "emergency cap",
        "a critical gap forces full brake",
        (_R1 + "R1Collision._bound",),
        (_TR + "test_r1_emergency_cap_boundary",),
        refs("R1 emergency cap", "R1 bound"),
    ),
    FidelityRow(
        "R1 steps",
        "throttle block",
        "no throttle toward an obstacle not pulling away",
        (_R1 + "R1Collision._bound",),
        (
            _TR + "test_r1_throttle_block_boundary_at_pull_away_speed",
            _TE + "test_radar_only_debris_is_caught_by_channel_b",
        ),
        refs("R1 throttle block", "R1 bound"),
    ),
    FidelityRow(
        "R1 steps",
        "coast / recovery",
        "a confirmed obstacle that briefly vanishes keeps its bound",
        (_R1 + "R1Collision.evaluate", "nsguard_ref.rules.track:Track", "nsguard_ref.guard:GuardState"),
        (
            _TR + "test_r1_coast_holds_a_confirmed_obstacle_then_releases",
            _TE + "test_coast_sequence_keeps_the_bound_while_the_car_is_hidden",
        ),
        refs("R1 coast"),
    ),
    FidelityRow(
        "R1 steps",
        "near the ego (beyond the paper)",
        "not in the paper: the gate of Eq. 6 only sees objects projecting ahead on the path; here "
        "an object touching the ego's footprint or its first d_emergency (gap along the heading "
        "<= d_emergency) gets the emergency cap whatever the path (DESIGN §11, R1 never blind)",
        (_R1O + "near_ego_gap_m", _R1 + "R1Collision._assess", _FK + "r1_obstacles"),
        (
            "tests/test_r1_never_blind.py::test_each_reproducer_brakes_in_the_reference_and_the_fast_guard",
            "tests/test_r1_never_blind.py::test_objects_clear_of_the_ego_footprint_are_not_near_it",
            "tests/test_r1_never_blind.py::test_near_ego_and_degenerate_paths_agree_between_fast_and_reference",
        ),
        refs("R1 near ego"),
    ),
    FidelityRow(
        "R1 steps",
        "path reach (beyond the paper)",
        "not in the paper: Eq. 5 uses the waypoints as given; here a path shorter than the "
        "stopping distance l_front + margin + d_safe(v_ego, 0) is extended along its last segment, "
        "and one that never moves or goes backwards is replaced by the ego heading",
        (
            "nsguard_ref.geometry:Path.reaching",
            _R1 + "R1Collision.path_for",
            _FK + "r1_path",
        ),
        (
            "tests/test_r1_never_blind.py::test_known_answer_path_is_extended_to_the_stopping_distance",
            "tests/test_r1_never_blind.py::test_stopping_reach_of_the_fast_guard_is_the_scalar_twin",
        ),
        refs("R1 path reach"),
    ),
)
"""The paper-fidelity table (``docs/fidelity.md``); ``tests/test_docs.py`` checks every reference."""
