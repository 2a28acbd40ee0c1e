"""The C guard: a small port of the guard in C99 on the generated lowering, and its planted defects.

Sources (shipped with the package): ``guard.c``/``guard.h`` (the rules' procedures and the clamp
projection), ``json.c``/``json.h`` (a small JSON reader) and ``driver.c`` (the stdin/stdout
driver speaking the conformance protocol, ``spec/conform.schema.json``), compiled against the
generated ``spec/c/nsguard_lowered.{h,c}``. :func:`build_guard` compiles them with the system
``cc``; ``nsguard-ref cgen --build build/c-guard`` does the same from the command line, and
``nsguard-ref conform -- build/c-guard`` certifies the result.

:data:`DEFECTS` are one-line bugs a port typically has, each planted in a temporary copy of the
sources by :func:`build_guard` (``defect=...``); ``tests/test_conform.py`` shows conform flags
each with the rule it breaks.
"""

from __future__ import annotations

import re
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from nsguard_ref.cbuild import BuildError, compile_c
from nsguard_ref.lower import c as lower_c

__all__ = ["DEFECTS", "SOURCES", "Defect", "build_guard", "source_dir"]

SOURCES: Final[tuple[str, ...]] = ("driver.c", "guard.c", "json.c")
"""The hand-written C files (next to this module), compiled with the generated source."""


def source_dir() -> Path:
    """The folder holding the C guard's sources."""
    return Path(__file__).resolve().parent


@dataclass(frozen=True)
class Defect:
    """A planted bug: where, what it changes, and the rule whose verdicts must show it.

    ``apply`` maps the original text of ``file`` to the defective text; it raises
    :class:`~nsguard_ref.cbuild.BuildError` when the code it targets has moved (so a defect can
    never silently become a no-op).
    """

    name: str
    file: str
    description: str
    rule: str
    apply: Callable[[str], str]


def _replace(old: str, new: str) -> Callable[[str], str]:
    def apply(text: str) -> str:
        if text.count(old) != 1:
            raise BuildError(f"defect target not found exactly once: {old!r}")
        return text.replace(old, new)

    return apply


def _drop_eq7_branch(text: str) -> str:
    # R1's v_allow in every variant: keep the v_obs >= 0 case of Eq. 7 for every v_obs.
    pattern = re.compile(r"(const double r1_v_allow = )\(\(v_obs >= 0\) \? \((.*?)\) : \(.*\)\);$", re.M)
    out, n = pattern.subn(r"\1\2;", text)
    if n == 0:
        raise BuildError("defect target not found: r1_v_allow's two-case ternary")
    return out


DEFECTS: Final[tuple[Defect, ...]] = (
    Defect(
        "float_not_double",
        "guard.c",
        "R1 keeps each obstacle's gap, speed and bound in float instead of double",
        "R1",
        _replace(
            "    double gap_m, v_obs_mps, bound;\n} obstacle;",
            "    float gap_m, v_obs_mps, bound;\n} obstacle;",
        ),
    ),
    Defect(
        "eq7_missing_branch",
        lower_c.SOURCE,
        "Eq. 7's approaching case (v_obs < 0) is missing: v_allow uses the moving-away form for every v_obs",
        "R1",
        _drop_eq7_branch,
    ),
    Defect(
        "steer_sign_flip",
        "guard.c",
        "the right-steer clamp returns the bound with the wrong sign (+s_max for s0 < -s_max)",
        "R5",
        _replace("(scene->s < lo_s ? lo_s : scene->s)", "(scene->s < lo_s ? -lo_s : scene->s)"),
    ),
    Defect(
        "coast_hold_off_by_one",
        "guard.c",
        "the coast hold releases the track one step early (missing + 1 < n_hold)",
        "R1",
        _replace("state->missing_steps < p->n_hold", "state->missing_steps + 1 < p->n_hold"),
    ),
)
"""The planted defects of issue 16, point 4."""


def build_guard(out: str | Path, *, defect: str | None = None) -> Path:
    """Compile the C guard into the executable ``out``; with ``defect``, a copy with that bug.

    Raises
    ------
    BuildError
        If ``cc`` is missing, the sources do not compile, or ``defect`` is unknown.
    """
    generated = lower_c.output_dir()
    here = source_dir()
    if defect is None:
        return compile_c(
            [here / s for s in SOURCES] + [generated / lower_c.SOURCE], out, include=[here, generated]
        )
    chosen = {d.name: d for d in DEFECTS}.get(defect)
    if chosen is None:
        raise BuildError(f"unknown defect {defect!r}; known: {', '.join(d.name for d in DEFECTS)}")
    with tempfile.TemporaryDirectory(prefix="c-guard-defect-") as tmp:
        work = Path(tmp)
        for name in (*SOURCES, "guard.h", "json.h"):
            shutil.copy(here / name, work / name)
        for name in (lower_c.HEADER, lower_c.SOURCE):
            shutil.copy(generated / name, work / name)
        target = work / chosen.file
        target.write_text(chosen.apply(target.read_text(encoding="utf-8")), encoding="utf-8")
        return compile_c([work / s for s in (*SOURCES, lower_c.SOURCE)], out, include=[work])
