"""The bench's figures carry their targets and say which are met (measured, never asserted)."""

from __future__ import annotations

import pytest

from nsguard_ref.bench import BenchReport, Figure, check_throughput, judge, startup_figures


def test_judge_marks_a_figure_against_its_limit_and_leaves_an_unmeasured_one_open() -> None:
    fast = Figure("fast_guard", "fast guard", 1.5e6, "steps/s")
    assert judge(fast, at_least=2e6).met is False and judge(fast, at_least=1e6).met is True
    assert judge(Figure("prove", "prove", 61.0, "s"), at_most=60.0).met is False
    assert judge(Figure("prove", "prove", None, "s", note="not measured"), at_most=60.0).met is None


def test_the_report_lists_met_and_missed_targets() -> None:
    report = BenchReport(
        [
            judge(Figure("a", "figure a", 10.0, "s", target="<= 20 s"), at_most=20.0),
            judge(Figure("b", "figure b", 30.0, "s", target="<= 20 s"), at_most=20.0),
            Figure("c", "figure c", 1.0, "s"),
        ],
        {"cpus": 2, "load_start": "0", "load_end": "0", "python": "3", "numpy": "2"},
    )
    text = report.to_text()
    assert "targets met: 1 of 2 (not met: b)" in text
    assert report.to_dict()["targets"] == {"met": ["a"], "not_met": ["b"]}


def test_startup_figures_are_judged_against_one_second() -> None:
    figs = {f.key: f for f in startup_figures(repeats=1)}
    assert set(figs) == {"import_time", "cli_help", "import_runtime"}
    assert figs["cli_help"].met is not None and figs["import_runtime"].met is None


@pytest.mark.slow
def test_check_throughput_measures_both_formats_and_memory_on_one_trace() -> None:
    figs = {f.key: f for f in check_throughput(600, steps_per_episode=200)}
    assert set(figs) == {"check", "check_parquet", "check_memory"}
    for key in ("check", "check_parquet"):
        assert figs[key].value is not None, figs[key].note
        assert figs[key].extra["classes"]["agree"] == 600 and figs[key].met is not None
    assert figs["check_memory"].value is not None and figs["check_memory"].value > 0
