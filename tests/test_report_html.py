"""``check --report F.html``: the page holds every worst case, and each figure's data is its record's."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from nsguard_ref.cli import main
from nsguard_ref.oracle import check_trace, write_worst_cases
from nsguard_ref.report_html import CASE_CLASSES, render_report

DEPARTURES = Path(__file__).resolve().parents[1] / "examples" / "traces" / "departures.jsonl"


class _Page(HTMLParser):
    """Collects the case sections, the figures' JSON data and every URL-bearing attribute."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[dict[str, str]] = []
        self.data: list[dict[str, Any]] = []
        self.urls: list[str] = []
        self.tags: set[str] = set()
        self._in_data = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        self.tags.add(tag)
        if tag == "section" and a.get("class") == "case":
            self.sections.append(a)
        self._in_data = tag == "script" and a.get("class") == "figure-data"
        self.urls += [v for k, v in a.items() if k in ("src", "href", "xlink:href") and not v.startswith("#")]

    def handle_endtag(self, tag: str) -> None:
        self._in_data = False

    def handle_data(self, data: str) -> None:
        if self._in_data:
            self.data.append(json.loads(data))


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, str]:
    out = tmp_path_factory.mktemp("report")
    report = check_trace(DEPARTURES)
    write_worst_cases(report, out / "check-worst")
    return report, render_report(report)


def test_every_worst_case_is_on_the_page_with_its_figures(page: tuple[Any, str]) -> None:
    report, text = page
    p = _Page()
    p.feed(text)
    cases = [r for cls in CASE_CLASSES for r in report.summary.worst_cases(cls)]
    assert len(cases) == 5  # departures.jsonl: 2 unsafe, 1 bound_mismatch, 2 conservative
    assert [int(s["data-line"]) for s in p.sections] == [r.line for r in cases]
    for sec, r in zip(p.sections, cases, strict=True):
        assert sec["data-class"] == r.cls and sec["data-episode"] == r.episode
        assert json.loads(sec["data-candidate"]) == list(r.candidate)
        assert json.loads(sec["data-reference"]) == list(r.expected)
        step = next(d for d in p.data if d["kind"] == "step" and d["line"] == r.line)
        assert step["plane"]["command"] == list(r.expected)  # the reference's x* of this record
        assert step["candidate"] == list(r.candidate)
        tl = next(d for d in p.data if d["kind"] == "timeline" and d["line"] == r.line)
        k = tl["steps"].index(r.step)
        assert tl["command"][k] == list(r.expected) and tl["candidate"][k] == list(r.candidate)
        assert tl["lines"][k] == r.line


def test_the_page_is_self_contained(page: tuple[Any, str]) -> None:
    """No URL to fetch (no external script, style, image or font); every figure is inline SVG."""
    _, text = page
    p = _Page()
    p.feed(text)
    assert p.urls == [] and "link" not in p.tags and "img" not in p.tags
    # the only URLs are the SVG metadata's XML namespace names, which are never fetched
    found = set(re.findall(r"https?://[^\"' <]*", text))
    assert found <= {
        "http://creativecommons.org/ns#",
        "http://purl.org/dc/dcmitype/StillImage",
        "http://purl.org/dc/elements/1.1/",
        "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
        "http://www.w3.org/1999/xlink",
        "http://www.w3.org/2000/svg",
    }
    assert text.count("<svg") == 10 and "<!DOCTYPE svg" not in text


def test_check_cli_writes_html_for_an_html_suffix(tmp_path: Path) -> None:
    out = tmp_path / "r.html"
    assert main(["check", str(DEPARTURES), "--report", str(out)]) == 1  # unsafe records
    text = out.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.count('<section class="case"') == 5
    assert (tmp_path / "check-worst").is_dir()


@pytest.mark.slow
def test_report_renders_in_headless_chromium(tmp_path: Path) -> None:
    """Open the page in Chromium (Debian's package) with networking off; the screenshot is not blank:
    a good share of the pixels is neither white nor one colour."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("CI"):  # CI installs every optional dependency: nothing may skip there
            pytest.fail("chromium is not installed on the CI machine (.ci/run installs it with apt-get)")
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    out = tmp_path / "r.html"
    main(["check", str(DEPARTURES), "--report", str(out)])
    shot = tmp_path / "shot.png"
    subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1320,3000",
         f"--screenshot={shot}", out.as_uri()],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    with Image.open(shot) as img:
        rgb = np.asarray(img.convert("RGB"), dtype=np.int32)
    assert rgb.shape[0] >= 2000
    non_white = np.count_nonzero(rgb.sum(axis=2) < 720)
    assert non_white > 0.05 * rgb.shape[0] * rgb.shape[1]
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50  # text and figures, not a flat page
