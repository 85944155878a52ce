"""Helpers shared by several test modules (import as ``from helpers import ...``)."""

from __future__ import annotations

import http.client
import io
import json
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import imagecodecs
import numpy as np
import OpenEXR
import pytest
import texture2ddecoder
from PIL import Image

from iblkit.batch import ray_exec
from iblkit.batch.spec import BatchItem
from iblkit.batch.work import Task
from iblkit.formats import VkFormat
from iblkit.ibl.bake import BakeRecipe
from iblkit.io.ktx2 import Ktx2Texture, describe, read_ktx2
from reference import specular_ref as ref
from reference.ktx2_ref import ref_level_size
from testenv import SHARED_DATA, in_ci

#: Text with terminal controls, an OSC title, a C1 CSI, a bidi override and a NUL.
HOSTILE = "\x1b[2J\x1b]0;pwned\x07\r\x9b31m\u202etxt.exe\x00"


# --- images on disk ----------------------------------------------------------------------------


def write_exr(path: str | Path, rgb: np.ndarray) -> str:
    """An (H, W, 3) float32 scanline EXR (ZIP) at ``path``; returns the path as a string."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}).write(str(path))
    return str(path)


def write_png(path: Path, pixels: np.ndarray) -> Path:
    if pixels.dtype == np.uint16:
        path.write_bytes(imagecodecs.png_encode(pixels))
    else:
        Image.fromarray(pixels).save(path)
    return path


def pattern(h: int, w: int, channels: int = 3, seed: int = 0) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    rng = np.random.default_rng(seed)
    chans = [128 + 90 * np.sin(x / 5 + 6 * p) * np.cos(y / 7 + 3 * p) for p in rng.random(channels)]
    return np.clip(np.round(np.stack(chans, axis=2)), 0, 255).astype(np.uint8)


def noise_png(path: Path, size: int = 16, seed: int = 0) -> Path:
    """A size² RGB PNG of uniform noise."""
    rng = np.random.default_rng(seed)
    Image.fromarray((rng.random((size, size, 3)) * 255).astype(np.uint8)).save(path)
    return path


def gradient_png(path: Path, h: int = 24, w: int = 20, seed: int = 0) -> Path:
    """An h×w RGB PNG of ramps with a little noise."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([x * 9, y * 7, 255 - x * y % 256], -1) + rng.integers(0, 8, (h, w, 3))
    Image.fromarray(np.clip(img, 0, 255).astype(np.uint8)).save(path)
    return path


def png_bytes(value: int, size: int = 4) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((size, size, 3), value, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def t2d(data: bytes, w: int, h: int, kind: str) -> np.ndarray:
    """Decode one level with texture2ddecoder (BGRA out) and crop to the level size."""
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    fn = texture2ddecoder.decode_bc7 if kind == "bc7" else texture2ddecoder.decode_bc5
    out = np.frombuffer(fn(data, pw, ph), np.uint8).reshape(ph, pw, 4)[:h, :w]
    return out[..., [2, 1, 0, 3]]


# --- an independent tiny Radiance writer (bytes built here, never by iblkit) ----------------


def scanlines_for(img: np.ndarray, res: str) -> np.ndarray:
    """Reorder a top-down, left-right image (H, W, 4) into the scanlines ``res`` declares.

    Radiance coordinates: x grows to the right, y grows upwards; a '-' axis starts at its
    high end. Pixel (row r, column c) has x = c and y = H - 1 - r.
    """
    h = img.shape[0]
    a1, n1, a2, n2 = res.split()
    n1, n2 = int(n1), int(n2)
    out = np.zeros((n1, n2, 4), np.uint8)
    for s in range(n1):
        for i in range(n2):
            coord = {}
            coord[a1[1]] = n1 - 1 - s if a1[0] == "-" else s
            coord[a2[1]] = n2 - 1 - i if a2[0] == "-" else i
            out[s, i] = img[h - 1 - coord["Y"], coord["X"]]
    return out


def encode_rle_channel(values: bytes) -> bytes:
    """New-style per-channel runs: runs of >= 3 equal bytes, else literals (max 128)."""
    out = bytearray()
    i, n = 0, len(values)
    while i < n:
        j = i
        while j < n and values[j] == values[i] and j - i < 127:
            j += 1
        if j - i >= 3:
            out += bytes([128 + j - i, values[i]])
            i = j
            continue
        start = i
        while i < n and i - start < 128:
            if i + 2 < n and values[i] == values[i + 1] == values[i + 2]:
                break
            i += 1
        out += bytes([i - start]) + values[start:i]
    return bytes(out)


def encode_line(line: np.ndarray, mode: str) -> bytes:
    if mode == "flat":
        return line.tobytes()
    if mode == "rle":
        n = line.shape[0]
        head = bytes([2, 2, n >> 8, n & 0xFF])
        return head + b"".join(encode_rle_channel(line[:, c].tobytes()) for c in range(4))
    # old-style: a pixel 1,1,1,n repeats the previous pixel n times
    out = bytearray()
    i = 0
    while i < len(line):
        out += line[i].tobytes()
        j = i + 1
        while j < len(line) and (line[j] == line[i]).all() and j - i <= 255:
            j += 1
        if j - i > 1:
            out += bytes([1, 1, 1, j - i - 1])
        i = j
    return bytes(out)


def write_rgbe(path: Path, img: np.ndarray, res: str | None = None, mode: str = "rle") -> Path:
    h, w = img.shape[:2]
    res = res or f"-Y {h} +X {w}"
    lines = scanlines_for(img, res)
    body = b"".join(encode_line(ln, mode) for ln in lines)
    header = b"#?RADIANCE\n# test\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1.0\n\n" + res.encode()
    path.write_bytes(header + b"\n" + body)
    return path


def rgbe_pattern(h: int = 6, w: int = 13, seed: int = 1) -> np.ndarray:
    """Asymmetric RGBE pattern with runs (for RLE), black pixels and a range of exponents."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 4), np.uint8)
    img[..., :3] = rng.integers(0, 256, (h, w, 3))
    img[..., 0] |= 0x80  # normalised mantissas, as a real encoder writes
    img[..., 3] = rng.integers(100, 160, (h, w))
    img[1, 2:9] = img[1, 2]  # a long run
    img[3, :] = img[3, 0]  # a whole constant row
    img[4, 5] = 0  # black
    img[0, 0] = (10, 20, 30, 140)  # the marker corner
    return img


# --- BC6H references (imagecodecs, ispc-texcomp) ----------------------------------------------


def decode_ref(blob: bytes, w: int, h: int, layers: int = 1) -> np.ndarray:
    """(layers, h, w, 3) float64 decoded by imagecodecs (independent of iblkit)."""
    per = len(blob) // layers
    ph, pw = -(-h // 4) * 4, -(-w // 4) * 4  # imagecodecs decodes whole blocks
    return np.stack([imagecodecs.bcn_decode(blob[i * per:(i + 1) * per], 6, shape=(ph, pw, 3))
                     for i in range(layers)])[:, :h, :w].astype(np.float64)


def rmsle(a: np.ndarray, b: np.ndarray) -> float:
    d = np.log1p(np.maximum(a, 0)) - np.log1p(np.maximum(b, 0))
    return float(np.sqrt(np.mean(d * d)))


def ispc_encode(layers: np.ndarray, profile: str = "basic") -> bytes:
    """ispc-texcomp BC6H blocks of (layers, h, w, 3|4) half data, layers back to back."""
    import ispc_texcomp

    settings = ispc_texcomp.BC6HEncSettings.from_profile(profile)
    out = []
    for layer in layers:
        h, w = layer.shape[:2]
        rgba = np.ones((h, w, 4), np.float16)
        rgba[..., :3] = layer[..., :3]
        raw = rgba.tobytes()  # must outlive the surface, which only borrows it
        out.append(ispc_texcomp.compress_blocks_bc6h(
            ispc_texcomp.RGBASurface(raw, w, h, w * 8), settings))
    return b"".join(out)


# --- environments and bake recipes ------------------------------------------------------------


def smooth_env(d: np.ndarray) -> np.ndarray:
    """Two soft coloured lobes, a bright small spot and a dim floor."""
    out = np.full((*d.shape[:-1], 3), 0.05)
    for mu, k, col in [((0.3, 0.8, 0.5), 8.0, (1.0, 0.6, 0.3)),
                       ((-0.7, 0.1, -0.7), 3.0, (0.2, 0.5, 1.0))]:
        mu = np.array(mu) / np.linalg.norm(mu)
        out += np.exp(k * (d @ mu - 1))[..., None] * np.array(col)
    spot = np.array([0.6, 0.2, -0.77]) / np.linalg.norm([0.6, 0.2, -0.77])
    return out + 20 * np.exp(300 * (d @ spot - 1))[..., None]


def cube_from_equirect(ctx, env: np.ndarray, face: int):
    return ref.upload_cube(ctx, ref.box_mips(ref.equirect_bilinear(env, ref.cube_face_dirs(face))))


SMALL = BakeRecipe(face_size=16, irradiance_size=8, prefilter_size=16, prefilter_mips=5,
                   samples=64, lut_size=16, compress=False)


# --- ORM packing inputs --------------------------------------------------------------------------


def orm_maps(tmp_path: Path, h: int = 24, w: int = 32) -> dict[str, Path]:
    """rock_ao/roughness/metallic PNGs (one grey channel each) in ``tmp_path``."""
    grey = {k: np.ascontiguousarray(pattern(h, w, 1, seed=s)[..., 0])
            for k, s in (("ao", 1), ("roughness", 2), ("metallic", 3))}
    return {k: write_png(tmp_path / f"rock_{k}.png", v) for k, v in grey.items()}


def gltf_with_separate_maps(tmp_path: Path) -> Path:
    write_png(tmp_path / "base.png", pattern(16, 16))
    write_png(tmp_path / "occ.png", pattern(16, 16, 1)[..., 0].copy())
    write_png(tmp_path / "mr.png", pattern(16, 16, 3, seed=8))
    doc = {
        "asset": {"version": "2.0"},
        "images": [{"uri": "base.png"}, {"uri": "occ.png"}, {"uri": "mr.png"}],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}],
        "materials": [{
            "name": "Rock Mat",
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                     "metallicRoughnessTexture": {"index": 2}},
            "occlusionTexture": {"index": 1},
        }],
    }
    path = tmp_path / "model.gltf"
    path.write_text(json.dumps(doc))
    return path


# --- KTX2 and bake folders -----------------------------------------------------------------------


def make_texture(vk, w, h, faces=1, levels=1, seed=0, kv=None) -> Ktx2Texture:
    rng = np.random.default_rng(seed)
    data = [
        rng.integers(0, 256, faces * ref_level_size(vk, w, h, i), dtype=np.uint8).tobytes()
        for i in range(levels)
    ]
    return Ktx2Texture(vk, w, h, faces, data, dict(kv or {}))


def bake_folder(env, tmp_path: Path) -> Path:
    """A folder shaped like bake_environment(output_dir=...) output, over the test products
    (``env`` as tests/reference/shading_ref.py's ``write_products`` returns it)."""
    paths, src, _ = env
    folder = tmp_path / "bake"
    folder.mkdir()
    products = {}
    for name, p in paths.items():
        (folder / p.name).write_bytes(p.read_bytes())
        products[name] = {"file": p.name}
    (folder / "manifest.json").write_text(json.dumps({
        "fallback": False, "source": {"path": str(src)}, "products": products,
        "recipe": {"lut_geometry": "smith-schlick"}}))
    return folder


# --- Khronos' ktx tool (KTX-Software 4.4.2) --------------------------------------------------

# in the shared folder the tests' rule finds (tests/testenv.py), like the shared data
KTX_TOOL = SHARED_DATA.parent / "tools" / "ktx-4.4.2" / "bin" / "ktx"
needs_ktx = pytest.mark.skipif(not KTX_TOOL.is_file(), reason=f"ktx tool absent: {KTX_TOOL}")

SCHEMES = {0: "KTX_SS_NONE", 2: "KTX_SS_ZSTD"}


def ktx(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(KTX_TOOL), *map(str, args)], capture_output=True, text=True, timeout=60, check=False
    )


# The one finding allowed: warning 7010 names every key outside the KTX* set, and iblkit's
# products carry their quality and recipe under "iblkit." keys on purpose (the spec allows
# custom keys; the warning is informational).
CUSTOM_KEY_WARNING = 7010


def validate(path: Path) -> None:
    """``ktx validate``: valid, no errors, and no warning but 7010 for iblkit.* keys; and
    Khronos' libktx loads the file to the same header, levels and key/values as ours
    (:func:`assert_libktx_agrees`; without pyktx only that part is left out, and the
    libktx tests of tests/test_ktx_validate.py say so by skipping; on CI it fails)."""
    if has_pyktx() or in_ci():
        assert_libktx_agrees(path)
    res = ktx("validate", "--format", "json", path)
    report = json.loads(res.stdout) if res.stdout.strip() else {}
    assert res.returncode == 0 and report.get("valid") is True, (res.stdout, res.stderr)
    for msg in report["messages"]:
        allowed = msg["id"] == CUSTOM_KEY_WARNING and 'key "iblkit.' in msg["details"]
        assert allowed, msg


def ktx_info(path: Path) -> dict:
    res = ktx("info", "--format", "json", path)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def assert_info_agrees(path: Path) -> None:
    """``iblkit info`` (describe) against ``ktx info``: format, faces, levels, placement, kvd."""
    ours = describe(read_ktx2(path))
    theirs = ktx_info(path)
    head = theirs["header"]
    vk_name = VkFormat(ours["vkFormat"]).name
    assert head["vkFormat"] == f"VK_FORMAT_{vk_name}"
    assert (head["pixelWidth"], head["pixelHeight"]) == (ours["width"], ours["height"])
    assert head["faceCount"] == ours["faces"]
    assert head["levelCount"] == ours["levelCount"] == len(theirs["index"]["levels"])
    scheme = {"none": 0, "zstd": 2}[ours["supercompression"]]
    assert head["supercompressionScheme"] == SCHEMES[scheme]
    for mine, other in zip(ours["levels"], theirs["index"]["levels"], strict=True):
        assert other["byteOffset"] == mine["offset"]
        assert other["byteLength"] == mine["length"]
        assert other["uncompressedByteLength"] == mine["bytes"]
    # ktx info shows custom keys as their raw bytes, the NUL iblkit writes after values included
    kvd = {
        k: bytes(v).removesuffix(b"\0").decode() if isinstance(v, list) else v
        for k, v in theirs["keyValueData"].items()
    }
    assert kvd == ours["keyValues"]
    raw_values = [bytes(v) for v in theirs["keyValueData"].values() if isinstance(v, list)]
    assert all(v.endswith(b"\0") for v in raw_values)
    dfd = theirs["dataFormatDescriptor"]["blocks"][0]
    assert dfd["transferFunction"].endswith(ours["dfd"]["transfer"].upper())
    assert dfd["bytesPlane"][0] == ours["dfd"]["bytesPlane0"]


# --- Khronos' libktx through pyktx (a real loader, without the ktx binary) -------------------

def has_pyktx() -> bool:
    import importlib.util

    return importlib.util.find_spec("pyktx") is not None


def _pyktx() -> Any:
    """The pyktx module; skip without it, but fail where CI is set (scripts/setup.sh builds it
    against the shared ktx tool's libktx, which CI has)."""
    try:
        import pyktx
    except ImportError as exc:
        why = (f"pyktx (Khronos' libktx binding) is not installed: {exc}; scripts/setup.sh "
               "builds it where the shared folder has tools/ktx-4.4.2/lib/libktx.so.4")
        if in_ci():
            pytest.fail(f"{why} (CI is set, where it is required)")
        pytest.skip(why)
    return pyktx


def assert_libktx_agrees(path: Path) -> None:
    """libktx (``ktxTexture2_CreateFromNamedFile``, then its image data, zstd inflated by
    libktx) reads ``path`` to the same format, size, faces, levels, supercompression,
    key/values and level bytes, face by face, as iblkit's reader."""
    pyktx = _pyktx()
    ours = read_ktx2(path)
    flags = pyktx.KtxTextureCreateFlagBits
    head = pyktx.KtxTexture2.create_from_named_file(str(path), flags.NO_FLAGS)
    # the header as libktx reads it (loading the data inflates zstd and clears the scheme)
    assert int(head.supercompression_scheme) == ours.supercompression
    tex = pyktx.KtxTexture2.create_from_named_file(str(path), flags.LOAD_IMAGE_DATA_BIT)
    assert int(tex.vk_format) == ours.vk_format
    assert (tex.base_width, tex.base_height, tex.base_depth) == (ours.width, ours.height, 1)
    assert tex.num_dimensions == 2 and not tex.is_array
    assert (tex.num_faces, tex.is_cubemap) == (ours.face_count, ours.is_cubemap)
    assert tex.num_levels == ours.level_count
    data = tex.data()
    for level, blob in enumerate(ours.levels):
        size = tex.image_size(level)
        assert size * ours.face_count == len(blob), (path, level)
        for face in range(ours.face_count):
            at = tex.image_offset(level, 0, face)
            assert data[at : at + size] == blob[face * size : (face + 1) * size], (level, face)
    theirs = {k: bytes(v).removesuffix(b"\0") for k, v in tex.kv_data.copy().items()}
    assert theirs == ours.key_values


# --- a stand-in for Ray (the executor's fault tests) ---------------------------------------

HEAD = "a" * 56
GPU_NODE = "b" * 56


class NodeDiedError(Exception):
    pass


class ActorDiedError(Exception):
    pass


def _node(node_id: str, address: str, alive: bool = True, **res: float) -> dict:
    return {"NodeID": node_id, "NodeManagerAddress": address, "Alive": alive,
            "Resources": res}


class Ref:
    def __init__(self, outcome: Any) -> None:
        self.outcome = outcome  # None: still running; an exception: what get raises


class StandInRay:
    """Each submitted item's outcome comes from ``script(kind, name, attempt)``; ``on_wait``
    runs before each ``wait`` that finds nothing ready (a node dies there)."""

    exceptions = SimpleNamespace(NodeDiedError=NodeDiedError)

    def __init__(self, nodes: list[dict], script, on_wait=None) -> None:
        self._nodes, self.script, self.on_wait = nodes, script, on_wait
        self.attempts: dict[str, int] = {}
        self.killed: list[Any] = []
        self.cancelled: list[Ref] = []
        self.actors = 0

    def nodes(self) -> list[dict]:
        return [dict(n) for n in self._nodes]

    def cluster_resources(self) -> dict[str, float]:
        total: dict[str, float] = {}
        for n in self._nodes:
            for k, v in n["Resources"].items():
                total[k] = total.get(k, 0.0) + v
        return total

    def _run(self, kind: str, task: Task) -> Ref:
        name = task.item.name
        self.attempts[name] = self.attempts.get(name, 0) + 1
        return Ref(self.script(kind, name, self.attempts[name]))

    def _chunk(self, tasks: list[Task]) -> Ref:
        """A chunk's call: the first item outcome that is an error or still running is the
        whole call's (one actor runs them all), else every item's result."""
        outcomes = [self._run("chunk", t).outcome for t in tasks]
        for out in outcomes:
            if out is None or isinstance(out, Exception):
                return Ref(out)
        return Ref({"results": outcomes, "gpu_submissions": 1})

    def remote(self, **_options: Any):
        def wrap(target):
            if isinstance(target, type):  # the GPU actor class
                def make() -> Any:
                    self.actors += 1
                    return SimpleNamespace(
                        run=SimpleNamespace(remote=lambda task, refs: self._run("env", task)),
                        textures=SimpleNamespace(remote=lambda tasks, refs: self._chunk(tasks)))
                return SimpleNamespace(remote=make)
            return SimpleNamespace(remote=lambda task, refs: self._run("texture", task))
        return wrap

    def wait(self, refs: list[Ref], num_returns: int, timeout: float):
        ready = [r for r in refs if r.outcome is not None][:num_returns]
        if not ready:
            if self.on_wait is not None:
                self.on_wait(self)
            time.sleep(0.001)
        return ready, [r for r in refs if r not in ready]

    def get(self, ref: Ref, timeout: float | None = None) -> dict:
        if isinstance(ref.outcome, Exception):
            raise ref.outcome
        return ref.outcome

    def kill(self, actor: Any, no_restart: bool) -> None:
        self.killed.append(actor)

    def cancel(self, ref: Ref, force: bool) -> None:
        self.cancelled.append(ref)


def _ok(name: str) -> dict:
    return {"record": {"name": name, "error": None, "outputs": [name]}, "files": None}


def _tasks(tmp_path: Path, *kinds_names: tuple[str, str], encoder: str = "cpu"
           ) -> list[Task]:
    (tmp_path / ".m").write_bytes(b"")
    return [Task(BatchItem(kind, tmp_path / f"{name}.x", name, f"{name}.x"), str(tmp_path),
                 ".m", ".s", texture_options={"encoder": encoder, "preset": "fast"})
            for kind, name in kinds_names]


def _run(ray: StandInRay, tasks: list[Task], retries: int, item_timeout: float = 5.0,
         actors: int | None = None) -> dict[str, dict]:
    records: dict[str, dict] = {}
    run = ray_exec._Run(ray, tasks, lambda i, r: records.__setitem__(tasks[i].item.name, r),
                        actors, None, retries, item_timeout, True)  # 5 s: for a broken watch
    run.loop()
    assert len(records) == len(tasks)
    return records


# --- hostile inputs: fuzz limits and tiny files declaring huge images --------------------------

#: Per-case limits of the seeded fuzz tests (test_fuzz_readers, test_fuzz_inputs): seconds,
#: the child's peak RSS in MB, and the IBLKIT_MAX_IMAGE_BYTES it runs under.
CASE_SECONDS = 2.0
PEAK_MB = 256
LIMIT = "64M"


def png_header(path: Path, width: int, height: int, mode: int = 2) -> Path:
    """A PNG of a few dozen bytes whose IHDR declares ``width`` x ``height`` (8-bit RGB)."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (struct.pack(">I", len(body)) + kind + body
                + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, mode, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                     + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b""))
    return path


# --- the viewer's HTTP server ---------------------------------------------------------------

def http_get(port: int, target: str, *, method: str = "GET", headers: dict | None = None
        ) -> tuple[int, bytes, dict]:
    """One request to 127.0.0.1:``port`` as given (status, body, headers); the viewer tests."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.putrequest(method, target, skip_accept_encoding=True,
                        skip_host="Host" in (headers or {}))
        for k, v in (headers or {}).items():
            conn.putheader(k, v)
        conn.endheaders()
        r = conn.getresponse()
        return r.status, r.read(), dict(r.getheaders())
    finally:
        conn.close()
