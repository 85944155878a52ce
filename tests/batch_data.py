"""Small libraries for the batch tests: tiny equirects and textures, and the bake recipe."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image

#: Bake options that keep a lavapipe bake under a second (CLI flags and the same recipe).
BAKE_FLAGS = ("--samples", "16", "--face-size", "16", "--prefilter-size", "16",
              "--prefilter-mips", "5")
TEXTURE_ROLES = ("basecolor", "normal", "roughness", "orm")


def recipe():
    from iblkit import BakeRecipe

    return BakeRecipe(face_size=16, prefilter_size=16, prefilter_mips=5, samples=16)


def make_library(folder: Path, envs: int, textures: int, size: int = 64) -> Path:
    """``envs`` 64×32 EXR equirects and ``textures`` PNGs (cycling through the roles)."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(17)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for i in range(envs):
        rgb = (rng.random((32, 64, 3)) * (1 + 3 * i)).astype(np.float32)
        OpenEXR.File(header, {"RGB": rgb}).write(str(folder / f"sky{i:02d}.exr"))
    for i in range(textures):
        px = (rng.random((size, size, 3)) * 255).astype(np.uint8)
        role = TEXTURE_ROLES[i % len(TEXTURE_ROLES)]
        Image.fromarray(px).save(folder / f"mat{i:02d}_{role}.png")
    return folder


def make_textures(folder: Path, sizes: tuple[int, ...]) -> Path:
    """One PNG per size (cycling through the roles): ``tex{i}_{role}.png``."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(23)
    for i, size in enumerate(sizes):
        px = (rng.random((size, size, 3)) * 255).astype(np.uint8)
        Image.fromarray(px).save(folder / f"tex{i}_{TEXTURE_ROLES[i % len(TEXTURE_ROLES)]}.png")
    return folder


def library_with_strays(folder: Path) -> Path:
    """Two equirects and four textures, plus a broken EXR and a file that is neither."""
    lib = make_library(folder, envs=2, textures=4)
    (lib / "broken.exr").write_bytes(b"not an image at all")
    (lib / "notes.md").write_text("skipped")
    return lib


def product_bytes(out: Path) -> dict[str, bytes]:
    """Every product of a batch output folder (manifests and the report hold timings)."""
    return {str(f.relative_to(out)): f.read_bytes() for f in sorted(out.rglob("*"))
            if f.is_file() and f.name not in ("manifest.json", "batch-report.json")}


def hold_until_queued(batcher, texels: int, deadline_s: float = 120.0) -> threading.Thread:
    """Hold ``batcher``'s submissions until ``texels`` are queued (or the deadline passes),
    so that every chain of the batch is in the queue when the first submission is cut."""
    held = threading.Event()

    def hold() -> None:
        with batcher.hold():
            held.set()
            end = time.monotonic() + deadline_s
            while batcher.queued_texels < texels and time.monotonic() < end:
                time.sleep(0.01)

    thread = threading.Thread(target=hold, daemon=True)
    thread.start()
    held.wait()
    return thread
