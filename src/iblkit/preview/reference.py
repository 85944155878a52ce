"""Monte Carlo ground truth of the preview scene, lit by the original equirect (WGSL compute).

``reference.wgsl`` estimates, for each sphere pixel, the outgoing radiance of Lambert diffuse
plus GGX specular (the LUT's Schlick F and Smith-Schlick G) under the nearest-texel equirect,
drawing per sample index one direction from the environment alias table, one from the GGX
visible normals and (dielectrics) one from the cosine lobe, combined with the balance
heuristic (docs/runtime.md). The error falls as 1/√samples.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.choices import LutGeometry
from iblkit.errors import UsageError
from iblkit.gpu.bindings import bind
from iblkit.gpu.kernels import record_pass
from iblkit.gpu.resources import (
    COPY_SRC,
    STORAGE,
    UNIFORM,
    buffer_from,
    empty_buffer,
    read_buffer,
)
from iblkit.gpu.textures import upload
from iblkit.preview.render import Scene, _check_size

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

#: LUT geometry names (BakeRecipe.lut_geometry) -> the shader's GEOMETRY constant.
GEOMETRIES = {"smith-schlick": 0, "height-correlated": 1}
#: Samples (per strategy) per dispatch: bounds the time of one GPU submission's work item.
CHUNK = 32


def upload_equirect(ctx: GpuContext, rgb: np.ndarray) -> Any:
    """An rgba32float 2-D texture of (H, W, 3) radiance, read with textureLoad (no filtering)."""
    rgb = np.asarray(rgb, np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise UsageError("equirect", f"expected (H, W, 3) radiance, got {rgb.shape}")
    h, w, _ = rgb.shape
    limit = ctx.limits.get("max-texture-dimension-2d", 8192)
    if max(w, h) > limit:
        raise UsageError(f"equirect {w}x{h}", f"exceeds the adapter's {limit} texture size")
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :3] = np.maximum(rgb, 0.0)
    return upload(ctx, rgba[None], "rgba32float", label="reference-equirect")


def render_reference(lighting: Any, equirect: np.ndarray, width: int = 480, height: int = 240,
                     *, samples: int = 256, scene: Scene | None = None, yaw_deg: float = 0.0,
                     seed: int = 0, geometry: LutGeometry | None = None) -> np.ndarray:
    """(height, width, 4) float32: mean radiance of each sphere pixel (0 on the background)
    and, in alpha, sphere id + 1. ``equirect`` must be the map the alias table was built from.
    ``geometry`` defaults to the bake's LUT geometry (manifest recipe), else smith-schlick.
    """
    _check_size(width, height)
    if samples < 1:
        raise UsageError(f"samples {samples}", "must be at least 1")
    if lighting.alias_buffer is None:
        raise UsageError("reference", "the environment has no alias table (fallback products)")
    scene = scene or Scene()
    ctx = lighting.ctx
    geometry = geometry or lighting.manifest.get("recipe", {}).get("lut_geometry",
                                                                    "smith-schlick")
    if geometry not in GEOMETRIES:
        raise UsageError(f"geometry {geometry!r}", f"expected one of {', '.join(GEOMETRIES)}")
    pipeline = ctx.pipeline("reference", GEOMETRY=GEOMETRIES[geometry])
    env = upload_equirect(ctx, equirect)
    out = empty_buffer(ctx, width * height * 16, STORAGE | COPY_SRC)
    command_encoder = ctx.device.create_command_encoder(label="reference")
    keep = []  # uniform buffers and bind groups live until the submission is done
    for first in range(0, samples, CHUNK):
        uniform = buffer_from(ctx, scene.pack(width, height, yaw_deg=yaw_deg,
                                              spp=min(CHUNK, samples - first),
                                              first_sample=first, seed=seed), UNIFORM)
        group = bind(ctx, pipeline, "reference", scene=uniform, accum=out,
                     env_map=env.create_view(), alias_table=lighting.alias_buffer)
        keep.append((uniform, group))
        record_pass(command_encoder, pipeline, group, (-(-width // 8), -(-height // 8), 1))
    ctx.queue.submit([command_encoder.finish()])
    raw = read_buffer(ctx, out, width * height * 16)
    env.destroy()
    img = np.frombuffer(raw, np.float32).reshape(height, width, 4).copy()
    img[..., :3] /= samples
    return img
