"""Terminal-safe text: file-derived strings never reach the terminal as control sequences."""

from __future__ import annotations


def printable(text: object) -> str:
    """``text`` with every control, format or separator character written as an escape.

    ``\\x1b[2J`` becomes the six characters ``\\x1b[2J``; tabs and newlines become ``\\t`` and
    ``\\n``; bidi overrides such as U+202E become ``\\u202e``. Printable text, including
    non-ASCII letters, is unchanged, and a backslash stays a single backslash.
    """
    s = str(text)
    if s.isprintable():
        return s
    return "".join(ch if ch.isprintable() else _escape(ch) for ch in s)


def _escape(ch: str) -> str:
    named = {"\t": "\\t", "\n": "\\n", "\r": "\\r"}
    if ch in named:
        return named[ch]
    code = ord(ch)
    if code <= 0xFF:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"
