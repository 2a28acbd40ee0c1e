r"""A fuzz campaign over the guard's input surfaces: the scene reader, ``Guard.step``, the CLI and
the trace reader of ``check`` (issue 13, DESIGN §11 "Physical domain").

Three kinds of input, drawn from one seeded :class:`random.Random` so a campaign is replayable:

- **valid-extreme** scenes: every numeric field at or next to its physical range's edges
  (:data:`nsguard_ref.domain.RANGES`), zero, tiny and subnormal values, degenerate paths (one
  point, repeated points, backwards), objects on and inside the ego's footprint;
- **invalid** scenes: one field replaced by a value outside its range, a huge or non-finite
  number, a wrong type, a 5,000-digit integer, a long string, an unknown or duplicated key;
- **byte-level corruption** of a scene's JSON text (flips, truncations, insertions, BOMs, bad
  UTF-8, deep nesting) for the CLI, and of whole traces (plain and gzip: truncated, corrupted
  mid-stream, bad CRC) for ``check``.

Every input is checked against the guard's promises (:func:`check_decision`): no exception; the
status is ``ok``, ``invalid_input`` or ``projection_failed``; the command lies inside every bound
and in U = [−1, 1]²; it has no more throttle (u* <= u0) and no more steer (|s*| <= |s0|) than
proposed; an ``invalid_input`` reason names the offending field (``ego.speed_mps: ...``) or the
exception. ``check`` must keep every record it read: checked + invalid = lines read.

Run briefly in the default test tier (``tests/test_fuzz.py``, fixed seed, a few hundred inputs)
and long on demand::

    python -m nsguard_ref.testing.fuzz --api 100000 --cli 20000 --traces 60 --seed 13
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import json
import math
import random
import re
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from nsguard_ref.constraints import TABLE
from nsguard_ref.domain import RANGES
from nsguard_ref.guard import Decision, Guard
from nsguard_ref.jsonio import loads

__all__ = [
    "FuzzReport",
    "check_decision",
    "corrupt_bytes",
    "extreme_scene",
    "invalid_scene",
    "main",
    "run_campaign",
]

STATUSES: Final = frozenset({"ok", "invalid_input", "projection_failed"})

_FIELD_REASON: Final = re.compile(r"^(\$|[A-Za-z_][\w]*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*): ")
_EXCEPTION_REASON: Final = re.compile(r"^[A-Z]\w*(Error|Exception|Interrupt|Exit)? while ")

_NUMERIC_FIELDS: Final = (
    ("ego", "speed_mps", "ego.speed_mps"),
    ("ego", "wheelbase_m", "ego.wheelbase_m"),
    ("detection", "x_m", "detection.x_m"),
    ("detection", "y_m", "detection.y_m"),
    ("detection", "length_m", "detection.length_m"),
    ("detection", "width_m", "detection.width_m"),
    ("detection", "vx_mps", "detection.vx_mps"),
    ("radar", "x_m", "radar_return.x_m"),
    ("radar", "y_m", "radar_return.y_m"),
    ("radar", "radial_velocity_mps", "radar_return.radial_velocity_mps"),
    ("light", "stop_line_m", "traffic_light.stop_line_m"),
    ("scene", "speed_limit_mps", "scene.speed_limit_mps"),
)


# ----------------------------------------------------------------------------- drawing values


def _edge(rng: random.Random, key: str) -> float:
    """A value of field ``key`` at, next to, or between its range's edges (always inside)."""
    r = RANGES[key]
    lo = math.nextafter(r.lo, math.inf) if r.lo_open else r.lo
    hi = math.nextafter(r.hi, -math.inf) if r.hi_open else r.hi
    pick = rng.random()
    if pick < 0.2:
        return lo
    if pick < 0.4:
        return hi
    if pick < 0.5:
        return math.nextafter(lo, hi)
    if pick < 0.6:
        return math.nextafter(hi, lo)
    if pick < 0.75 and lo <= 0.0 <= hi:
        return (
            rng.choice([0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e-9])
            if lo < 0.0
            else rng.choice([0.0, 5e-324, 1e-300, 1e-9])
        )
    return rng.uniform(lo, hi)


def _point(rng: random.Random, near: bool) -> list[float]:
    if near:
        return [rng.uniform(-12.0, 12.0), rng.uniform(-3.0, 3.0)]
    return [_edge(rng, "point.x_m"), _edge(rng, "point.y_m")]


def extreme_scene(rng: random.Random) -> dict[str, Any]:
    """A valid scene (inside the physical domain) with values at the edges of their ranges."""
    near = rng.random() < 0.6  # objects around the ego, where R1's special cases live
    kind = rng.random()
    if kind < 0.15:
        waypoints = [[0.0, 0.0]]
    elif kind < 0.3:
        waypoints = [[-rng.uniform(0.0, 1000.0), rng.uniform(-5.0, 5.0)]]
    elif kind < 0.4:
        p = _point(rng, near)
        waypoints = [p, list(p), list(p)]
    else:
        waypoints = [_point(rng, near) for _ in range(rng.randint(1, 8))]
    dets = []
    for _ in range(rng.randint(0, 4)):
        x, y = _point(rng, near)
        d: dict[str, Any] = {
            "x_m": x,
            "y_m": y,
            "class": rng.choice(["vehicle", "pedestrian", "bicycle", "static", "unknown"]),
            "confidence": rng.choice([0.0, 0.3, 1.0, rng.random()]),
            "length_m": _edge(rng, "detection.length_m"),
            "width_m": _edge(rng, "detection.width_m"),
        }
        if rng.random() < 0.5:
            d["vx_mps"], d["vy_mps"] = _edge(rng, "detection.vx_mps"), _edge(rng, "detection.vy_mps")
        dets.append(d)
    radar = []
    for _ in range(rng.randint(0, 4)):
        x, y = _point(rng, near)
        radar.append(
            {"x_m": x, "y_m": y, "radial_velocity_mps": _edge(rng, "radar_return.radial_velocity_mps")}
        )
    scene: dict[str, Any] = {
        "ego": {"speed_mps": _edge(rng, "ego.speed_mps")},
        "proposal": {
            "u": rng.choice([-1.0, 0.0, 1.0, rng.uniform(-1, 1)]),
            "s": rng.choice([-1.0, 0.0, 1.0]),
        },
        "waypoints": waypoints,
        "detections": dets,
        "radar": radar,
    }
    if rng.random() < 0.2:
        scene["ego"]["wheelbase_m"] = _edge(rng, "ego.wheelbase_m")
    if rng.random() < 0.4:
        scene["traffic_light"] = {
            "state": rng.choice(["red", "yellow", "green", "none"]),
            "stop_line_m": _edge(rng, "traffic_light.stop_line_m"),
            "confidence_bev": rng.choice([0.0, 1.0, rng.random()]),
        }
    if rng.random() < 0.3:
        scene["speed_limit_mps"] = _edge(rng, "scene.speed_limit_mps")
    return scene


_BAD_VALUES: Final[tuple[Callable[[random.Random, float, float], Any], ...]] = (
    lambda rng, lo, hi: hi * (1.0 + rng.random()) + 1.0 if math.isfinite(hi) else 1e308,
    lambda rng, lo, hi: lo - abs(lo) * rng.random() - 1.0 if math.isfinite(lo) else -1e308,
    lambda rng, lo, hi: rng.choice([1.3e154, 1e200, 1.7976931348623157e308, -1e300]),
    lambda rng, lo, hi: rng.choice([math.nan, math.inf, -math.inf]),
    lambda rng, lo, hi: rng.choice(["12", True, [1.0], {"v": 1}]),  # None = absent for optional fields
    lambda rng, lo, hi: 10**5000,
    lambda rng, lo, hi: "x" * rng.choice([100, 100_000]),
)


def invalid_scene(rng: random.Random) -> tuple[dict[str, Any], str]:
    """A scene with one field made invalid; returns it and the dotted path expected in the error."""
    scene = extreme_scene(rng)
    scene["detections"] = scene["detections"] or [
        {"x_m": 10.0, "y_m": 0.0, "class": "vehicle", "confidence": 0.9, "length_m": 4.0, "width_m": 1.8}
    ]
    scene["radar"] = scene["radar"] or [{"x_m": 10.0, "y_m": 0.0, "radial_velocity_mps": -1.0}]
    scene["traffic_light"] = scene.get("traffic_light") or {"state": "red", "stop_line_m": 20.0}
    where, name, key = rng.choice((*_NUMERIC_FIELDS, ("waypoints", "x_m", "point.x_m")))
    r = RANGES[key]
    value = rng.choice(_BAD_VALUES)(rng, r.lo, r.hi)
    if where == "waypoints":
        scene["waypoints"], path = [[value, 0.0]], "waypoints[0][0]"
    elif where == "ego":
        scene["ego"][name], path = value, f"ego.{name}"
    elif where == "detection":
        scene["detections"][0][name], path = value, f"detections[0].{name}"
        if name == "vx_mps":
            scene["detections"][0].setdefault("vy_mps", 0.0)
    elif where == "radar":
        scene["radar"][0][name], path = value, f"radar[0].{name}"
    elif where == "light":
        scene["traffic_light"][name], path = value, f"traffic_light.{name}"
    else:
        scene[name], path = value, name
    return scene, path


def corrupt_bytes(rng: random.Random, data: bytes) -> bytes:
    """``data`` damaged at the byte level: flips, cuts, insertions, a BOM, bad UTF-8, deep nesting."""
    b = bytearray(data)
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(9)
        pos = rng.randrange(len(b) + 1) if b else 0
        if op == 0 and b:
            b[min(pos, len(b) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:
            del b[pos:]
        elif op == 2:
            b[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 4)))
        elif op == 3:
            b[0:0] = b"\xef\xbb\xbf"
        elif op == 4:
            b[pos:pos] = b"\xff\xfe"
        elif op == 5:
            b = bytearray(b"[" * 1000 + b"]" * 1000) if rng.random() < 0.5 else bytearray(b"[]")
        elif op == 6:
            b[pos:pos] = rng.choice([b"NaN", b"Infinity", b"1e400", b"9" * 5000, b'"ego":{},'])
        elif op == 7:
            b = bytearray()
        else:
            b[pos:pos] = b"," * rng.randint(1, 3)
    return bytes(b)


# ----------------------------------------------------------------------------- the promises


def check_decision(d: Decision, proposal: tuple[float, float] | None) -> list[str]:
    """Every promise a decision breaks (empty when it keeps them all)."""
    problems: list[str] = []
    if d.status not in STATUSES:
        problems.append(f"status {d.status!r}")
    u, s = d.command.u, d.command.s
    if not (-1.0 <= u <= 1.0 and -1.0 <= s <= 1.0):
        problems.append(f"command {u, s} outside U")
    if d.bounds:
        g = TABLE.g(d.bounds)
        for i, row in enumerate(TABLE.D):
            lhs = sum(float(c) * x for c, x in zip(row, (u, s), strict=True))
            if lhs > g[i] + 1e-12 * (1.0 + abs(g[i])):
                problems.append(f"row {i} of D x <= g violated: {lhs!r} > {g[i]!r}")
    if proposal is not None:
        if u > proposal[0]:
            problems.append(f"more throttle than proposed: {u} > {proposal[0]}")
        if abs(s) > abs(proposal[1]):
            problems.append(f"more steer than proposed: {s} vs {proposal[1]}")
    if d.status == "invalid_input":
        reason = d.reason or ""
        if not (_FIELD_REASON.match(reason) or _EXCEPTION_REASON.match(reason)):
            problems.append(f"invalid_input without a field: {reason[:120]!r}")
        if len(reason) > 2000:
            problems.append(f"reason of {len(reason)} characters")
    if d.status == "invalid_input" and "while reasoning" in (d.reason or ""):
        problems.append(f"a rule raised: {d.reason}")
    return problems


@dataclass
class FuzzReport:
    """The figures of one campaign."""

    seed: int
    api_scenes: int = 0
    api_valid: int = 0
    api_invalid: int = 0
    cli_runs: int = 0
    traces: int = 0
    trace_lines: int = 0
    crashes: int = 0
    unchecked: int = 0
    dropped_records: int = 0
    unnamed: int = 0
    failures: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not (self.crashes or self.unchecked or self.dropped_records or self.unnamed)

    def note(self, kind: str, what: str) -> None:
        if kind == "crash":
            self.crashes += 1
        elif kind == "dropped":
            self.dropped_records += 1
        elif kind == "unnamed":
            self.unnamed += 1
        else:
            self.unchecked += 1
        if len(self.failures) < 20:
            self.failures.append(f"{kind}: {what}")

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__} | {"ok": self.ok}


def _proposal(scene: Any) -> tuple[float, float] | None:
    try:
        p = scene["proposal"]
        u, s = float(p["u"]), float(p["s"])
    except (TypeError, KeyError, ValueError, OverflowError):
        return None
    return (u, s) if -1.0 <= u <= 1.0 and -1.0 <= s <= 1.0 else None


def _fuzz_api(guard: Guard, rng: random.Random, report: FuzzReport) -> None:
    if rng.random() < 0.5:
        scene, expect = extreme_scene(rng), None
        report.api_valid += 1
    else:
        scene, expect = invalid_scene(rng)
        report.api_invalid += 1
    report.api_scenes += 1
    try:
        d, _ = guard.step(scene)
    except Exception as exc:  # the promise under test: step never raises
        report.note("crash", f"Guard.step raised {type(exc).__name__}: {str(exc)[:200]}")
        return
    problems = check_decision(d, _proposal(scene))
    if expect is None and d.status != "ok":
        problems.append(f"valid-extreme scene answered {d.status}: {(d.reason or '')[:200]}")
    if expect is not None:
        if d.status != "invalid_input":
            problems.append(f"invalid field {expect} answered {d.status}")
        elif not (d.reason or "").startswith(expect):
            report.note("unnamed", f"expected {expect}, got {(d.reason or '')[:160]!r}")
    for prob in problems:
        report.note("unchecked", f"{prob} | {json.dumps(scene, default=str)[:300]}")


def _run_cli(argv: list[str]) -> tuple[int, str, str]:
    from nsguard_ref.cli import main as cli_main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli_main(argv)
    return code, out.getvalue(), err.getvalue()


def _fuzz_cli(guard: Guard, rng: random.Random, report: FuzzReport, tmp: Path) -> None:
    scene: Any = extreme_scene(rng) if rng.random() < 0.5 else invalid_scene(rng)[0]
    try:
        text = json.dumps(scene).encode("utf-8")
    except (ValueError, OverflowError):
        text = b"{}"
    if rng.random() < 0.6:
        text = corrupt_bytes(rng, text)
    if rng.random() < 0.1:
        text = b"[" + text + b"," + text + b"]"
    path = tmp / f"scene-{report.cli_runs % 7}.json"
    path.write_bytes(text)
    report.cli_runs += 1
    try:
        code, out, err = _run_cli(["guard", str(path)])
    except BaseException as exc:
        report.note("crash", f"guard CLI raised {type(exc).__name__}: {str(exc)[:200]}")
        return
    if "Traceback" in err:
        report.note("crash", f"guard CLI printed a traceback: {err[-300:]}")
        return
    try:
        doc = loads(out)
    except Exception as exc:
        report.note("crash", f"guard CLI printed no JSON document (exit {code}): {exc}; {out[:200]!r}")
        return
    decisions = doc if isinstance(doc, list) else [doc]
    if not decisions:
        report.note("unchecked", "guard CLI printed no decision")
    for dd in decisions:
        if not isinstance(dd, dict) or dd.get("status") not in STATUSES or "command" not in dd:
            report.note("unchecked", f"guard CLI printed a malformed decision: {str(dd)[:200]}")
            continue
        if dd["status"] != "ok" and code == 0:
            report.note("unchecked", f"exit 0 with status {dd['status']}")
        if dd["status"] != "ok" and dd["command"] != {"u": -1.0, "s": 0.0}:
            report.note("unchecked", f"fail-safe is not full brake: {dd['command']}")
        if code == 2 and str(path) not in (dd.get("reason") or ""):
            report.note("unnamed", f"unreadable file not named: {dd.get('reason')!r}")


def _trace_lines(rng: random.Random, n: int) -> Iterator[bytes]:
    for i in range(n):
        scene = extreme_scene(rng) if rng.random() < 0.7 else invalid_scene(rng)[0]
        scene["episode"], scene["step"] = f"e{i % 3}", i
        record = {"scene": scene, "output": {"u": -1.0, "s": 0.0}}
        try:
            line = json.dumps(record).encode("utf-8")
        except (ValueError, OverflowError):
            line = b'{"scene": 1}'
        if rng.random() < 0.1:
            line = corrupt_bytes(rng, line).replace(b"\n", b" ")
        yield line


def _fuzz_trace(rng: random.Random, report: FuzzReport, tmp: Path) -> None:
    from nsguard_ref.oracle import check_trace

    n = rng.randint(1, 40)
    body = b"\n".join(_trace_lines(rng, n)) + b"\n" * rng.randint(0, 2)
    compressed = rng.random() < 0.6
    damage = rng.choice(["none", "truncate", "flip", "crc"]) if compressed else "none"
    path = tmp / ("t.jsonl.gz" if compressed else "t.jsonl")
    data = gzip.compress(body, mtime=0) if compressed else body
    if damage == "truncate":
        data = data[: rng.randrange(10, max(11, len(data) - 1))]
    elif damage == "flip":
        pos = rng.randrange(10, max(11, len(data) - 8))
        data = data[:pos] + bytes([data[pos] ^ 0xFF]) + data[pos + 1 :]
    elif damage == "crc":
        data = data[:-8] + bytes(b ^ 0x55 for b in data[-8:-4]) + data[-4:]
    path.write_bytes(data)
    report.traces += 1
    report.trace_lines += n
    jobs = 1 if rng.random() < 0.7 else 2
    try:
        rep = check_trace(path, jobs=jobs, engine=rng.choice(["reference", "fast"]))
    except Exception as exc:
        report.note("crash", f"check raised {type(exc).__name__} ({damage}): {str(exc)[:200]}")
        return
    got = rep.summary.records
    if rep.stream_error is None:
        readable = body.rstrip(b"\n").count(b"\n") + 1 if body.strip() else 0
        if damage == "none" and got != readable:
            report.note("dropped", f"{got} records of {readable} lines")
    elif rep.exit_code != 3 or got > rep.stream_error.lines or (damage != "flip" and got > n):
        # A flipped deflate byte may decode to garbage holding more newlines than the body had
        # before the CRC fails; a cut or a bad CRC leaves a genuine prefix of the body.
        report.note(
            "unchecked",
            f"damaged trace ({damage}): exit {rep.exit_code}, {got} records of {n} "
            f"({rep.stream_error.lines} lines read before the break)",
        )
    else:
        lines = rep.stream_error.lines
        if got < lines - _trailing_blanks(body, lines):
            report.note("dropped", f"{got} records checked of {lines} read before the break")


def _trailing_blanks(body: bytes, lines: int) -> int:
    read = body.split(b"\n")[:lines]
    return sum(1 for ln in read if not ln.strip())


def run_campaign(
    *, api: int, cli: int, traces: int, seed: int = 13, progress: Callable[[str], None] | None = None
) -> FuzzReport:
    """Run ``api`` Guard.step inputs, ``cli`` ``nsguard-ref guard`` runs and ``traces`` checks."""
    rng = random.Random(seed)
    report = FuzzReport(seed)
    guard = Guard("paper")
    guards = [guard, Guard("sampled"), Guard("rss")]
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        for i in range(api):
            _fuzz_api(guards[i % 3], rng, report)
            if progress and (i + 1) % 10_000 == 0:
                progress(f"api {i + 1}/{api}")
        for i in range(cli):
            _fuzz_cli(guard, rng, report, tmp)
            if progress and (i + 1) % 5_000 == 0:
                progress(f"cli {i + 1}/{cli}")
        for _ in range(traces):
            _fuzz_trace(rng, report, tmp)
    return report


def main(argv: list[str] | None = None) -> int:
    """``python -m nsguard_ref.testing.fuzz``: run a campaign, print its figures as JSON."""
    ap = argparse.ArgumentParser(
        prog="python -m nsguard_ref.testing.fuzz", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--api", type=int, default=100_000, help="Guard.step inputs (default 100000)")
    ap.add_argument("--cli", type=int, default=20_000, help="nsguard-ref guard runs (default 20000)")
    ap.add_argument("--traces", type=int, default=60, help="traces checked (default 60)")
    ap.add_argument("--seed", type=int, default=13)
    args = ap.parse_args(argv)
    rep = run_campaign(
        api=args.api,
        cli=args.cli,
        traces=args.traces,
        seed=args.seed,
        progress=lambda m: print(m, file=sys.stderr),
    )
    print(json.dumps(rep.to_dict(), indent=2))
    return 0 if rep.ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
