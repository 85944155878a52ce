"""Split-sum preview renders: the skybox and a grid of spheres, through a WGSL compute ray caster.

The scene (camera, sphere grid, materials) is :class:`Scene`; ``preview.wgsl`` shades each
sphere pixel with the baked products exactly as a forward renderer would (docs/runtime.md).
Products are addressed through the EnvironmentLighting's resource registry by slot index.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iblkit.atomic import atomic_write_bytes
from iblkit.errors import UsageError
from iblkit.gpu.bindings import bind, check_uniform, pack
from iblkit.gpu.kernels import record_pass, shader_source
from iblkit.gpu.resources import (
    COPY_SRC,
    STORAGE,
    UNIFORM,
    buffer_from,
    empty_buffer,
    read_buffer,
)

_WG = 8
#: ``Scene`` of shaders/preview_scene.wgsl (96 bytes).
SCENE = np.dtype(
    [(n, "<u4") for n in ("width", "height", "columns", "spp")]
    + [(n, "<f4") for n in ("cam_z", "tan_half_y", "radius", "spacing", "row_gap", "yaw_sin",
                            "yaw_cos", "mip_count", "albedo", "dielectric_f0")]
    + [("seed", "<u4"), ("first_sample", "<u4"), ("metal_f0", "<f4", (4,)),
       ("slots", "<u4", (4,))])


@dataclass(frozen=True)
class Scene:
    """The preview scene; see preview_scene.wgsl for the geometry it describes."""

    columns: int = 6
    radius: float = 0.42
    spacing: float = 1.0
    row_gap: float = 1.0
    fov_y_deg: float = 30.0
    albedo: float = 0.8
    dielectric_f0: float = 0.04
    metal_f0: tuple[float, float, float] = (1.0, 0.78, 0.34)  # gold-ish

    def roughness(self, column: int) -> float:
        return column / max(self.columns - 1, 1)

    def camera_z(self, width: int, height: int) -> float:
        """Camera distance that frames the whole grid (with a margin) at this aspect."""
        t = math.tan(math.radians(self.fov_y_deg) / 2)
        half_w = ((self.columns - 1) / 2 * self.spacing + self.radius) * 1.08
        half_h = (self.row_gap / 2 + self.radius) * 1.08
        return max(half_w / (width / height * t), half_h / t) + self.radius

    def sphere_label(self, sphere_id: int) -> str:
        row, col = divmod(sphere_id, self.columns)
        return f"{'dielectric' if row == 0 else 'metal'} r={self.roughness(col):.2f}"

    def pack(self, width: int, height: int, *, yaw_deg: float = 0.0, mip_count: int = 1,
             slots: tuple[int, int, int, int] = (0, 0, 0, 0), spp: int = 0,
             first_sample: int = 0, seed: int = 0) -> bytes:
        """The ``Scene`` uniform of preview_scene.wgsl (96 bytes)."""
        if self.columns < 2:
            raise UsageError("preview scene", "needs at least 2 roughness columns")
        yaw = math.radians(yaw_deg)
        check_uniform(SCENE, "preview", "scene")
        return pack(SCENE, width=width, height=height, columns=self.columns, spp=spp,
                    cam_z=self.camera_z(width, height),
                    tan_half_y=math.tan(math.radians(self.fov_y_deg) / 2), radius=self.radius,
                    spacing=self.spacing, row_gap=self.row_gap, yaw_sin=math.sin(yaw),
                    yaw_cos=math.cos(yaw), mip_count=float(mip_count), albedo=self.albedo,
                    dielectric_f0=self.dielectric_f0, seed=seed, first_sample=first_sample,
                    metal_f0=(*self.metal_f0, 1.0), slots=slots)


def _check_size(width: int, height: int) -> None:
    if not (1 <= width <= 8192 and 1 <= height <= 8192):
        raise UsageError(f"{width}x{height}", "preview size must be 1..8192 on each side")


def render_split_sum(lighting: Any, width: int = 480, height: int = 240, *,
                     scene: Scene | None = None, yaw_deg: float = 0.0) -> np.ndarray:
    """(height, width, 4) float32: linear RGB and, in alpha, sphere id + 1 (0: skybox)."""
    _check_size(width, height)
    scene = scene or Scene()
    ctx = lighting.ctx
    idx = lighting.indices
    code = lighting.registry.wgsl(group=1) + shader_source("preview")
    # a multiscatter LUT stores (B, A + B): the kernel takes F0 A + B as mix(x, y, F0)
    dfg = lighting.manifest.get("recipe", {}).get("lut_layout") == "multiscatter"
    pipeline = ctx.pipeline("preview", code=code, **({"LUT_DFG": 1.0} if dfg else {}))
    uniform = buffer_from(ctx, scene.pack(
        width, height, yaw_deg=yaw_deg, mip_count=lighting.prefiltered_mip_count,
        slots=(idx["skybox"], idx["irradiance"], idx["prefiltered"], idx["brdf_lut"])), UNIFORM)
    out = empty_buffer(ctx, width * height * 16, STORAGE | COPY_SRC)
    group0 = bind(ctx, pipeline, "preview", scene=uniform, ibl_sampler=lighting.sampler,
                  out_rgba=out)
    group1 = lighting.registry.bind_group(pipeline.get_bind_group_layout(1))
    command_encoder = ctx.device.create_command_encoder(label="preview")
    record_pass(command_encoder, pipeline, (group0, group1),
                (-(-width // _WG), -(-height // _WG), 1))
    ctx.queue.submit([command_encoder.finish()])
    raw = read_buffer(ctx, out, width * height * 16)
    return np.frombuffer(raw, np.float32).reshape(height, width, 4).copy()


def png_bytes(rgb8: np.ndarray) -> bytes:
    from PIL import Image

    bio = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb8[..., :3])).save(bio, format="PNG")
    return bio.getvalue()


def write_png(path: str | Path, rgb8: np.ndarray) -> Path:
    """Write (h, w, 3) uint8 as a PNG, atomically."""
    return atomic_write_bytes(path, png_bytes(rgb8))
