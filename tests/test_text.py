"""File-derived text is escaped before it reaches the terminal (issue 19, item 7)."""

from __future__ import annotations

from helpers import HOSTILE
from iblkit.text import printable


def test_printable_escapes_controls() -> None:
    out = printable(HOSTILE)
    assert out.isprintable()
    assert out == "\\x1b[2J\\x1b]0;pwned\\x07\\r\\x9b31m\\u202etxt.exe\\x00"
    assert printable("café normal.png \\ ok") == "café normal.png \\ ok"
    assert printable("a\tb\nc") == "a\\tb\\nc"
    assert printable(5) == "5"
