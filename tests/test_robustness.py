"""Nothing crashes, nothing is unchecked (issue 13): every reproducer of the issue as a test.

Overflow, exceptions inside reasoning and projection, a corrupted float solution, the CLI's
reading and writing, damaged traces in ``check``, long values in messages.
"""

from __future__ import annotations

import contextlib
import copy
import gzip
import io
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from nsguard_ref.cli import main
from nsguard_ref.errors import SceneError
from nsguard_ref.guard import Guard
from nsguard_ref.jsonio import dumps, loads
from nsguard_ref.oracle import STREAM_ERROR_EXIT, check_trace
from nsguard_ref.projection import Projection
from nsguard_ref.rules import RULES
from nsguard_ref.testing.builders import scene_dict

GUARD = Guard("paper")


def base() -> dict[str, Any]:
    car = {"x_m": 20.0, "y_m": 0.0, "class": "vehicle", "confidence": 0.9, "length_m": 4.0, "width_m": 1.8}
    return copy.deepcopy(scene_dict(10.0, u=0.6, detections=[car]))


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# ----------------------------------------------------------------------------- overflow and domain


@pytest.mark.parametrize(
    ("where", "value", "field"),
    [
        (("ego", "speed_mps"), 1.3e155, "ego.speed_mps"),
        (("radar", 0, "radial_velocity_mps"), 1.3e155, "radar[0].radial_velocity_mps"),
        (("waypoints", 0, 0), 1e200, "waypoints[0][0]"),
        (("detections", 0, "x_m"), 1e200, "detections[0].x_m"),
    ],
)
def test_huge_numbers_are_invalid_input_naming_the_field(
    where: tuple[Any, ...], value: float, field: str
) -> None:
    """Above the physical domain (spec/scene.schema.json): fail-safe, the field named, no OverflowError."""
    sc = base()
    sc["radar"] = [{"x_m": 20.0, "y_m": 0.0, "radial_velocity_mps": -1.0}]
    target: Any = sc
    for key in where[:-1]:
        target = target[key]
    target[where[-1]] = value
    d, _ = GUARD.step(sc)
    assert d.status == "invalid_input" and d.command.u == -1.0 and d.command.s == 0.0
    assert d.reason is not None and d.reason.startswith(field + ":") and "physical domain" in d.reason


def test_an_exception_inside_a_rule_fails_safe_and_names_it(monkeypatch: pytest.MonkeyPatch) -> None:
    r1 = RULES[0]

    def boom(ctx: Any) -> Any:
        raise OverflowError("(34, 'Numerical result out of range')")

    monkeypatch.setattr(type(r1), "evaluate", lambda self, ctx: boom(ctx))
    d, _ = Guard("paper").step(base())
    assert d.status == "invalid_input" and d.command.u == -1.0
    assert d.reason is not None and d.reason.startswith("OverflowError while reasoning")


@pytest.mark.parametrize("exc", [RuntimeError("solver crashed"), MemoryError()])
def test_any_exception_inside_the_projection_fails_safe(
    monkeypatch: pytest.MonkeyPatch, exc: Exception
) -> None:
    g = Guard("paper")

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise exc

    monkeypatch.setattr(g.projector, "project", broken)
    d, _ = g.step(base())
    assert d.status == "projection_failed" and d.command.u == -1.0 and d.certificate is None
    assert d.reason is not None and d.reason.startswith(type(exc).__name__)


def test_a_float_solution_that_is_not_the_certified_x_star_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The float x is inside C (full brake) but 1 away from the exact x*: never executed."""
    g = Guard("paper")
    real = g.projector.project

    def corrupt(*args: Any, **kwargs: Any) -> Projection:
        cert = real(*args, **kwargs)
        object.__setattr__(cert, "x", (-1.0, 0.0))
        return cert

    monkeypatch.setattr(g.projector, "project", corrupt)
    d, _ = g.step(scene_dict(0.0, u=0.2))
    assert d.status == "projection_failed" and "not the rounding of the certified" in (d.reason or "")
    ok, _ = Guard("paper").step(scene_dict(0.0, u=0.2))
    assert ok.certificate is not None and ok.certificate.x_exact == (Fraction(0.2), Fraction(0))


def test_a_50_megabyte_string_gives_a_short_message() -> None:
    sc = base()
    sc["detections"][0]["class"] = "x" * 50_000_000
    d, _ = GUARD.step(sc)
    assert d.status == "invalid_input" and d.reason is not None and len(d.reason) < 400
    assert len(json.dumps(d.to_dict())) < 5_000


# ----------------------------------------------------------------------------- one JSON reader


def test_the_reader_refuses_duplicate_keys_big_integers_and_bad_utf8_naming_why() -> None:
    with pytest.raises(SceneError, match="duplicate key"):
        loads('{"a": 1, "a": 2}')
    with pytest.raises(SceneError, match="integer of 5000 digits"):
        loads("9" * 5000)
    with pytest.raises(SceneError, match="not valid UTF-8 at byte 1"):
        loads(b'"\xff"')
    with pytest.raises(SceneError, match="nested too deeply"):
        loads("[" * 100_000 + "]" * 100_000)
    with pytest.raises(SceneError, match="empty document"):
        loads(b"  \n")
    assert loads(b"\xef\xbb\xbf[1]") == [1]


def test_strict_json_out_writes_non_finite_values_as_null_or_strings() -> None:
    assert json.loads(dumps({"gap_m": float("inf"), "x": float("nan"), "y": [-float("inf")]})) == {
        "gap_m": "inf",
        "x": None,
        "y": ["-inf"],
    }


def _write(tmp_path: Path, data: bytes, name: str = "scene.json") -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(
    ("data", "why"),
    [
        (b"", "empty document"),
        (b"\xff\xfe{}", "not valid UTF-8"),
        (b"[" * 1000 + b"]" * 1000, "nested too deeply"),
        (b'{"ego": ' + b"9" * 5000 + b"}", "digits"),
        (b"{not json", "invalid JSON"),
    ],
)
def test_guard_cli_answers_an_unreadable_file_with_the_fail_safe_naming_the_file(
    tmp_path: Path, data: bytes, why: str
) -> None:
    path = _write(tmp_path, data)
    code, out, err = run_cli(["guard", str(path)])
    doc = json.loads(out)
    assert code == 2 and doc["status"] == "invalid_input" and doc["command"] == {"u": -1.0, "s": 0.0}
    assert str(path) in doc["reason"] and why in doc["reason"] and str(path) in err
    assert "Traceback" not in err


def test_guard_cli_reads_a_bom_and_refuses_duplicate_keys(tmp_path: Path) -> None:
    text = json.dumps(base()).encode()
    code, out, _ = run_cli(["guard", str(_write(tmp_path, b"\xef\xbb\xbf" + text))])
    assert code == 0 and json.loads(out)["status"] == "ok"
    dup = text[:-1] + b', "ego": {"speed_mps": 0.0}}'
    code, out, _ = run_cli(["guard", str(_write(tmp_path, dup))])
    doc = json.loads(out)
    assert code == 2 and "duplicate key" in doc["reason"] and doc["command"]["u"] == -1.0


def test_guard_cli_answers_an_empty_list_with_the_fail_safe(tmp_path: Path) -> None:
    path = _write(tmp_path, b"[]")
    code, out, err = run_cli(["guard", str(path)])
    (doc,) = json.loads(out)
    assert code == 1 and doc["status"] == "invalid_input" and str(path) in doc["reason"]
    assert "empty list" in err


def test_guard_cli_writes_a_whole_document_when_a_detail_is_infinite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    r1 = RULES[0]
    real = type(r1).evaluate

    def with_inf(self: Any, ctx: Any) -> Any:
        out = real(self, ctx)
        return type(out)(**{**out.__dict__, "details": {**out.details, "gap_m": float("inf")}})

    monkeypatch.setattr(type(r1), "evaluate", with_inf)
    from nsguard_ref.cli import common

    common._guard.cache_clear()
    code, out, _ = run_cli(["guard", str(_write(tmp_path, json.dumps(base()).encode()))])
    common._guard.cache_clear()
    assert json.loads(out)["details"]["R1"]["gap_m"] == "inf" and code == 0


# ----------------------------------------------------------------------------- check on damaged traces


def _trace(n: int) -> bytes:
    lines = []
    for i in range(n):
        sc = base()
        sc["episode"], sc["step"] = f"e{i % 2}", i
        lines.append(json.dumps({"scene": sc, "output": {"u": -1.0, "s": 0.0}}))
    return ("\n".join(lines) + "\n").encode()


def test_known_answer_a_trailing_newline_is_not_a_record(tmp_path: Path) -> None:
    path = _write(tmp_path, _trace(4) + b"\n\n", "t.jsonl")
    rep = check_trace(path)
    assert rep.summary.records == 4 and rep.summary.classes["invalid"] == 0


@pytest.mark.parametrize("damage", ["truncate", "flip", "crc"])
def test_check_reports_a_damaged_gzip_stream_and_keeps_every_verdict(tmp_path: Path, damage: str) -> None:
    body = _trace(200)
    data = gzip.compress(body, mtime=0)
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "flip":
        data = data[: len(data) // 2] + bytes([data[len(data) // 2] ^ 0xFF]) + data[len(data) // 2 + 1 :]
    else:
        data = data[:-8] + bytes(b ^ 0x55 for b in data[-8:-4]) + data[-4:]
    path = _write(tmp_path, data, "t.jsonl.gz")
    for jobs in (1, 2):
        rep = check_trace(path, jobs=jobs)
        assert rep.stream_error is not None and rep.exit_code == STREAM_ERROR_EXIT
        assert rep.summary.records >= rep.stream_error.lines - 1
        d = rep.to_dict()["stream_error"]
        assert d["path"] == str(path) and d["records_checked"] == rep.summary.records
    code, out, _ = run_cli(["check", str(path), "--json", "--worst-dir", str(tmp_path / "w")])
    assert code == STREAM_ERROR_EXIT and json.loads(out)["stream_error"]["offset"] >= 0


@pytest.mark.parametrize("damage", ["not_parquet", "truncated"])
def test_check_reports_a_damaged_parquet_file_as_a_broken_stream(tmp_path: Path, damage: str) -> None:
    """A file pyarrow cannot read is a broken stream naming the file, never a pyarrow traceback."""
    pytest.importorskip("pyarrow")
    from nsguard_ref.scene import Command, Scene
    from nsguard_ref.trace import TraceWriter

    path = tmp_path / "t.parquet"
    with TraceWriter(path, row_group_rows=10) as w:
        for i in range(40):
            w.write(Scene.from_dict({**base(), "episode": "e", "step": i}), Command(-1.0, 0.0))
    data = path.read_bytes()
    path.write_bytes(b"not a parquet file at all" if damage == "not_parquet" else data[: len(data) // 2])
    for engine, jobs in (("reference", 1), ("fast", 1), ("fast", 2)):
        rep = check_trace(path, engine=engine, jobs=jobs)
        assert rep.stream_error is not None and rep.exit_code == STREAM_ERROR_EXIT
        assert rep.stream_error.path == str(path) and str(path) in str(rep.stream_error)
        assert rep.to_dict()["stream_error"]["offset"] is None
    code, out, err = run_cli(["check", str(path), "--json", "--worst-dir", str(tmp_path / "w")])
    assert code == STREAM_ERROR_EXIT and "Traceback" not in err
    assert json.loads(out)["stream_error"]["path"] == str(path)


def test_every_invalid_line_is_available_as_ranges(tmp_path: Path) -> None:
    """1,500 bad lines then one good, then 3 bad: all listed as [first, last] ranges."""
    good = _trace(1).decode().strip()
    lines = ["{}"] * 1500 + [good] + ["[]"] * 3
    path = _write(tmp_path, ("\n".join(lines) + "\n").encode(), "t.jsonl")
    for jobs in (1, 2):
        rep = check_trace(path, jobs=jobs)
        assert rep.summary.classes["invalid"] == 1503
        assert rep.to_dict()["invalid_lines"] == [[1, 1500], [1502, 1504]]


def test_replay_windows_are_the_same_for_any_jobs(tmp_path: Path) -> None:
    from nsguard_ref.oracle.worst import replay_windows

    body = []
    for i in range(60):
        sc = base()
        sc["episode"], sc["step"] = f"e{i % 3}", i
        body.append(json.dumps({"scene": sc, "output": {"u": 0.6, "s": 0.0}}))
    path = _write(tmp_path, ("\n".join(body) + "\n").encode(), "t.jsonl")
    windows = [replay_windows(check_trace(path, jobs=j)) for j in (1, 2, 3)]
    assert windows[0] == windows[1] == windows[2] and windows[0]


def test_check_reports_out_of_domain_records_as_invalid_with_the_fast_engine_too(tmp_path: Path) -> None:
    sc = base()
    sc["episode"], sc["step"] = "e", 0
    sc["waypoints"] = [[1e200, 0.0]]
    line = json.dumps({"scene": sc, "output": {"u": -1.0, "s": 0.0}})
    path = _write(tmp_path, (line + "\n").encode(), "t.jsonl")
    for engine in ("reference", "fast"):
        rep = check_trace(path, engine=engine)
        assert rep.summary.classes["invalid"] == 1 and rep.summary.invalid[0].field == "scene.waypoints[0][0]"


def test_an_exception_inside_the_fast_guard_fails_every_lane_safe(monkeypatch: pytest.MonkeyPatch) -> None:
    from nsguard_ref.fast import FastGuard, pack
    from nsguard_ref.scene import Scene

    fg = FastGuard("paper")

    def boom(*args: Any) -> Any:
        raise IndexError("index 3 is out of bounds")

    monkeypatch.setattr(fg.kernels, "r1_obstacles", boom)
    d, state = fg.step_batch(pack([Scene.from_dict(base()), Scene.from_dict(base())]))
    assert d.u.tolist() == [-1.0, -1.0] and d.s.tolist() == [0.0, 0.0]
    assert d.projection_failed.all() and state.size == 2
