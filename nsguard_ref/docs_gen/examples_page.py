"""``docs/examples.md`` and its figures: the (u, s) picture and bird's-eye view of every example
scene, and the timelines of the bundled traces' episodes."""

from __future__ import annotations

import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nsguard_ref.docs_gen.common import FIGURES, HEADER, REGENERATE, DocsError

if TYPE_CHECKING:
    from nsguard_ref.docs_gen.sources import DocSources

__all__ = [
    "TIMELINES",
    "ExampleEntry",
    "figure_meta",
    "read_examples_index",
    "read_figure_meta",
    "render_examples",
    "timeline_figure",
]


@dataclass(frozen=True)
class ExampleEntry:
    """One row of ``examples/scenes/README.md``: a scene file and its documented outcome.

    Attributes
    ----------
    file
        The scene file name.
    shows
        What it shows.
    binding
        The rules documented to bind (at every step of a sequence); empty for none.
    intervened
        Whether the guard is documented to change the proposal (at every step).
    """

    file: str
    shows: str
    binding: tuple[str, ...]
    intervened: bool


def read_examples_index(scenes_dir: Path) -> list[ExampleEntry]:
    """Parse the table of ``scenes_dir/README.md`` (columns: file, shows, binding, intervened).

    Raises
    ------
    DocsError
        If the README is missing, a row is malformed, or a listed file does not exist / a scene
        file is not listed.
    """
    readme = scenes_dir / "README.md"
    if not readme.is_file():
        raise DocsError(f"examples index not found: {readme}")
    out: list[ExampleEntry] = []
    for n, line in enumerate(readme.read_text().splitlines(), start=1):
        if not line.startswith("| `"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4:
            raise DocsError(f"{readme}:{n}: expected 4 columns (file, shows, binding, intervened)")
        file, shows, binding, intervened = cells
        if intervened not in ("yes", "no"):
            raise DocsError(f"{readme}:{n}: intervened must be yes or no, got {intervened!r}")
        rules = () if binding == "none" else tuple(r.strip() for r in binding.split(","))
        out.append(ExampleEntry(file.strip("`"), shows, rules, intervened == "yes"))
    listed = {e.file for e in out}
    present = {p.name for p in scenes_dir.glob("*.json")}
    if listed - present:
        raise DocsError(f"{readme}: lists missing scene file(s) {sorted(listed - present)}")
    if present - listed:
        raise DocsError(f"{readme}: scene file(s) {sorted(present - listed)} have no README row")
    return out


def figure_meta(pic: Any, scene_pic: Any = None) -> str:
    import matplotlib

    data = {"generator": REGENERATE, "matplotlib": matplotlib.__version__, "picture": pic.to_dict()}
    if scene_pic is not None:
        data["scene"] = scene_pic.to_dict()
    return json.dumps(data, sort_keys=True)


def read_figure_meta(svg: Path) -> dict[str, Any] | None:
    m = re.search(r"<dc:description>(.*?)</dc:description>", svg.read_text(), re.S)
    if m is None:
        return None
    try:
        data = json.loads(html.unescape(m.group(1)))
    except json.JSONDecodeError:
        return None
    return data if isinstance(data, dict) else None


def render_examples(src: DocSources, out: Path) -> str:
    from nsguard_ref.guard import Guard
    from nsguard_ref.plot.drawing.scene import draw_step
    from nsguard_ref.plot.model import decide, load_scenes, picture
    from nsguard_ref.plot.scene import scene_picture

    if not src.scenes_dir.is_dir():
        raise DocsError(f"example scenes folder not found: {src.scenes_dir}")
    entries = read_examples_index(src.scenes_dir)
    (out / FIGURES).mkdir(parents=True, exist_ok=True)
    lines = [
        HEADER,
        "",
        "# Examples",
        "",
        "The scenes in `examples/scenes/`, each run through the guard (`paper` profile) and drawn "
        "twice. Left, the scene from above as the rules saw it (x forward up, y left to the left, "
        "ego frame): the ego's footprint with its axles, the planned waypoints and the path R1 gated "
        "on with arc-length ticks, R1's gate corridor (shaded; ω_tight on bypass intent), every "
        "detection (class, confidence, reported velocity) and radar return (radial velocity; dotted "
        "link when fused), labelled with the rule each feeds, the chosen obstacle (bold outline) "
        "with its gap and d_safe drawn beside the path, the stop line with R3's hazard distance and "
        "buffer, R4's crossing corridor at each pedestrian's t_reach (hatched when inside), and the "
        "speeds (v_ego, R2's limit, R1's v_allow). Right, the paper's (u, s) picture: the command "
        "square U, the feasible set C (green), each rule's constraint line (bold: binding; dashed: "
        "active; dotted: inactive), the proposal x0 (blue cross), the executed command x* (red star) "
        "and the move between them. Reproduce one with "
        "`nsguard-ref plot examples/scenes/FILE.json -o FIG.png`.",
        "",
    ]
    for e in entries:
        guard = Guard("paper", override=src.params_override, table=src.table)
        scenes = load_scenes(src.scenes_dir / e.file)
        decision = decide(guard, scenes)
        name = e.file if len(scenes) == 1 else f"{e.file} (last of {len(scenes)} steps)"
        pic = picture(decision, src.table, name)
        scene_pic = scene_picture(decision, scenes[-1], guard.params)
        stem = Path(e.file).stem
        draw_step(pic, scene_pic, out / FIGURES / f"{stem}.svg", metadata=figure_meta(pic, scene_pic))
        binding = ", ".join(decision.binding) or "none"
        x0 = decision.proposal
        lines += [f"## `{e.file}`", "", e.shows, ""]
        if x0 is not None:
            lines += [
                f"Proposal x0 = ({x0.u:.4g}, {x0.s:.4g}) → executed x* = ({decision.command.u:.4g}, "
                f"{decision.command.s:.4g}); binding: {binding}; status `{decision.status}`"
                + (f" (step {len(scenes) - 1})." if len(scenes) > 1 else "."),
                "",
            ]
        lines += [f"![bird's-eye view and (u, s) picture of {e.file}](figures/{stem}.svg)", ""]
    lines += _render_timelines(src, out)
    return "\n".join(lines).rstrip() + "\n"


TIMELINES: tuple[tuple[str, str, str], ...] = (
    (
        "departures.jsonl",
        "dep-leader",
        "10 m/s toward a stopped car, the agent asking for throttle; the candidate departs from the "
        "reference at the records `examples/traces/README.md` lists (its out-of-order copy of "
        "step 1, an invalid record, is not drawn).",
    ),
    (
        "reference.jsonl",
        "ep4",
        "A leader that the detector loses for some steps: R1 coasts the track on its last "
        "estimate, then confirms it again (the bottom strip).",
    ),
)
"""The episodes of the bundled traces (``examples/traces/``) whose timeline ``examples.md``
draws: (trace file, episode, what it shows)."""


def timeline_figure(trace: str, episode: str) -> str:
    return f"{FIGURES}/timeline-{Path(trace).name.split('.')[0]}-{episode}.svg"


def _runs(values: Sequence[Any], steps: Sequence[int]) -> str:
    """``a at steps 0–1, b 2–12, …``: the runs of equal values over the steps."""
    out: list[str] = []
    k = 0
    while k < len(values):
        j = k
        while j + 1 < len(values) and values[j + 1] == values[k]:
            j += 1
        span = f"{steps[k]}" if j == k else f"{steps[k]}–{steps[j]}"
        out.append(f"{values[k]} {span}")
        k = j + 1
    return ", ".join(out)


def _render_timelines(src: DocSources, out: Path) -> list[str]:
    """The section of ``examples.md`` with the timelines of :data:`TIMELINES` (figures into ``out``)."""
    import matplotlib

    from nsguard_ref.guard import Guard
    from nsguard_ref.plot.drawing.timeline import draw_timeline
    from nsguard_ref.plot.timeline import episode_steps, figure_data, timeline

    traces = src.scenes_dir.parent / "traces"
    lines = [
        "## Episode timelines",
        "",
        "One episode of a bundled trace (`examples/traces/`) over its steps, run through the "
        "reference guard (`paper` profile). Top, u: the proposal u0 (blue crosses), the reference's "
        "u* (red stars), the candidate's executed u (black dots) and each rule's bound of g, with "
        "the binding rule as a band in its colour; then the same for s with ±g_lat; then the ego "
        "speed against R1's v_allow and R2's limit; at the bottom R1's track state (seen before "
        "confirmation, confirmed, coasting). Reproduce one with "
        "`nsguard-ref plot examples/traces/TRACE --episode E -o FIG.svg`; "
        "`nsguard-ref sim … --plot-episode N` draws the same figure for a simulated episode, and "
        "`sim … --trace-out F.jsonl` writes every guarded step of a run as a trace (the run's "
        "parameters beside it, `F.params.toml`) that `plot F.jsonl --episode E --params "
        "F.params.toml` draws and `check F.jsonl --params F.params.toml` finds agreeing throughout.",
        "",
    ]
    for trace, episode, shows in TIMELINES:
        guard = Guard("paper", override=src.params_override, table=src.table)
        steps = episode_steps(traces / trace, episode)
        tl = timeline(guard, steps, f"{trace}: episode {episode} ({len(steps)} steps)")
        rel = timeline_figure(trace, episode)
        meta = figure_data(tl, generator=REGENERATE, matplotlib=matplotlib.__version__)
        draw_timeline(tl, out / rel, metadata=meta)
        binding = ["+".join(b) or "none" for b in tl.binding]
        off = [
            n for n, c, x in zip(tl.steps, tl.candidate, tl.command, strict=True) if c is not None and c != x
        ]
        departs = f"at steps {', '.join(map(str, off))}" if off else "nowhere"
        lines += [
            f"### `{trace}`, episode `{episode}`",
            "",
            shows,
            "",
            f"{len(tl.steps)} steps (trace lines {tl.lines[0]}–{tl.lines[-1]}); binding: "
            f"{_runs(binding, tl.steps)}; R1's track: {_runs(tl.track, tl.steps)}; the candidate's "
            f"command differs from x* {departs}.",
            "",
            f"![timeline of {trace}, episode {episode}]({rel})",
            "",
        ]
    return lines
