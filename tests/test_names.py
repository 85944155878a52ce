"""Output names from untrusted assets stay inside the output folder (issue 19, item 1)."""

from __future__ import annotations

import base64
import json
import sys
from pathlib import Path

import pytest

from helpers import noise_png, png_bytes
from iblkit.cache import Cache
from iblkit.errors import UsageError
from iblkit.names import MAX_STEM_BYTES, safe_stem
from iblkit.texture.batch import TextureItem, _check_clashes, _output_names, process_path
from iblkit.texture.process import Role

RESERVED = ["CON", "con", "NUL", "nul.txt", "PRN", "AUX", "COM1", "com9", "LPT1", "LPT9.png",
            "CLOCK$"]


def _attacks(tmp_path: Path) -> list[str]:
    """Hostile names; absolute ones point into ``tmp_path`` so that even a regression of the
    fix cannot write anywhere else (the output folder is 5 levels below ``tmp_path``)."""
    outside = tmp_path / "abs" / "newdir" / "escaped"
    return [
        "../../../../escaped", "../escaped", "..", ".", "...", "", f"{tmp_path / 'abs'}/",
        "a/../../escaped", str(outside), f"{tmp_path / 'abs'}\x00x", "nul\x00byte",
        "ctl\x1b[31mred\x07", "tab\there\n",
        "C:\\Windows\\escaped", "C:escaped", "\\\\server\\share\\escaped", "\\\\?\\C:\\escaped",
        "..\\..\\escaped", "trailing. . .", " spaced ", "bidi\u202egnp.exe", "x" * 10_000,
        "é" * 10_000, "a<b>c:d\"e|f?g*h", *RESERVED,
    ]


def _is_plain_stem(stem: str) -> bool:
    return (
        bool(stem) and stem not in (".", "..") and "/" not in stem and "\\" not in stem
        and all(ch.isprintable() for ch in stem) and not any(c in stem for c in '<>:"|?*')
        and stem == stem.strip(" .") and len(stem.encode()) <= MAX_STEM_BYTES
    )


def test_safe_stem_properties(tmp_path: Path) -> None:
    for name in [*_attacks(tmp_path), "/", "/etc/passwd", "../../../../../../etc/passwd"]:
        stem = safe_stem(name)
        assert _is_plain_stem(stem), (name[:40], stem)
        assert stem.split(".")[0].upper() not in {r.split(".")[0] for r in RESERVED}
        out = tmp_path / "out"
        assert (out / f"{stem}.ktx2").resolve().parent == out.resolve()


def test_safe_stem_keeps_ordinary_names() -> None:
    for name in ("albedo", "rock_basecolor", "my normal", "Café-2", "tex.v2", "CONSOLE", "COM10"):
        assert safe_stem(name) == name
    assert safe_stem("textures/albedo") == "albedo" and safe_stem("a\\b\\c") == "c"
    assert safe_stem("../../x") == "x" and safe_stem("CON") == "_CON"
    assert safe_stem("..", fallback="img3") == "img3"


def test_long_names_stay_distinct() -> None:
    a, b = "x" * 9_999 + "a", "x" * 9_999 + "b"
    sa, sb = safe_stem(a), safe_stem(b)
    assert sa != sb and len(sa) <= MAX_STEM_BYTES and sa.startswith("x" * 100)
    assert safe_stem(a) == sa  # deterministic
    multi = safe_stem("é" * 10_000)
    assert len(multi.encode()) <= MAX_STEM_BYTES and multi.startswith("é")


def test_output_names_clash_ignoring_case_is_refused() -> None:
    items = [TextureItem(Path(f"/in/{n}.png"), Role.COLOR, n) for n in ("a/x", "X", "y")]
    names = _output_names(items)
    assert names == ["x", "X", "y"]  # folders dropped; the case is kept
    # different content under one name (ignoring case) must never overwrite each other
    with pytest.raises(UsageError, match="would both be written"):
        _check_clashes(items, names, ["h1", "h2", "h3"])
    _check_clashes(items, names, ["h1", "h1", "h3"])  # the same image twice is fine


def test_gltf_names_never_write_outside(tmp_path: Path) -> None:
    work = tmp_path / "a" / "b" / "c" / "work"
    work.mkdir(parents=True)
    attacks = _attacks(tmp_path)
    data = "data:image/png;base64," + base64.b64encode(png_bytes(77, 4)).decode()
    doc = {
        "asset": {"version": "2.0"},
        "images": [{"uri": data, "name": n} for n in attacks],
        "textures": [{"source": j} for j in range(len(attacks))],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": j}}}
                      for j in range(len(attacks))],
    }
    asset = work / "evil.gltf"
    asset.write_text(json.dumps(doc))
    before = {p for p in tmp_path.rglob("*")}
    out = work / "out"
    results, _ = process_path(asset, output_dir=out, cache=Cache(tmp_path / "cache"), jobs=1)
    assert len(results) == len(attacks)
    outputs = {r.output for r in results}
    # one image under many hostile names: one file per distinct safe name, never outside
    # (names that reduce alike share the one file; none is lost to a clash)
    assert 20 < len(outputs) <= len(attacks)
    new = {p for p in tmp_path.rglob("*")} - before
    stray = [p for p in new if out not in p.parents and p != out
             and (tmp_path / "cache") not in p.parents and p != tmp_path / "cache"]
    assert stray == []
    assert all(p.parent == out and p.suffix == ".ktx2" for p in outputs)
    assert not (tmp_path / "abs").exists() and not (tmp_path / "a" / "escaped.ktx2").exists()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX file names")
def test_folder_file_names_are_sanitised(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    (src / "evil\x1b[2J_albedo.png").write_bytes(png_bytes(5, 4))
    (src / "CON_albedo.png").write_bytes(png_bytes(6, 4))
    out = tmp_path / "out"
    results, _ = process_path(src, output_dir=out, cache=Cache(tmp_path / "c"), jobs=1)
    assert sorted(p.name for p in out.iterdir()) == ["CON_albedo.ktx2", "evil_[2J_albedo.ktx2"]
    assert len(results) == 2


def test_same_output_name_from_two_sources_is_refused_before_work(tmp_path):
    from iblkit.errors import UsageError
    from iblkit.texture.batch import TextureItem, process_textures

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    one = noise_png(tmp_path / "a" / "t.png", seed=1)
    two = noise_png(tmp_path / "b" / "t.png", seed=2)
    out = tmp_path / "out"
    with pytest.raises(UsageError, match=r"t\.ktx2.*both be written"):
        process_textures([TextureItem(one, "color"), TextureItem(two, "color")],
                         output_dir=out)
    assert not out.exists()
    # the same file twice is no clash: one output
    res = process_textures([TextureItem(one, "color"), TextureItem(one, "color")],
                           output_dir=out)
    assert res[0].output == res[1].output == out / "t.ktx2"
