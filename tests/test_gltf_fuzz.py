"""Type-confused and fuzzed glTF/GLB JSON: one InputError line, never a traceback (items 6, 8).

The fuzz cases are seeded (reproducible); the default run is bounded to a few seconds, the
``slow`` one runs many more. Each case may only raise :class:`InputError` (``FormatError`` is
one) and must finish within :data:`CASE_LIMIT_S`.
"""

from __future__ import annotations

import base64
import copy
import io
import json
import random
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from iblkit.cli import main
from iblkit.errors import FormatError, InputError
from iblkit.texture.gltf import gltf_images

CASE_LIMIT_S = 2.0


def _png(value: int) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((4, 4, 3), value, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _glb(doc_bytes: bytes, binary: bytes) -> bytes:
    js = doc_bytes + b" " * (-len(doc_bytes) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _base(folder: Path) -> tuple[dict, bytes]:
    """A valid asset using every image kind: file URI, data URI, bufferView (GLB BIN)."""
    (folder / "albedo.png").write_bytes(_png(200))
    embedded = _png(30)
    data_uri = "data:image/png;base64," + base64.b64encode(_png(128)).decode()
    doc = {
        "asset": {"version": "2.0"},
        "images": [{"uri": "albedo.png", "name": "albedo"},
                   {"bufferView": 0, "mimeType": "image/png"}, {"uri": data_uri}],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2, "sampler": 0}],
        "samplers": [{}],
        "buffers": [{"byteLength": len(embedded)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(embedded)}],
        "materials": [{
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                     "metallicRoughnessTexture": {"index": 1}},
            "normalTexture": {"index": 2, "scale": 1.0},
            "occlusionTexture": {"index": 1, "strength": 0.5},
        }],
    }
    return doc, embedded


TYPE_CONFUSED = [
    {"images": [{"uri": 5}]},
    {"images": {"uri": "a.png"}},
    {"images": [5]},
    {"images": [{"bufferView": "0", "mimeType": "image/png"}]},
    {"images": [{"bufferView": -1, "mimeType": "image/png"}]},
    {"images": [{"bufferView": 0.0, "mimeType": "image/png"}]},
    {"images": [{"bufferView": True, "mimeType": "image/png"}]},
    {"images": [{"uri": "a.png", "name": ["x"]}]},
    {"images": [{"bufferView": 0, "mimeType": 7}]},
    {"textures": [{"source": "0"}]},
    {"textures": [{"source": None}]},
    {"materials": {"0": {}}},
    {"materials": [[]]},
    {"materials": [{"normalTexture": 0}]},
    {"materials": [{"normalTexture": {"index": "0"}}]},
    {"materials": [{"normalTexture": {}}]},
    {"materials": [{"normalTexture": {"index": 0, "scale": "big"}}]},
    {"materials": [{"pbrMetallicRoughness": []}]},
    {"materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 1.5}}}]},
    {"materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0,
                                                                  "texCoord": -2}}}]},
    {"buffers": [{"uri": 3, "byteLength": 4}]},
    {"buffers": [{"byteLength": "4"}]},
    {"buffers": [{}]},
    {"bufferViews": [{"buffer": 0}]},
    {"bufferViews": [{"buffer": "0", "byteLength": 4}]},
    {"bufferViews": [{"buffer": 0, "byteLength": 4, "byteOffset": -4}]},
]


@pytest.mark.parametrize("patch", TYPE_CONFUSED, ids=lambda p: json.dumps(p)[:60])
def test_type_confused_gltf_is_one_format_error(tmp_path, capsys, patch) -> None:
    doc, _ = _base(tmp_path)
    doc.update(patch)
    path = tmp_path / "bad.gltf"
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="invalid glTF"):
        gltf_images(path)
    assert main(["textures", str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"iblkit: error: {path}: invalid glTF"), err
    assert not (tmp_path / "out").exists()


NUL_URI = json.dumps({"images": [{"uri": "a\x00.png"}], "textures": [{"source": 0}],
                      "materials": [{"normalTexture": {"index": 0}}]}).encode()


@pytest.mark.parametrize("raw", [b"[" * 100_000, b'{"images": [{"bufferView": ' + b"9" * 5000
                                 + b"}]}", b"\xff\xfe{}", NUL_URI])
def test_pathological_json_is_a_format_error(tmp_path, raw) -> None:
    path = tmp_path / "x.gltf"
    path.write_bytes(raw)
    with pytest.raises(FormatError):
        gltf_images(path)


def test_huge_unused_number_is_harmless(tmp_path) -> None:
    path = tmp_path / "x.gltf"
    path.write_bytes(b'{"asset": {"minVersion": 1e999999}}')  # parses as inf, never read
    assert gltf_images(path) == ([], [])


# --- fuzzing ---------------------------------------------------------------------------------

_VALUES = [
    None, True, False, 0, -1, 1, 2, 2**31, 2**64, 10**40, -(10**40), 1.5, -0.0, 1e308,
    "", "x", "albedo.png", "../../../etc/passwd", "/etc/passwd", "data:", "data:image/png,",
    "data:image/png;base64,@@@", "data:image/png;base64,é", "%00.png", "a\x00b.png",
    "x" * 5000 + ".png", "image/png", "image/jpeg", [], [0], [{}], {}, {"index": 0},
    {"index": -1}, {"index": 10**20}, [[[[[]]]]],
]


def _slots(node: object, out: list) -> list:
    """Every (container, key) pair of a JSON tree."""
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((node, k))
            _slots(v, out)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((node, i))
            _slots(v, out)
    return out


def _mutate(rng: random.Random, doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    for _ in range(rng.randint(1, 4)):
        slots = _slots(doc, [])
        if not slots:
            break
        container, key = rng.choice(slots)
        op = rng.random()
        if op < 0.6:
            container[key] = copy.deepcopy(rng.choice(_VALUES))
        elif op < 0.75:
            del container[key]
        elif op < 0.9:
            container[key] = [container[key]] if rng.random() < 0.5 else {"v": container[key]}
        elif isinstance(container, list):
            container.append(copy.deepcopy(container[key]))
        else:
            container[rng.choice(["uri", "bufferView", "index", "source", "buffer"])] = \
                copy.deepcopy(rng.choice(_VALUES))
    return doc


def _raw_mutate(rng: random.Random, raw: bytes) -> bytes:
    b = bytearray(raw)
    op = rng.random()
    if op < 0.4 and b:
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(len(b))] = rng.randrange(256)
    elif op < 0.7:
        b = b[: rng.randrange(len(b) + 1)]
    else:
        at = rng.randrange(len(b) + 1)
        b[at:at] = rng.choice([b"9" * 5000, b"[" * 3000, b"\xff", b'"', b"{", b"}"])
    return bytes(b)


def _cases(seed: int, count: int, folder: Path):
    rng = random.Random(seed)
    doc, embedded = _base(folder)
    for n in range(count):
        mutated = json.dumps(_mutate(rng, doc)).encode()
        if rng.random() < 0.25:
            mutated = _raw_mutate(rng, mutated)
        if rng.random() < 0.5:
            blob = _glb(mutated, embedded)
            if rng.random() < 0.3:
                blob = _raw_mutate(rng, blob[:20]) + blob[20:]  # the headers
            yield n, "glb", blob
        else:
            yield n, "gltf", mutated


def _fuzz(tmp_path: Path, seed: int, count: int) -> dict[str, int]:
    outcomes = {"ok": 0, "error": 0}
    for n, ext, blob in _cases(seed, count, tmp_path):
        path = tmp_path / f"case.{ext}"
        path.write_bytes(blob)
        t0 = time.perf_counter()
        try:
            gltf_images(path)
            outcomes["ok"] += 1
        except InputError:
            outcomes["error"] += 1
        except Exception as exc:  # anything else escaping is the bug this test looks for
            pytest.fail(f"seed {seed} case {n} ({ext}): {type(exc).__name__}: {exc}"[:500])
        took = time.perf_counter() - t0
        assert took < CASE_LIMIT_S, f"seed {seed} case {n} took {took:.2f} s"
    return outcomes


def test_gltf_fuzz_quick(tmp_path) -> None:
    outcomes = _fuzz(tmp_path, seed=19, count=400)
    assert outcomes["ok"] > 0 and outcomes["error"] > 0  # the mutations reach both sides


@pytest.mark.slow
def test_gltf_fuzz_long(tmp_path) -> None:
    for seed in range(8):
        _fuzz(tmp_path, seed=1000 + seed, count=2500)
