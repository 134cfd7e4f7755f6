"""Checks on the HTML of the reports, shared by the report tests."""

from __future__ import annotations

import re
from html.parser import HTMLParser

# elements without an end tag (HTML void elements)
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class _Tables(HTMLParser):
    """Every ``<table>``'s enclosing elements, as (tag, classes) from the outside in."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, set[str]]] = []
        self.tables: list[list[tuple[str, set[str]]]] = []
        self.style = ""
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append(list(self.stack))
        if tag == "style":
            self._in_style = True
        if tag not in VOID:
            self.stack.append((tag, set((dict(attrs).get("class") or "").split())))

    def handle_startendtag(self, tag, attrs):  # <br/>: nothing to close
        pass

    def handle_endtag(self, tag):
        if tag == "style":
            self._in_style = False
        if tag in VOID:
            return
        # close up to the matching start tag (tolerates implied end tags such as </p>, </li>)
        for i in range(len(self.stack) - 1, -1, -1):
            if self.stack[i][0] == tag:
                del self.stack[i:]
                return
        raise AssertionError(f"</{tag}> without an open <{tag}>")

    def handle_data(self, data):
        if self._in_style:
            self.style += data


def assert_every_table_scrolls(html: str, *, at_least: int = 1) -> int:
    """Every ``<table`` of the page sits inside an element of class ``table-scroll`` whose CSS
    rule (in the page's own style sheet) scrolls sideways (``overflow-x:auto``); returns the
    number of tables (at least ``at_least``)."""
    parser = _Tables()
    parser.feed(html)
    parser.close()
    # the parser saw every <table of the text (none hidden in a comment or a script)
    assert len(parser.tables) == len(re.findall(r"<table\b", html, re.IGNORECASE)) >= at_least, len(parser.tables)
    for i, ancestors in enumerate(parser.tables):
        assert any(tag == "div" and "table-scroll" in classes for tag, classes in ancestors), (i, ancestors)
    rules = dict(re.findall(r"([^{}]+)\{([^{}]*)\}", parser.style))
    assert ".table-scroll" in {k.strip() for k in rules}, parser.style
    body = next(v for k, v in rules.items() if k.strip() == ".table-scroll")
    assert "overflow-x:auto" in body.replace(" ", ""), body
    return len(parser.tables)
