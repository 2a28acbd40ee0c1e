"""``check --report F.html``: one self-contained HTML page of a trace check.

The page needs no network: no script, stylesheet or font is loaded from anywhere, and every figure
is inline SVG. It holds the summary, the counts per class and per rule, and for each worst case
(unsafe, bound_mismatch, conservative, in that order) the step figure of the reference's decision
on that record — the bird's-eye view beside the (u, s) plane, with the candidate's command drawn
against the reference x* — and the episode timeline around it, plus the commands that replay it.

Every figure is followed by its data as JSON (``<script type="application/json"
class="figure-data">``), so a test, or a reader, compares what is drawn with the record without
reading pixels. The worst cases' replayable scene files must have been written first
(:func:`nsguard_ref.oracle.write_worst_cases`).
"""

from __future__ import annotations

import html
import json
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from nsguard_ref.guard import Guard
from nsguard_ref.oracle import CLASSES, RecordResult, Report
from nsguard_ref.oracle.report import departure
from nsguard_ref.plot.drawing import draw_step, draw_timeline
from nsguard_ref.plot.model import decide, load_scenes, picture
from nsguard_ref.plot.scene import scene_picture
from nsguard_ref.plot.timeline import EpisodeStep, timeline
from nsguard_ref.scene import Scene
from nsguard_ref.trace import TraceError, read_trace

__all__ = ["CASE_CLASSES", "TIMELINE_AFTER_STEPS", "render_report", "write_report"]

CASE_CLASSES = ("unsafe", "bound_mismatch", "conservative")
"""The classes whose worst cases the page shows, in this order."""

TIMELINE_AFTER_STEPS = 5
"""How many steps after a worst case its timeline shows (before it: its replay window, at least
the case itself)."""

_STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1320px; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0; }
td, th { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
th { background: #f3f3f3; } td:first-child, th:first-child { text-align: left; }
.ok { color: #1a7f37; font-weight: bold; } .failed { color: #c62828; font-weight: bold; }
section.case { border-top: 2px solid #ddd; margin-top: 2em; padding-top: 0.5em; }
figure { margin: 0.5em 0; } figure svg { max-width: 100%; height: auto; }
pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; }
"""


def _svg(draw: Any) -> str:
    """Call ``draw(path)`` on a temporary ``.svg`` and return the SVG element (no XML prolog)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "figure.svg"
        draw(path)
        text = path.read_text(encoding="utf-8")
    return text[text.index("<svg") :]


def _data(obj: Mapping[str, Any]) -> str:
    # "</" cannot end the script element early: JSON allows "<\/" for "</".
    text = json.dumps(obj, sort_keys=True, allow_nan=False).replace("</", "<\\/")
    return f'<script type="application/json" class="figure-data">{text}</script>'


def _episode_windows(report: Report, cases: list[RecordResult]) -> dict[int, list[EpisodeStep]]:
    """The records of each case's episode around it, read in one pass over the trace.

    A window starts at the first scene of the case's replay file (the reference's state is empty
    there) and ends :data:`TIMELINE_AFTER_STEPS` steps after the case.
    """
    windows: dict[int, tuple[str, int, int]] = {}
    for r in cases:
        if r.episode is None or r.step is None or r.line not in report.worst_files:
            continue
        scenes = load_scenes(report.worst_files[r.line])
        first = scenes[0].get("step") if isinstance(scenes[0], dict) else None
        windows[r.line] = (
            r.episode,
            first if isinstance(first, int) else r.step,
            r.step + TIMELINE_AFTER_STEPS,
        )
    out: dict[int, list[EpisodeStep]] = {line: [] for line in windows}
    if not windows or report.files or not Path(report.source).is_file():
        return out
    episodes = {ep for ep, _, _ in windows.values()}
    last: dict[str, int] = {}
    for line, rec in read_trace(report.source):
        if isinstance(rec, TraceError) or rec.episode not in episodes:
            continue
        if rec.episode in last and rec.step <= last[rec.episode]:
            continue  # out of order: invalid for `check`, and it did not advance the state
        last[rec.episode] = rec.step
        for case, (ep, lo, hi) in windows.items():
            if rec.episode == ep and lo <= rec.step <= hi:
                out[case].append(EpisodeStep(rec.scene, rec.output, rec.bounds, line))
    for steps in out.values():
        steps.sort(
            key=lambda s: s.scene.step if isinstance(s.scene, Scene) and s.scene.step is not None else 0
        )
    return out


def _case(report: Report, r: RecordResult, steps: list[EpisodeStep], guard: Guard) -> list[str]:
    what = departure(r)
    attrs = {
        "data-line": str(r.line),
        "data-class": r.cls,
        "data-episode": r.episode or "",
        "data-step": "" if r.step is None else str(r.step),
        "data-candidate": json.dumps(None if r.candidate is None else list(r.candidate)),
        "data-reference": json.dumps(None if r.expected is None else list(r.expected)),
    }
    attr_text = " ".join(f'{k}="{html.escape(v)}"' for k, v in attrs.items())
    out = [
        f'<section class="case" id="line-{r.line}" {attr_text}>',
        f"<h3>{html.escape(r.cls)}: line {r.line} ({html.escape(str(r.episode))}, step {r.step})</h3>",
        f"<p>candidate {html.escape(repr(r.candidate))}, reference x* {html.escape(repr(r.expected))}; "
        f"{html.escape(what)}; rules {html.escape(', '.join(r.named_rules) or '-')}"
        f"{' (decided exactly)' if r.exact else ''}.</p>",
    ]
    replay = report.worst_files.get(r.line)
    if replay is None:
        out += ["<p>No replay file was written for this case.</p>", "</section>"]
        return out
    scenes = load_scenes(replay)
    decision = decide(guard, scenes)
    pic = picture(decision, guard.table, f"line {r.line}: reference decision")
    spic = scene_picture(decision, scenes[-1], guard.params, f"line {r.line}")
    cand = r.candidate
    prof = html.escape(report.profile)
    svg = _svg(lambda p: draw_step(pic, spic, p, candidate=cand))
    out += [
        f'<figure class="step" data-line="{r.line}">{svg}',
        "<figcaption>The reference's decision on this record: the scene from above (left) and the "
        "(u, s) plane (right) with the candidate's command (black circle) against x* (red "
        "star).</figcaption>",
        _data(
            {
                "kind": "step",
                "line": r.line,
                "candidate": None if cand is None else list(cand),
                "plane": pic.to_dict(),
                "scene": spic.to_dict(),
            }
        ),
        "</figure>",
    ]
    if not steps:  # an archive, or no trace to read: the replay window alone
        steps = [EpisodeStep(s) for s in scenes]
    tl = timeline(guard, steps, f"episode {r.episode} around line {r.line} (step {r.step})")
    out += [
        f'<figure class="timeline" data-line="{r.line}">{_svg(lambda p: draw_timeline(tl, p, mark=r.step))}',
        "<figcaption>The episode from the start of the replay window to "
        f"{TIMELINE_AFTER_STEPS} steps after the case (dotted line).</figcaption>",
        _data({"kind": "timeline", "line": r.line, **tl.to_dict()}),
        "</figure>",
        "<p>Replay:</p>",
        f"<pre>nsguard-ref guard {html.escape(replay)} --profile {prof}\n"
        f"nsguard-ref plot {html.escape(replay)} -o line-{r.line}.png --profile {prof}</pre>",
        "</section>",
    ]
    return out


def render_report(report: Report, guard: Guard | None = None) -> str:
    """The HTML page of ``report`` (see the module docstring).

    Parameters
    ----------
    report
        A finished check whose worst cases' replay files are written.
    guard
        The reference guard of the check (its profile and rules table); by default the report's
        profile with the shipped table.
    """
    guard = guard if guard is not None else Guard(report.profile)
    s = report.summary
    verdict = "ok" if report.ok else "FAILED"
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>Trace check: {e(report.source)}</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>Trace check: <code>{e(report.source)}</code></h1>",
        '<table class="summary">',
        f"<tr><th>records</th><td>{s.records}</td></tr>",
        f"<tr><th>episodes</th><td>{s.episodes}</td></tr>",
        f"<tr><th>profile</th><td>{e(report.profile)}</td></tr>",
        f"<tr><th>tolerance</th><td>{report.tol:g}</td></tr>",
        f"<tr><th>engine</th><td>{e(report.engine)}</td></tr>",
        f'<tr><th>result</th><td class="{verdict.lower()}">{verdict} '
        f"(exit code {report.exit_code})</td></tr>",
        "</table>",
    ]
    if report.stream_error is not None:
        out.append(
            f'<p class="failed">Damaged trace: {e(str(report.stream_error))}; earlier verdicts kept.</p>'
        )
    out += ["<h2>Classes</h2>", '<table class="classes"><tr><th>class</th><th>records</th></tr>']
    out += [f'<tr data-class="{c}"><td>{c}</td><td>{s.classes[c]}</td></tr>' for c in reversed(CLASSES)]
    out += [
        "</table>",
        "<h2>Per rule</h2>",
        '<table class="rules"><tr><th>rule</th><th>unsafe</th><th>bound_mismatch</th>'
        "<th>conservative</th></tr>",
    ]
    for rule, row in s.rule_table().items():
        out.append(
            f'<tr data-rule="{e(rule)}"><td>{e(rule)}</td><td>{row["unsafe"]}</td>'
            f"<td>{row['bound_mismatch']}</td><td>{row['conservative']}</td></tr>"
        )
    out.append("</table>")
    if s.invalid:
        out += ["<h2>Invalid records</h2>", "<ul>"]
        out += [f"<li>line {r.line}: {e(str(r.field))}: {e(str(r.reason))}</li>" for r in s.invalid[:50]]
        out.append("</ul>")
    cases = [r for cls in CASE_CLASSES for r in s.worst_cases(cls)]
    windows = _episode_windows(report, cases)
    out.append("<h2>Worst cases</h2>")
    if not cases:
        out.append("<p>None: every valid record agrees with the reference.</p>")
    for r in cases:
        out += _case(report, r, windows.get(r.line, []), guard)
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_report(report: Report, path: str | Path, guard: Guard | None = None) -> Path:
    """Write :func:`render_report` to ``path`` (UTF-8); returns the path."""
    out = Path(path)
    out.write_text(render_report(report, guard), encoding="utf-8")
    return out
