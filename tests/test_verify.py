"""``nsguard-ref verify``: every stage passes on the checkout; a broken stage fails the run."""

from __future__ import annotations

import pytest

from nsguard_ref import verify
from nsguard_ref.cli import main


def test_verify_passes_every_stage_on_the_checkout(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify"]) == 0
    out = capsys.readouterr().out
    for name in ("selfcheck", "prove paper+sampled", "vectors", "trace", "docs"):
        assert any(line.startswith(name) and " ok " in line for line in out.splitlines()), name
    assert "5 passed, 0 failed" in out


def test_a_stage_that_raises_is_failed_not_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken() -> tuple[bool, str]:
        raise RuntimeError("the vectors folder vanished")

    monkeypatch.setattr(verify, "STAGES", (("vectors", broken), ("trace", verify.stage_trace)))
    stages = verify.run_verify(progress=None)
    assert [s.verdict for s in stages] == ["failed", "ok"]
    assert "vanished" in stages[0].summary


def test_docs_stage_outside_a_checkout_says_not_run(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(verify, "_checkout_root", lambda: None)
    ok, text = verify.stage_docs()
    assert ok is None and text.startswith("not run")
