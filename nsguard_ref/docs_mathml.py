"""The docs site's maths, rendered at build time: TeX to MathML, so a page needs no network.

``pymdownx.arithmatex`` (generic mode) wraps each ``$…$`` of the Markdown in
``<span class="arithmatex">\\(…\\)</span>`` and each ``$$…$$`` in
``<div class="arithmatex">\\[…\\]</div>``. This module is an mkdocs hook (``hooks:`` in
``mkdocs.yml``): :func:`on_page_content` replaces every such element by MathML from
``latex2mathml``, which browsers render natively — no script, no font or asset fetched at view time.
An equation's ``\\tag{…}`` becomes a label beside the block (MathML Core has no equation numbers).
The page's table of contents gets the same treatment: a heading's maths reaches it as bare
``\\(…\\)`` text (the ``toc`` extension strips the heading's tags), which becomes MathML too.

A TeX expression ``latex2mathml`` cannot convert, or a command it does not know (it would pass
it through as text), fails the build with the page and the expression; nothing is left as raw TeX.
"""

from __future__ import annotations

import html
import re
from typing import Any

from nsguard_ref.errors import NsguardError

_ELEMENT = re.compile(r'<(?P<tag>span|div) class="arithmatex">(?P<body>.*?)</(?P=tag)>', re.DOTALL)
_TAG = re.compile(r"\\tag\{(?P<label>[^{}]*)\}")
_INLINE_TEXT = re.compile(r"\\\((?P<tex>.*?)\\\)", re.DOTALL)
_LEFT_COMMAND = re.compile(r">[^<]*?(\\[A-Za-z]+)")
_DELIMS = {"span": (r"\(", r"\)"), "div": (r"\[", r"\]")}


class MathConversionError(NsguardError, ValueError):
    """A TeX expression of a docs page could not be turned into MathML."""


def tex_to_mathml(tex: str, *, display: bool) -> str:
    """MathML for one TeX expression (without delimiters); a block's ``\\tag`` becomes a label."""
    from latex2mathml.converter import convert  # the docs extra; only the site build needs it

    label = None
    found = list(_TAG.finditer(tex))
    if len(found) > 1:
        raise MathConversionError(f"more than one \\tag in {tex!r}")
    if found:
        if not display:
            raise MathConversionError(f"\\tag in inline maths {tex!r}")
        label = found[0].group("label")
        tex = tex[: found[0].start()] + tex[found[0].end() :]
    try:
        math = convert(tex.strip(), display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises several exception types
        raise MathConversionError(f"latex2mathml cannot convert {tex!r}: {type(exc).__name__} {exc}") from exc
    unknown = _LEFT_COMMAND.search(math)
    if unknown:  # latex2mathml passes a command it does not know through as text
        raise MathConversionError(f"latex2mathml does not know {unknown.group(1)} in {tex!r}")
    if not display:
        return math
    math = math.replace("<math ", '<math style="flex: 1 1 auto" ', 1)
    tag = f'<span class="eqno">({html.escape(label)})</span>' if label is not None else ""
    return f'<div class="arithmatex" style="display: flex; align-items: center">{math}{tag}</div>'


def render_math(page_html: str, *, where: str = "page") -> tuple[str, int]:
    """Replace every arithmatex element of ``page_html`` by MathML; returns the page and the count."""
    count = 0

    def one(m: re.Match[str]) -> str:
        nonlocal count
        tag = m.group("tag")
        opening, closing = _DELIMS[tag]
        # arithmatex escapes <, > and & in the TeX it wraps
        tex = html.unescape(m.group("body")).strip()
        if not (tex.startswith(opening) and tex.endswith(closing)):
            raise MathConversionError(f"{where}: arithmatex {tag} without {opening} … {closing}: {tex!r}")
        try:
            out = tex_to_mathml(tex[len(opening) : -len(closing)], display=tag == "div")
        except MathConversionError as exc:
            raise MathConversionError(f"{where}: {exc}") from exc
        count += 1
        return out

    return _ELEMENT.sub(one, page_html), count


def render_text_math(text: str, *, where: str = "page") -> str:
    """Replace each bare ``\\(…\\)`` of an HTML text (a table-of-contents title) by MathML."""

    def one(m: re.Match[str]) -> str:
        try:
            return tex_to_mathml(html.unescape(m.group("tex")), display=False)
        except MathConversionError as exc:
            raise MathConversionError(f"{where} (table of contents): {exc}") from exc

    return _INLINE_TEXT.sub(one, text)


def _render_toc(items: Any, where: str) -> None:
    for item in items:
        item.title = render_text_math(item.title, where=where)
        _render_toc(item.children, where)


def on_page_content(html_text: str, page: Any, config: Any, files: Any) -> str:
    """mkdocs hook: the page's HTML and its table of contents with their maths as MathML."""
    where = str(getattr(getattr(page, "file", None), "src_uri", "page"))
    _render_toc(getattr(page, "toc", ()), where)
    return render_math(html_text, where=where)[0]
