"""Sheen (Charlie) products for KHR_materials_sheen: the Charlie-prefiltered cube and LUT.

The cube follows the GGX prefilter's conventions (same sizes, mip m of M holds roughness
r = m / (M - 1), alpha = r^2, n = v = r), with the Charlie NDF of Estevez & Kulla 2017 (and
of KHR_materials_sheen and glTF-IBL-Sampler): D(h) = (2 + 1/alpha) sin(theta_h)^(1/alpha)
/ (2 pi). Texel n holds sum L(l) D(h) (n.l)+ / sum D(h) (n.l)+ over l, h = normalize(n + l),
as glTF-IBL-Sampler's Charlie filter converges to.

Sampling: Charlie's D peaks at theta_h = 90 degrees, so half vectors drawn from D send most
reflected directions below the horizon (at r = 0.1 nearly all; the peer keeps only the few
near n). iblkit draws l itself from the whole weight p(l) ~ D(h) (n.l)+, whose CDF in
s = 1 - n.l is closed-form: F(s) = s^(m+1) ((m+2) - (m+1) s), m = 1 / (2 alpha), with the
density pdf(l) = (m+1)(m+2) s^m (1-s) / (2 pi) for the source-mip selection. Every tap then
carries the same weight. The GGX kernel (shaders/prefilter.wgsl) runs these taps unchanged:
it weights a tap by its tangent-space z and samples a cube, which ignores a direction's
length, so a tap stored as l / l.z has weight 1. r = 0 is the limit alpha -> 0 (the ring
at the horizon of n); mip 0 is filtered at ``MIN_ROUGHNESS`` instead.

The sheen LUT is the Charlie BRDF's directional albedo E(N.V, r) with the visibility
V = 1 / (4 (N.L + N.V - N.L N.V)) (``VISIBILITY``), in R16_SFLOAT: E exceeds 1 at grazing
views of small roughness (about 43 at the LUT's first texel), which a UNORM would clip.
See docs/ibl.md.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.errors import UsageError
from iblkit.formats import float_to_half
from iblkit.gpu.bindings import bind, uniform
from iblkit.gpu.kernels import PassTimer, begin, record_pass, submit_if_owned
from iblkit.gpu.resources import buffer_from
from iblkit.gpu.textures import create_2d, read_level
from iblkit.ibl.prefilter import PrefilterConfig, hammersley, prefilter, tap_count

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

#: The kernels this stage dispatches by name (the sheen cube runs the prefilter's).
SHADERS = ("sheen_lut",)
#: Bumped when the host-side tap rule or the LUT's definition changes the sheen bytes.
VERSION = 1
#: ``Params`` of shaders/sheen_lut.wgsl.
LUT_PARAMS = np.dtype([("size", "<u4"), ("n_theta", "<u4"), ("n_phi", "<u4"), ("pad", "<u4")])
#: Azimuth nodes per polar node of the LUT quadrature (polar order: samples / (2 N_PHI)).
LUT_N_PHI = 8

DISTRIBUTION = "charlie"
#: The LUT's visibility term, as the manifest names it.
VISIBILITY = "ashikhmin"
#: Mip 0 (r = 0, a zero-width ring at the horizon) is filtered at this roughness: a ring
#: about 4 alpha = 0.2 degrees wide, about a texel of a 512 face.
MIN_ROUGHNESS = 1.0 / 32


def mip_alpha(roughness: float) -> float:
    """The Charlie alpha a mip of ``roughness`` is filtered with: max(r, MIN_ROUGHNESS)^2."""
    return max(roughness, MIN_ROUGHNESS) ** 2


def charlie_cos(xi: np.ndarray, alpha: float) -> np.ndarray:
    """n.l of the directions with CDF values ``xi`` under p(l) ~ D(h) (n.l)+ (float64).

    Solves (1 - q)^(m+1) (1 + (m+1) q) = xi for q = n.l (F of the module docstring written
    in q) by bisection on log q: q is as small as ~alpha near the horizon, where plain
    bisection on q would lose its digits.
    """
    m1 = 0.5 / alpha + 1.0
    target = np.log(np.asarray(xi, dtype=np.float64))
    lo = np.full(target.shape, -745.0)  # log q; log F decreases in q
    hi = np.zeros(target.shape)
    for _ in range(96):
        mid = 0.5 * (lo + hi)
        q = np.exp(mid)
        log_f = m1 * np.log1p(-q) + np.log1p(m1 * q)
        above = log_f > target  # F(q) > xi: the root lies at larger q
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return np.exp(0.5 * (lo + hi))


def charlie_pdf(q: np.ndarray, alpha: float) -> np.ndarray:
    """Solid-angle density of the sampler at n.l = q: (m+1)(m+2) s^m (1 - s) / (2 pi)."""
    m = 0.5 / alpha
    return np.exp(math.log((m + 1) * (m + 2) / (2 * math.pi)) + m * np.log1p(-q) + np.log(q))


def charlie_taps(
    roughness: float, samples: int, source_size: int, source_mips: int, face: int, *,
    mip_bias: float, alpha_bias: float, mip_select: bool = True, budget: int,
    adaptive: bool = False,
) -> np.ndarray:
    """(n, 4) float32 taps (tangent-space l / l.z, source lod) for one Charlie mip.

    ``tap_count`` Hammersley points, without the GGX cap for small lobes (Charlie's is a wide
    ring at every roughness); the polar coordinate takes the midpoints (i + 1/2) / n so no tap
    lies on the horizon or at n, where the density is 0. lod = 1/2 log2(Omega_s / Omega_p)
    + mip_bias + alpha_bias * alpha as for GGX, Omega_s = 1 / (n pdf). ``adaptive`` (the
    GGX cap) is accepted and ignored.
    """
    alpha = mip_alpha(roughness)
    n = tap_count(math.sqrt(alpha), samples, source_size, face, budget=budget, adaptive=False)
    xi = hammersley(n)
    phi = 2 * np.pi * xi[:, 0]
    # F runs from the normal (0) to the horizon (1); the midpoint offset keeps xi in (0, 1)
    q = charlie_cos(xi[:, 1] + 0.5 / n, alpha)
    tan_l = np.sqrt((1 - q) * (1 + q)) / q
    lod = np.zeros(n)
    if mip_select:
        omega_p = 4 * math.pi / (6.0 * source_size * source_size)
        omega_s = 1.0 / (n * charlie_pdf(q, alpha))
        lod = np.clip(0.5 * np.log2(omega_s / omega_p) + mip_bias + alpha_bias * alpha,
                      0.0, float(source_mips - 1))
    taps = np.stack([tan_l * np.cos(phi), tan_l * np.sin(phi), np.ones(n), lod], axis=1)
    return taps.astype(np.float32)


def sheen_prefilter(
    ctx: GpuContext, source_cube: Any, config: PrefilterConfig | None = None, *,
    command_encoder: Any = None, timer: PassTimer | None = None,
) -> Any:
    """Record (or run) the Charlie prefilter of ``source_cube``; returns the rgba16float cube.

    As :func:`~iblkit.ibl.prefilter.prefilter` (same settings; ``adaptive`` does not apply),
    with passes named ``sheen[m]``.
    """
    return prefilter(ctx, source_cube, config, command_encoder=command_encoder, timer=timer,
                     taps_for=charlie_taps, label="sheen")


def manifest_block(lut_size: int) -> dict[str, Any]:
    """The manifest's ``sheen`` object: what the "sheen" cube and "sheen_lut" hold."""
    return {
        "distribution": DISTRIBUTION,
        "ndf": "D(h) = (2 + 1/alpha) sin(theta_h)^(1/alpha) / (2 pi), alpha = roughness^2",
        "mip_roughness": "mip m of M: m / (M - 1), as the prefiltered cube",
        "mip0_roughness": MIN_ROUGHNESS,
        "visibility": VISIBILITY,
        "visibility_formula": "1 / (4 (NdotL + NdotV - NdotL NdotV))",
        "lut": {"format": "R16_SFLOAT", "size": lut_size, "x": "NdotV", "y": "roughness",
                "row0": "smallest roughness", "value": "directional albedo E"},
    }


def _check_lut(size: int, samples: int) -> None:
    if size < 1:
        raise UsageError("sheen_lut", f"size must be >= 1, got {size}")
    if samples < 2 * LUT_N_PHI:
        raise UsageError("sheen_lut", f"too few samples: {samples}")


def sheen_lut(ctx: GpuContext, *, size: int = 256, samples: int = 1024,
              command_encoder: Any = None, timer: PassTimer | None = None) -> Any:
    """Record (or run) the sheen LUT kernel; returns a size x size r32float texture of E.

    ``samples``: quadrature nodes per texel (2 segments x polar order x LUT_N_PHI).
    """
    _check_lut(size, samples)
    out = create_2d(ctx, size, size, "r32float", label="sheen_lut")
    n_theta = max(1, samples // (2 * LUT_N_PHI))
    pipe = ctx.pipeline("sheen_lut")
    nodes = np.concatenate([np.stack(np.polynomial.legendre.leggauss(n), axis=1)
                            for n in (n_theta, LUT_N_PHI)]).astype(np.float32)
    params = uniform(ctx, "sheen_lut", "params", LUT_PARAMS, size=size, n_theta=n_theta,
                     n_phi=LUT_N_PHI, pad=0)
    group = bind(ctx, pipe, "sheen_lut", params=params, nodes=buffer_from(ctx, nodes),
                 dst=out.create_view())
    command_encoder, owned = begin(ctx, command_encoder)
    groups = -(-size // 8)
    record_pass(command_encoder, pipe, group, (groups, groups, 1), timer=timer,
                name="sheen_lut")
    submit_if_owned(ctx, command_encoder, owned, timer)
    return out


def sheen_lut_r16f(ctx: GpuContext, **kwargs: Any) -> np.ndarray:
    """The LUT as R16_SFLOAT codes: uint16 (size, size), row 0 = smallest roughness."""
    tex = sheen_lut(ctx, **kwargs)
    return float_to_half(read_level(ctx, tex, 0)[0][..., 0])
