"""Diffuse irradiance of a source cube, stored as E/pi, without any firefly clamp.

Source mip 0 is first reduced to 6*m*m clusters (m = min(face size, ``cluster_size``)), each
holding its exact energy sum(L * solid angle) and the luminance-weighted mean direction of its
texels. Every output texel then sums E_k * max(0, n . w_k) over all clusters exactly (no
sampling noise), so suns keep their full energy and their position to well under a texel.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.errors import UsageError
from iblkit.gpu.bindings import bind, uniform
from iblkit.gpu.kernels import begin, record_pass, submit_if_owned
from iblkit.gpu.resources import STORAGE, empty_buffer
from iblkit.gpu.textures import create_cube, storage_view

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

#: The kernels this stage dispatches (recipe digests and warm-up lists come from these).
SHADERS = ("irradiance_clusters", "irradiance")
#: ``Params`` of shaders/irradiance_clusters.wgsl and shaders/irradiance.wgsl.
CLUSTER_PARAMS = np.dtype([("m", "<u4"), ("ratio", "<u4"), ("pad0", "<u4"), ("pad1", "<u4")])
SUM_PARAMS = np.dtype([("size", "<u4"), ("count", "<u4"), ("pad0", "<u4"), ("pad1", "<u4")])

#: Cluster face size: 6 * 64^2 clusters summed per output texel. At 32 the grazing sun of
#: blender_sunrise reached 3.8 % max error (2.6 % at 64), for a quarter of the time.
CLUSTER_SIZE = 64
#: Upper bound: lavapipe returned wrong sums for loops of more than 65,536 clusters (m > 104).
MAX_CLUSTER_SIZE = 64

_WG = 8


def irradiance(
    ctx: GpuContext,
    cube_texture: Any,
    *,
    size: int = 32,
    cluster_size: int = CLUSTER_SIZE,
    command_encoder: Any = None,
    timer: Any = None,
) -> Any:
    """A new rgba16float 6-layer size x size texture of E/pi from mip 0 of ``cube_texture``."""
    if not 1 <= cluster_size <= MAX_CLUSTER_SIZE or cluster_size & (cluster_size - 1):
        raise UsageError("cluster size", f"{cluster_size} is not a power of two in 1..64")
    face = cube_texture.width
    m = min(face, cluster_size)
    ratio = face // m
    count = 6 * m * m
    clusters = empty_buffer(ctx, count * 32, STORAGE)
    out = create_cube(ctx, size, label="irradiance")
    reduce_pipe = ctx.pipeline("irradiance_clusters")
    reduce_group = bind(
        ctx, reduce_pipe, "irradiance_clusters",
        params=uniform(ctx, "irradiance_clusters", "params", CLUSTER_PARAMS, m=m, ratio=ratio,
                       pad0=0, pad1=0),
        src=storage_view(cube_texture, 0), clusters=clusters)
    sum_pipe = ctx.pipeline("irradiance")
    sum_group = bind(
        ctx, sum_pipe, "irradiance",
        params=uniform(ctx, "irradiance", "params", SUM_PARAMS, size=size, count=count,
                       pad0=0, pad1=0),
        clusters=clusters, dst=storage_view(out, 0))
    command_encoder, owned = begin(ctx, command_encoder)
    # the sum kernel does 2x2 output texels per invocation
    for name, pipe, group, n in (
        ("irradiance_clusters", reduce_pipe, reduce_group, m),
        ("irradiance", sum_pipe, sum_group, -(-size // 2)),
    ):
        groups = -(-n // _WG)
        record_pass(command_encoder, pipe, group, (groups, groups, 6), timer=timer, name=name)
    submit_if_owned(ctx, command_encoder, owned, timer)
    return out


def pack_irradiance(level: np.ndarray) -> bytes:
    """Pack a (6, s, s, 3 or 4) irradiance read-back as B10G11R11_UFLOAT texels (alpha dropped)."""
    from iblkit.formats import pack_b10g11r11

    rgb = np.asarray(level, dtype=np.float32)[..., :3]
    return np.ascontiguousarray(pack_b10g11r11(rgb), dtype="<u4").tobytes()
