"""The column reader reads every record exactly as the reference reader does (or hands it over)."""

from __future__ import annotations

import copy
import dataclasses
import json
import random
from pathlib import Path
from typing import Any

import pytest

from nsguard_ref.columnar import Columns, decode_lines, decode_parquet_batch
from nsguard_ref.domain import MAX_WAYPOINTS
from nsguard_ref.oracle import check_trace, parallel
from nsguard_ref.testing.fuzz import _trace_lines
from nsguard_ref.trace import TraceError, TraceRecord, TraceWriter, decode_raw, iter_parquet_batches, iter_raw
from tests.test_oracle import comparable, mutant_trace

BASE: dict[str, Any] = {
    "scene": {
        "schema": "nsguard-ref/scene/v1",
        "ego": {"speed_mps": 8.5, "wheelbase_m": 2.9},
        "proposal": {"u": 0.4, "s": -0.1},
        "waypoints": [[5.0, 0.0], [10.0, 0.5]],
        "detections": [
            {"x_m": 20.0, "y_m": 0.2, "class": "vehicle", "confidence": 0.9, "length_m": 4.5, "width_m": 1.8},
            {
                "x_m": 9.0,
                "y_m": -1.0,
                "class": "pedestrian",
                "confidence": 0.7,
                "length_m": 0.5,
                "width_m": 0.5,
                "vx_mps": 0.0,
                "vy_mps": 1.2,
            },
        ],
        "radar": [{"x_m": 19.5, "y_m": 0.1, "radial_velocity_mps": -2.0}],
        "traffic_light": {"state": "red", "stop_line_m": 30.0, "confidence_bev": 0.8},
        "speed_limit_mps": 13.9,
        "episode": "e0",
        "step": 0,
    },
    "output": {"u": 0.1, "s": -0.05},
    "bounds": {"coll": 0.1, "lat": 0.5},
}


def _variant(path: tuple[Any, ...], value: Any, *, delete: bool = False) -> dict[str, Any]:
    d = copy.deepcopy(BASE)
    node: Any = d
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


def tricky_lines() -> list[bytes]:
    """Valid and invalid spellings the column path must decide exactly or hand over."""
    dump = lambda d: json.dumps(d, separators=(",", ":")).encode()  # noqa: E731
    good = dump(BASE)
    lines = [
        good,
        json.dumps(BASE).encode(),  # spaces after ':' and ','
        good.replace(b'"u":0.1', b'"u":0.1,"u":0.9'),  # a repeated key (msgspec keeps the last)
        good.replace(b'"speed_mps":8.5', b'"speed_mps":8.5,"speed_mps":80.5'),
        good.replace(b'"episode":"e0"', b'"episode":"e0","episode":"e1"'),
        b"\xef\xbb\xbf" + good,  # a byte-order mark
        good.replace(b'"e0"', b'"e\\u0030"'),  # an escape: the same episode id
        good.replace(b'"e0"', b'"a:b"'),  # a ':' inside a string
        good.replace(b'"step":0', b'"step":3.0'),  # an integral float step (accepted)
        good.replace(b'"step":0', b'"step":2.5'),
        good.replace(b'"step":0', b'"step":-1'),
        good.replace(b'"step":0', b'"step":' + b"9" * 40),
        good.replace(b'"speed_mps":8.5', b'"speed_mps":true'),
        good.replace(b'"speed_mps":8.5', b'"speed_mps":"8.5"'),
        good.replace(b'"speed_mps":8.5', b'"speed_mps":NaN'),
        good.replace(b'"speed_mps":8.5', b'"speed_mps":1e400'),
        good.replace(b'"speed_mps":8.5', b'"speed_mps":8'),  # an integer for a float
        good.replace(b'"speed_mps":8.5', b'"speed_mps":-0.0'),
        good.replace(b'"u":0.4', b'"u":1'),
        b"garbage",
        b"",
        b"[]",
        b'{"scene": 1}',
        good[:-5],
    ]
    variants = [
        (("scene", "ego", "wheelbase_m"), None, False),
        (("scene", "ego", "wheelbase_m"), None, True),
        (("scene", "ego", "wheelbase_m"), 0.0, False),
        (("scene", "ego", "speed_mps"), 1e6, False),
        (("scene", "ego", "extra"), 1.0, False),
        (("scene", "schema"), "nsguard-ref/scene/v2", False),
        (("scene", "schema"), None, False),
        (("scene", "schema"), None, True),
        (("scene", "traffic_light"), None, False),
        (("scene", "traffic_light"), None, True),
        (("scene", "traffic_light", "state"), "blue", False),
        (("scene", "traffic_light", "confidence_bev"), None, False),
        (("scene", "traffic_light", "confidence_bev"), 1.5, False),
        (("scene", "traffic_light", "confidence_detector"), 0.25, False),
        (("scene", "detections"), None, False),
        (("scene", "detections"), [], False),
        (("scene", "detections"), None, True),
        (("scene", "detections", 0, "confidence"), 1.5, False),
        (("scene", "detections", 0, "class"), "cat", False),
        (("scene", "detections", 1, "vx_mps"), None, False),
        (("scene", "detections", 1, "vy_mps"), None, True),
        (("scene", "detections", 1, "vx_mps"), None, True),
        (("scene", "detections", 0, "length_m"), -1.0, False),
        (("scene", "radar"), None, True),
        (("scene", "radar", 0, "radial_velocity_mps"), 1e5, False),
        (("scene", "waypoints"), [], False),
        (("scene", "waypoints"), [[1.0, 0.0]] * (MAX_WAYPOINTS + 1), False),
        (("scene", "waypoints"), [[1.0, 0.0, 2.0]], False),
        (("scene", "waypoints"), [[1e9, 0.0]], False),
        (("scene", "speed_limit_mps"), None, False),
        (("scene", "speed_limit_mps"), 0.0, False),
        (("scene", "episode"), None, True),
        (("scene", "episode"), None, False),
        (("scene", "episode"), 7, False),
        (("scene", "step"), None, True),
        (("output", "u"), 1.5, False),
        (("output", "s"), None, True),
        (("output",), None, True),
        (("bounds",), None, False),
        (("bounds",), None, True),
        (("bounds",), {}, False),
        (("bounds", "coll"), None, False),
        (("bounds", "red"), 0.3, False),
        (("bounds", "bogus"), 0.3, False),
        (("bounds", "lat"), "x", False),
        (("extra",), 1, False),
    ]
    lines += [dump(_variant(p, v, delete=d)) for p, v, d in variants]
    return lines


def _numbered(lines: list[bytes], episodes: int = 3) -> list[tuple[int, bytes]]:
    """Distinct episodes and steps per line (the replay order is not what this checks)."""
    out = []
    for i, line in enumerate(lines, start=1):
        line = line.replace(b'"e0"', f'"e{i % episodes}"'.encode())
        out.append((i, line.replace(b'"step":0,', b'"step":%d,' % i)))
    return out


def _same_as_reference(pairs: list[tuple[int, Any]], cols: Columns) -> None:
    ref = {line: decode_raw(line, raw) for line, raw in pairs}
    errors = dict(cols.errors)
    assert sorted([*cols.lines, *errors]) == sorted(ref)
    for line, err in errors.items():
        assert isinstance(ref[line], TraceError) and str(err) == str(ref[line])
    for i, line in enumerate(cols.lines):
        item = ref[line]
        assert isinstance(item, TraceRecord), f"line {line}: the reference refuses it: {item}"
        want = json.dumps(dataclasses.replace(item.scene, step=None).to_dict())
        assert json.dumps(cols.batch.scene(i).to_dict()) == want, f"line {line}"
        assert (cols.episode[i], cols.step[i]) == (item.episode, item.step)
        assert (repr(float(cols.out_u[i])), repr(float(cols.out_s[i]))) == (
            repr(item.output.u),
            repr(item.output.s),
        )
        assert cols.bounds_of(i) == (item.bounds or None)


def test_every_tricky_line_reads_as_the_reference_reads_it() -> None:
    pairs = _numbered(tricky_lines())
    cols = decode_lines(pairs)
    _same_as_reference(pairs, cols)
    by_columns = cols.size - (cols.fallback - len(cols.errors))
    assert by_columns >= 15 and len(cols.errors) > 30  # the plain spellings are read by columns


def test_fuzzed_and_damaged_lines_read_as_the_reference_reads_them() -> None:
    rng = random.Random(14)
    pairs = list(enumerate(_trace_lines(rng, 600), start=1))
    cols = decode_lines(pairs)
    _same_as_reference(pairs, cols)
    assert cols.size > 0 and cols.errors


@pytest.mark.slow
def test_the_fast_engine_reports_exactly_the_reference_on_tricky_and_fuzzed_traces(tmp_path: Path) -> None:
    rng = random.Random(3)
    path = tmp_path / "t.jsonl"
    body = [line for _, line in _numbered(tricky_lines())]
    body += list(_trace_lines(rng, 150))
    path.write_bytes(b"\n".join(body) + b"\n")
    ref = check_trace(path)
    fast = check_trace(path, engine="fast", fast_batch=64, audit_every=7)
    assert comparable(fast.to_dict()) == comparable(ref.to_dict())
    assert fast.engine_stats["fast"] > 0 and ref.summary.classes["invalid"] > 30


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet", ".parquet-batches"])
def test_the_mutant_trace_gets_the_reference_report_by_columns(
    tmp_path: Path, suffix: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Parquet rows go to the workers as row-group indices, or (row groups too large for a
    worker) as column batches."""
    if suffix == ".parquet-batches":
        monkeypatch.setattr(parallel, "WORKER_ROW_GROUP_MAX", 10)
        suffix = ".parquet"
    path = mutant_trace(tmp_path / "t.jsonl")
    if suffix == ".parquet":
        src, path = path, tmp_path / "t.parquet"
        with TraceWriter(path, row_group_rows=50) as w:
            for _, raw in iter_raw(src):
                w.write_dict(json.loads(raw))
    ref = check_trace(path)
    fast = check_trace(path, engine="fast", fast_batch=32, jobs=2)
    assert comparable(fast.to_dict()) == comparable(ref.to_dict())
    assert ref.summary.classes["unsafe"] > 0 and fast.engine_stats["fast"] > 0


def test_parquet_rows_with_nulls_read_as_the_reference_reads_them(tmp_path: Path) -> None:
    path = tmp_path / "t.parquet"
    rows = [_variant(p, v) for p, v in [
        (("scene", "ego", "speed_mps"), None),  # a null where a value is needed
        (("scene", "ego", "wheelbase_m"), None),  # a null optional value: absent
        (("scene", "detections", 0, "x_m"), None),
        (("scene", "detections", 1, "vy_mps"), None),
        (("scene", "detections", 0, "class"), "cat"),
        (("scene", "detections"), None),
        (("scene", "radar", 0, "x_m"), None),
        (("scene", "waypoints"), None),
        (("scene", "waypoints"), [[1.0, None]]),
        (("scene", "waypoints"), [None]),
        (("scene", "waypoints"), []),
        (("scene", "traffic_light", "state"), None),
        (("scene", "traffic_light", "state"), "blue"),
        (("scene", "traffic_light"), None),
        (("scene", "episode"), None),
        (("scene", "step"), None),
        (("scene", "speed_limit_mps"), -3.0),
        (("output", "u"), None),
        (("bounds",), None),
        (("bounds", "coll"), None),
        (("scene", "ego", "speed_mps"), 12.25),
    ]]
    with TraceWriter(path) as w:
        for i, row in enumerate(rows):
            if isinstance(row["scene"].get("step"), int):
                row["scene"]["step"] = i
            w.write_dict(row)
    batches = iter_parquet_batches(path, batch_rows=8)
    next(batches)
    for first, batch in batches:
        pairs = [(first + i, r) for i, r in enumerate(batch.to_pylist())]
        cols = decode_parquet_batch(batch, range(first, first + batch.num_rows))
        _same_as_reference(pairs, cols)
        assert cols.fallback < len(pairs)
