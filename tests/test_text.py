"""File-derived text is escaped before it reaches the terminal (issue 19, item 7)."""

from __future__ import annotations

import numpy as np

from iblkit.cli import main
from iblkit.formats import VkFormat
from iblkit.io.ktx2 import Ktx2Texture, write_ktx2
from iblkit.text import printable

HOSTILE = "\x1b[2J\x1b]0;pwned\x07\r\x9b31m\u202etxt.exe\x00"


def test_printable_escapes_controls() -> None:
    out = printable(HOSTILE)
    assert out.isprintable()
    assert out == "\\x1b[2J\\x1b]0;pwned\\x07\\r\\x9b31m\\u202etxt.exe\\x00"
    assert printable("café normal.png \\ ok") == "café normal.png \\ ok"
    assert printable("a\tb\nc") == "a\\tb\\nc"
    assert printable(5) == "5"


def test_info_escapes_key_values(tmp_path, capsys) -> None:
    tex = Ktx2Texture(vk_format=int(VkFormat.R8G8B8A8_UNORM), width=1, height=1, face_count=1,
                      levels=[np.zeros(4, np.uint8).tobytes()],
                      key_values={"evil\x1b[2J": HOSTILE.encode()[:-1], "plain": b"value"})
    path = tmp_path / "evil.ktx2"
    write_ktx2(path, tex)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and "\x9b" not in out and "\u202e" not in out
    assert "evil\\x1b[2J" in out and "\\x1b]0;pwned\\x07" in out
    assert "plain" in out and "value" in out


def test_error_lines_are_escaped(tmp_path, capsys) -> None:
    missing = tmp_path / "no\x1b[31mfile\n.ktx2"
    assert main(["info", str(missing)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\x1b" not in err and "no\\x1b[31mfile\\n.ktx2" in err
