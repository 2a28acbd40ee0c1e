"""Running a candidate guard against the vectors (:func:`run_vectors`)."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from nsguard_ref.candidate import candidate_output
from nsguard_ref.errors import SceneError
from nsguard_ref.params import Params, load_params
from nsguard_ref.scene import Scene
from nsguard_ref.vectors.io import CONFORMANCE_TOL, apply_nonfinite, load_vectors


@dataclass(frozen=True)
class ConformanceFailure:
    """One vector a candidate does not reproduce."""

    file: str
    case: str
    step: int | None
    what: str
    expected: Any
    got: Any

    def __str__(self) -> str:
        where = f"{self.file}:{self.case}" + ("" if self.step is None else f"[step {self.step}]")
        return f"{where}: {self.what}: expected {self.expected!r}, got {self.got!r}"


@dataclass
class ConformanceReport:
    """How a candidate fared on the vectors: cases run, passed, skipped (not applicable), failures."""

    run: int = 0
    passed: int = 0
    skipped: int = 0
    failures: list[ConformanceFailure] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures

    def to_text(self) -> str:
        head = (
            f"vectors: {self.run} run, {self.passed} passed, {len(self.failures)} failed, "
            f"{self.skipped} skipped"
        )
        return "\n".join([head, *(f"  {f}" for f in self.failures[:50])])


CandidateFactory = Callable[[Params], Any]
"""Builds a candidate (an object with ``.step(scene, state) -> (output, state)``) for parameters."""


def _close(a: float, b: float, tol: float) -> bool:
    return abs(a - b) <= tol


def run_vectors(
    make_candidate: CandidateFactory,
    directory: str | os.PathLike[str] | None = None,
    *,
    tol: float = CONFORMANCE_TOL,
    project: Callable[[Any, Any, Any], Sequence[float] | None] | None = None,
    formulas: Callable[[Params], Any] | None = None,
) -> ConformanceReport:
    """Run a candidate guard over the conformance vectors.

    Parameters
    ----------
    make_candidate
        ``params -> candidate``; the candidate's ``.step(scene, state)`` returns ``(output,
        state)`` as for :func:`nsguard_ref.testing.crosscheck` (a Command, a ``(Command, bounds)``
        pair, or an object with ``.command`` and ``.bounds``). It receives scene *dicts* for the
        ``invalid`` vectors and must return the fail-safe command there (or raise a
        :class:`~nsguard_ref.errors.SceneError` naming the expected field).
    directory
        The vectors (``spec/vectors`` by default).
    tol
        Absolute tolerance on commands, bounds and formula values.
    project
        Optional ``(D, g, x0) -> (u, s)`` (``None`` for an empty set) run on the projection
        vectors; skipped without it.
    formulas
        Optional ``params -> object`` with the :class:`~nsguard_ref.formulas.Formulas` methods
        (``d_safe_m``, ``v_allow_mps``) run on the formula vectors; skipped without it.
    """
    report = ConformanceReport()
    cache: dict[str, Any] = {}

    def candidate_for(case: Mapping[str, Any]) -> Any:
        key = json.dumps([case.get("profile", "paper"), case.get("params_override", {})], sort_keys=True)
        if key not in cache:
            params = load_params(case.get("profile", "paper"))
            if case.get("params_override"):
                params = params.replace(**case["params_override"])
            cache[key] = make_candidate(params)
        return cache[key]

    def compare(
        file: str, case: Mapping[str, Any], step: int | None, out: Any, exp: Mapping[str, Any]
    ) -> bool:
        command, bounds = candidate_output(out)
        ok = True
        want = exp["command"]
        if not (_close(command.u, want["u"], tol) and _close(command.s, want["s"], tol)):
            report.failures.append(
                ConformanceFailure(file, case["name"], step, "command", want, command.to_dict())
            )
            ok = False
        if bounds is not None:
            for name, value in bounds.items():
                if not _close(value, exp["bounds"][name], tol):
                    report.failures.append(
                        ConformanceFailure(
                            file, case["name"], step, f"bound {name}", exp["bounds"][name], value
                        )
                    )
                    ok = False
        return ok

    for file, doc in load_vectors(directory).items():
        for case in doc.get("cases", []):
            kind = case["kind"]
            if kind == "formula":
                if formulas is None:
                    report.skipped += 1
                    continue
                report.run += 1
                fn = getattr(formulas(load_params(case["profile"])), case["formula"])
                got = fn(*case["args"].values())
                if _close(got, case["expected"], tol):
                    report.passed += 1
                else:
                    report.failures.append(
                        ConformanceFailure(file, case["name"], None, "value", case["expected"], got)
                    )
                continue
            if kind == "projection":
                if project is None:
                    report.skipped += 1
                    continue
                report.run += 1
                got = project(case["D"], case["g"], case["x0"])
                exp = case["expected"]
                if exp["infeasible"]:
                    good = got is None
                else:
                    good = (
                        got is not None
                        and _close(got[0], exp["x"][0], tol)
                        and _close(got[1], exp["x"][1], tol)
                    )
                if good:
                    report.passed += 1
                else:
                    report.failures.append(
                        ConformanceFailure(
                            file, case["name"], None, "x*", None if exp["infeasible"] else exp["x"], got
                        )
                    )
                continue
            report.run += 1
            cand = candidate_for(case)
            if kind == "step":
                out, _ = cand.step(Scene.from_dict(case["scene"]), None)
                report.passed += compare(file, case, None, out, case["expected"])
            elif kind == "sequence":
                state = None
                good = True
                for i, st in enumerate(case["steps"]):
                    out, state = cand.step(Scene.from_dict(st["scene"]), state)
                    good = compare(file, case, i, out, st["expected"]) and good
                report.passed += good
            elif kind == "invalid":
                raw = apply_nonfinite(json.loads(json.dumps(case["scene"])), case.get("nonfinite", []))
                exp = case["expected"]
                try:
                    out, _ = cand.step(raw, None)
                except SceneError as exc:
                    if exc.field == exp["error_field"]:
                        report.passed += 1
                    else:
                        report.failures.append(
                            ConformanceFailure(
                                file, case["name"], None, "error field", exp["error_field"], exc.field
                            )
                        )
                    continue
                command, _ = candidate_output(out)
                if command.to_dict() == exp["command"]:
                    report.passed += 1
                else:
                    report.failures.append(
                        ConformanceFailure(
                            file, case["name"], None, "fail-safe command", exp["command"], command.to_dict()
                        )
                    )
            else:
                report.skipped += 1
    return report
