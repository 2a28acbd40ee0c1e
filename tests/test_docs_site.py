"""The docs site reads offline: the build renders every equation to MathML (nsguard_ref.docs_mathml).

The site is built once into a temporary folder with ``mkdocs build --strict`` (about 2 s). The
number of equations a page must show is counted independently of the hook: the page's Markdown
converted with the extensions of ``mkdocs.yml`` (one arithmatex element per ``$…$`` and ``$$…$$``).
The slow tier opens the built pages in headless Chromium with networking off.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from nsguard_ref.docs_mathml import MathConversionError, render_math, render_text_math, tex_to_mathml

mkdocs_config = pytest.importorskip("mkdocs.config")
markdown = pytest.importorskip("markdown")
pytest.importorskip("pymdownx")
pytest.importorskip("latex2mathml")

ROOT = Path(__file__).resolve().parent.parent
MATHS_PAGES = ("derivations", "parameters", "proofs")
TEX_DELIMITERS = ("\\(", "\\)", "\\[", "\\]", "$$")
_VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "wbr"}


class _Page(HTMLParser):
    """Visible text outside <math>, and the <math> elements of the main column and of the rest."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, bool]] = []  # (tag, opens the main column)
        self.visible: list[str] = []
        self.math_main: list[str] = []  # display attribute of each <math> in role="main"
        self.math_other = 0
        self.math_text: list[str] = []
        self.remote: list[str] = []

    def _inside(self, tag: str) -> bool:
        return any(t == tag for t, _ in self.stack)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        for key in ("src", "href"):
            if tag in ("script", "link", "img", "iframe") and re.match(r"(https?:)?//", a.get(key) or ""):
                self.remote.append(f"<{tag} {key}={a[key]}>")
        if tag == "math":
            if any(main for _, main in self.stack):
                self.math_main.append(a.get("display") or "inline")
            else:
                self.math_other += 1
        if tag not in _VOID:  # a self-closing <mspace/> gets its end tag from handle_startendtag
            self.stack.append((tag, a.get("role") == "main"))

    def handle_endtag(self, tag: str) -> None:
        while self.stack and self.stack.pop()[0] != tag:
            pass

    def handle_data(self, data: str) -> None:
        if self._inside("math"):
            self.math_text.append(data)
        elif not (self._inside("script") or self._inside("style")):
            self.visible.append(data)


def _parse(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    return page


def _expected_equations(name: str) -> tuple[int, int, list[str]]:
    """(block, inline, tags) of a page, from its Markdown and mkdocs.yml's extensions, without the hook."""
    cfg = mkdocs_config.load_config(str(ROOT / "mkdocs.yml"))
    md = markdown.Markdown(extensions=cfg["markdown_extensions"], extension_configs=cfg["mdx_configs"])
    out = md.convert((ROOT / "docs" / f"{name}.md").read_text())
    blocks = re.findall(r'<div class="arithmatex">(.*?)</div>', out, re.DOTALL)
    inline = re.findall(r'<span class="arithmatex">', out)
    tags = [t for b in blocks for t in re.findall(r"\\tag\{([^{}]*)\}", html.unescape(b))]
    return len(blocks), len(inline), tags


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site") / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"), "-d", str(out)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.parametrize("name", MATHS_PAGES)
def test_every_equation_of_the_page_is_mathml_and_no_tex_is_left(site: Path, name: str) -> None:
    n_block, n_inline, tags = _expected_equations(name)
    text = (site / name / "index.html").read_text()
    page = _parse(text)
    assert page.math_main.count("block") == n_block
    assert page.math_main.count("inline") == n_inline
    visible = "".join(page.visible)
    left = [d for d in TEX_DELIMITERS if d in visible]
    assert not left, f"{name}: TeX delimiters {left} in the visible text"
    assert 'class="arithmatex">\\' not in text and "merror" not in text
    # an unconverted command would reach the MathML as text with its backslash
    assert "\\" not in "".join(page.math_text)
    for tag in tags:  # each equation number is shown beside its block
        assert f'<span class="eqno">({html.escape(tag)})</span>' in text, tag
    assert not page.remote, f"{name} loads from the network: {page.remote}"


def test_the_maths_pages_have_equations_to_check() -> None:
    """The derivations page carries the paper's numbered equations (Eqs. 1-11) and inline maths."""
    n_block, n_inline, tags = _expected_equations("derivations")
    assert n_block >= 11 and n_inline > 0
    assert {str(i) for i in range(1, 12)} <= set(tags)


def test_no_page_of_the_site_loads_anything_from_the_network(site: Path) -> None:
    pages = sorted(site.rglob("*.html"))
    assert len(pages) >= len(MATHS_PAGES)
    for p in pages:
        remote = _parse(p.read_text()).remote
        assert not remote, f"{p.relative_to(site)}: {remote}"


def test_headings_with_maths_are_mathml_in_the_table_of_contents(site: Path) -> None:
    page = _parse((site / "derivations" / "index.html").read_text())
    headings_with_maths = len(re.findall(r"^#+ .*\$", (ROOT / "docs" / "derivations.md").read_text(), re.M))
    assert headings_with_maths > 0
    assert page.math_other == headings_with_maths  # the sidebar's entries, outside the main column


def test_a_tag_becomes_a_label_and_entities_are_unescaped() -> None:
    out, n = render_math(
        '<p><span class="arithmatex">\\(a &lt; b\\)</span></p>'
        '<div class="arithmatex">\\[x = \\frac{1}{2} \\tag{Eq. 7}\\]</div>'
    )
    assert n == 2
    page = _parse(out)
    assert "".join(page.visible) == "(Eq. 7)"
    assert "<mo>&#x0003C;</mo>" in out and "<mfrac>" in out and 'display="block"' in out
    assert "tag" not in "".join(page.math_text)


def test_text_maths_of_a_title_becomes_mathml() -> None:
    out = render_text_math("R1 — \\(g_\\mathrm{coll}\\)")
    assert out.startswith("R1 — <math") and "<msub>" in out and "\\" not in out


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ('<div class="arithmatex">\\[x \\tag{1} \\tag{2}\\]</div>', "more than one \\tag"),
        ('<span class="arithmatex">\\(x \\tag{1}\\)</span>', "\\tag in inline maths"),
        ('<span class="arithmatex">x</span>', "without \\( … \\)"),
        ('<span class="arithmatex">\\(x^\\)</span>', "latex2mathml cannot convert"),
        ('<span class="arithmatex">\\(\\nosuch x\\)</span>', "latex2mathml does not know \\nosuch"),
    ],
)
def test_bad_maths_fails_naming_the_page(source: str, message: str) -> None:
    with pytest.raises(MathConversionError, match=re.escape(message)) as err:
        render_math(source, where="derivations.md")
    assert str(err.value).startswith("derivations.md: ")


def test_inline_maths_is_inline_mathml() -> None:
    out = tex_to_mathml("v_\\text{ego}", display=False)
    assert out.startswith("<math") and 'display="inline"' in out and "<div" not in out


def _chromium() -> str:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("CI"):  # CI installs every optional dependency: nothing may skip there
            pytest.fail("chromium is not installed on the CI machine (.ci/run installs it with apt-get)")
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    return browser


def _flags(browser: str, profile: Path) -> list[str]:
    return [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run",
            f"--user-data-dir={profile}"]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("name", ["derivations", "proofs"])
def test_the_maths_renders_in_headless_chromium_without_a_network(
    site: Path, tmp_path: Path, name: str
) -> None:
    """The DOM Chromium holds after loading the file:// page has every equation as <math> and no
    TeX in its text; the screenshot is not blank (a good share of non-white pixels, many colours)."""
    from PIL import Image

    browser = _chromium()
    url = (site / name / "index.html").as_uri()
    dom = subprocess.run(
        [*_flags(browser, tmp_path / "profile-dom"), "--dump-dom", url],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout  # fmt: skip
    page = _parse(dom)
    n_block, n_inline, _ = _expected_equations(name)
    assert page.math_main.count("block") == n_block and page.math_main.count("inline") == n_inline
    visible = "".join(page.visible)
    assert not [d for d in TEX_DELIMITERS if d in visible]
    assert len(visible.split()) > 200  # the page's prose is there
    shot = tmp_path / "shot.png"
    subprocess.run(
        [*_flags(browser, tmp_path / "profile-shot"), "--window-size=1280,2400", f"--screenshot={shot}", url],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    with Image.open(shot) as img:
        rgb = np.asarray(img.convert("RGB"), dtype=np.int32)
    assert rgb.shape[:2] == (2400, 1280)
    non_white = np.count_nonzero(rgb.sum(axis=2) < 720)
    assert non_white > 0.02 * rgb.shape[0] * rgb.shape[1]
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50
