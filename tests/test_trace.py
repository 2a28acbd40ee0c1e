"""Trace format: round trips (JSON Lines, gzip, Parquet), schema agreement, bad records, streaming."""

from __future__ import annotations

import dataclasses
import gc
import json
import os
import sys
import tracemalloc
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from referencing import Registry, Resource

from nsguard_ref.scene import Command, Scene, scene_schema
from nsguard_ref.testing.strategies import commands, scenes
from nsguard_ref.trace import (
    PARQUET_INSTALL_HINT,
    TraceError,
    TraceRecord,
    TraceWriter,
    iter_raw,
    parse_record,
    raw_episode,
    read_trace,
    record_to_dict,
    trace_format,
    trace_schema,
    write_trace,
)
from tests.conftest import radar, scene, vehicle


def _validator() -> jsonschema.Draft202012Validator:
    scene_res = Resource.from_contents(scene_schema())
    registry = Registry().with_resources(
        [("scene.schema.json", scene_res), (scene_res.id() or "", scene_res)]
    )
    return jsonschema.Draft202012Validator(trace_schema(), registry=registry)


VALIDATOR = _validator()


def record(step: int = 0, episode: str = "e1", **kw: Any) -> dict[str, Any]:
    sc = dataclasses.replace(
        scene(10.0, u=0.5, s=0.1, detections=[vehicle(30.0)], radar=[radar(30.0, 0.0, -3.0)]),
        episode=episode,
        step=step,
    )
    out = {"scene": sc.to_dict(), "output": {"u": 0.0, "s": 0.1}}
    out.update(kw)
    return out


def write_lines(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ round trips
@st.composite
def trace_records(draw: st.DrawFn) -> tuple[Scene, Command, dict[str, float] | None]:
    sc = draw(scenes(max_waypoints=4, max_detections=2, max_radar=2))
    sc = dataclasses.replace(sc, episode=draw(st.text(max_size=8)), step=draw(st.integers(0, 10**6)))
    names = draw(st.lists(st.sampled_from(["coll", "speed", "red", "ped", "lat"]), unique=True))
    bounds = {n: draw(st.floats(-1.0, 1.0)) for n in names} if names else None
    return sc, draw(commands()), bounds


@pytest.mark.parametrize("suffix", [".jsonl", ".jsonl.gz"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(recs=st.lists(trace_records(), min_size=1, max_size=4))
def test_json_lines_round_trip_is_exact_and_schema_valid(
    tmp_path: Path, suffix: str, recs: list[Any]
) -> None:
    """Known-answer twin: test_a_hand_written_record_reads_back_exactly."""
    path = tmp_path / f"t{suffix}"
    assert write_trace(path, recs) == len(recs)
    back = list(read_trace(path))
    assert [n for n, _ in back] == list(range(1, len(recs) + 1))
    for (sc, cmd, bounds), (_, rec) in zip(recs, back, strict=True):
        assert isinstance(rec, TraceRecord)
        assert (rec.scene, rec.output, rec.bounds) == (sc, cmd, bounds)
        VALIDATOR.validate(rec.to_dict())


def test_a_hand_written_record_reads_back_exactly(tmp_path: Path) -> None:
    """One record typed by hand: 0.1 is stored as repr '0.1' and reads back as the same double."""
    line = (
        '{"scene":{"ego":{"speed_mps":10.0},"proposal":{"u":0.5,"s":0.1},"waypoints":[[10.0,0.0]],'
        '"episode":"e1","step":3},"output":{"u":-0.25,"s":0.1},"bounds":{"coll":-0.25}}'
    )
    ((n, rec),) = list(read_trace(write_lines(tmp_path / "t.jsonl", [line])))
    assert n == 1 and isinstance(rec, TraceRecord)
    assert rec.episode == "e1" and rec.step == 3
    assert rec.output == Command(-0.25, 0.1) and rec.bounds == {"coll": -0.25}
    assert rec.scene.waypoints == ((10.0, 0.0),)
    VALIDATOR.validate(json.loads(line))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(recs=st.lists(trace_records(), min_size=1, max_size=4))
def test_parquet_round_trip_is_exact(tmp_path: Path, recs: list[Any]) -> None:
    """Known-answer twin: test_a_hand_written_record_reads_back_exactly (same layout, columns)."""
    pytest.importorskip("pyarrow")
    path = tmp_path / "t.parquet"
    write_trace(path, recs)
    back = [rec for _, rec in read_trace(path)]
    assert [(r.scene, r.output, r.bounds) for r in back if isinstance(r, TraceRecord)] == [
        tuple(r) for r in recs
    ]


def test_parquet_rows_are_read_in_batches_and_numbered(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    path = tmp_path / "t.parquet"
    sc = scene(5.0)
    with TraceWriter(path, row_group_rows=7) as w:
        for i in range(25):
            w.write(dataclasses.replace(sc, episode="e", step=i), Command(0.0, 0.0))
    rows = list(iter_raw(path, batch_rows=4))
    assert [n for n, _ in rows] == list(range(1, 26))
    assert all(isinstance(r, TraceRecord) and r.step == i for i, (_, r) in enumerate(read_trace(path)))


def test_parquet_without_pyarrow_says_what_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # makes `import pyarrow` fail
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(ImportError, match=r"nsguard-ref\[parquet\]") as err:
        TraceWriter(tmp_path / "t.parquet")
    assert str(err.value) == PARQUET_INSTALL_HINT
    with pytest.raises(ImportError, match="pyarrow"):
        list(read_trace(tmp_path / "t.parquet"))


def test_unknown_file_suffix_is_refused() -> None:
    assert trace_format("a.jsonl") == trace_format("a.ndjson.gz") == "jsonl"
    assert trace_format("a.parquet") == "parquet"
    with pytest.raises(TraceError, match="unknown trace format"):
        trace_format("a.csv")


# ------------------------------------------------------------------------------ bad records
BAD = [
    ("not json", 1, "$", "invalid JSON"),
    ("[1, 2]", 1, "$", "expected a JSON object"),
    (json.dumps({"scene": record()["scene"]}), 1, "output", "required field is missing"),
    (json.dumps(record(extra=1)), 1, "extra", "unknown key"),
    (json.dumps({**record(), "output": {"u": 1.5, "s": 0.0}}), 1, "output.u", "[-1, 1]"),
    (json.dumps({**record(), "bounds": {"col": 0.1}}), 1, "bounds.col", "unknown bound"),
    (json.dumps({**record(), "bounds": {"coll": "0.1"}}), 1, "bounds.coll", "expected a number"),
    (json.dumps({**record(), "bounds": [0.1]}), 1, "bounds", "expected an object"),
    ('{"scene": 1, "output": {"u": 0, "s": 0}}', 1, "scene", "expected an object"),
    ('{"scene": {"ego": {"speed_mps": 1, "speed_mps": 2}}, "output": {}}', 1, "$", "duplicate key"),
]


def test_a_blank_line_before_a_record_is_invalid_and_trailing_blank_lines_are_no_records(
    tmp_path: Path,
) -> None:
    """Lines: blank, a record, blank, blank (the file ends "\n\n\n"): line 1 is an invalid record,
    line 2 a record, and the two trailing blank lines are not records (a trailing newline is not)."""
    path = write_lines(tmp_path / "t.jsonl", ["", json.dumps(record()), "", ""])
    items = list(read_trace(path))
    assert [n for n, _ in items] == [1, 2]
    assert isinstance(items[0][1], TraceError) and "empty line" in str(items[0][1])
    assert isinstance(items[1][1], TraceRecord)


@pytest.mark.parametrize(("line", "number", "field", "reason"), BAD)
def test_bad_records_name_line_and_field(
    tmp_path: Path, line: str, number: int, field: str, reason: str
) -> None:
    ((n, err),) = list(read_trace(write_lines(tmp_path / "t.jsonl", [line])))
    assert n == number and isinstance(err, TraceError)
    assert err.line == number and err.field == field and reason in str(err)
    assert str(err).startswith(f"line {number}: {field}:")


def test_scene_errors_keep_their_path_under_scene(tmp_path: Path) -> None:
    rec = record()
    rec["scene"]["detections"][0]["confidence"] = 1.2
    no_episode = record()
    del no_episode["scene"]["episode"]
    no_step = record()
    no_step["scene"]["step"] = None
    good = json.dumps(record(step=1))
    items = list(
        read_trace(
            write_lines(
                tmp_path / "t.jsonl", [json.dumps(rec), json.dumps(no_episode), json.dumps(no_step), good]
            )
        )
    )
    fields = [getattr(e, "field", None) for _, e in items]
    assert fields[:3] == ["scene.detections[0].confidence", "scene.episode", "scene.step"]
    assert isinstance(items[3][1], TraceRecord), "reading continues after bad records"
    for bad in (rec, no_episode, no_step):  # the schema agrees with the reader on each
        assert not VALIDATOR.is_valid(bad)


def test_a_record_without_episode_cannot_be_written() -> None:
    with pytest.raises(TraceError, match="episode"):
        record_to_dict(scene(1.0), Command(0.0, 0.0))
    with pytest.raises(TraceError, match="unknown bound"):
        record_to_dict(dataclasses.replace(scene(1.0), episode="e", step=0), Command(0.0, 0.0), {"x": 1.0})


def test_parse_record_accepts_exactly_the_schema_layout() -> None:
    good = record(bounds={"coll": 0.5, "lat": 0.2})
    assert VALIDATOR.is_valid(good) and parse_record(good, 1).bounds == {"coll": 0.5, "lat": 0.2}
    with pytest.raises(TraceError):
        parse_record({**good, "schema": "x"}, 1)
    assert not VALIDATOR.is_valid({**good, "schema": "x"})


# ------------------------------------------------------------------------------ routing helper
@pytest.mark.parametrize("episode", ["e1", 'quote"inside', 'episode":"trap', "ü", ""])
def test_raw_episode_finds_the_scenes_episode_id(episode: str) -> None:
    rec = record(episode=episode)
    line = json.dumps(rec).encode()
    assert raw_episode(line) == episode
    assert raw_episode(json.dumps(rec, ensure_ascii=False).encode()) == episode
    assert raw_episode({"scene": {"episode": episode}}) == episode
    assert raw_episode(b'{"scene": {}}') is None


# ------------------------------------------------------------------------------ streaming
def test_reading_a_50k_line_trace_keeps_memory_flat(tmp_path: Path) -> None:
    """50,000 records of ~300 bytes (15 MB of text, several hundred MB as parsed objects): the
    stream's peak allocation stays below 2 MB and does not grow from 5k to 50k lines."""
    base = json.dumps(
        {
            "scene": {
                "ego": {"speed_mps": 5.0},
                "proposal": {"u": 0.5, "s": 0.0},
                "waypoints": [[10.0, 0.0]],
                "episode": "e",
                "step": 0,
            },
            "output": {"u": 0.5, "s": 0.0},
        },
        separators=(",", ":"),
    )
    head, tail = base.rsplit('"step":0', 1)
    path = tmp_path / "big.jsonl"
    with open(path, "w", encoding="utf-8") as fh:
        for i in range(50_000):
            fh.write(f'{head}"step":{i}{tail}\n')
    size = os.path.getsize(path)

    gc.collect()
    tracemalloc.start()
    count, at_5k = 0, 0
    for _, rec in read_trace(path):
        assert isinstance(rec, TraceRecord)
        count += 1
        if count == 5_000:
            at_5k = tracemalloc.get_traced_memory()[1]
    full = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert count == 50_000
    assert full < 2 * 1024 * 1024 < size
    assert full < 1.5 * at_5k + 64 * 1024  # flat: ten times the lines, not ten times the memory
