"""Float64 references for the bake's products, read straight from the product bytes.

Nothing here imports iblkit: the decoders follow the Vulkan format definitions and the
geometry follows the conventions table of docs/architecture.md (faces +X, −X, +Y, −Y, +Z, −Z;
texel centre (u, v) = ((x + ½)/n, (y + ½)/n), s = 2u − 1, t = 2v − 1; equirect
u = atan2(z, x)/2π + ½, v = ½ − asin(y)/π, u wraps, v clamps).
"""

from __future__ import annotations

import numpy as np

from reference import ibl_ref


def decode_half_rgba(raw: bytes, faces: int, n: int) -> np.ndarray:
    """R16G16B16A16_SFLOAT level → (faces, n, n, 3) float64."""
    return np.frombuffer(raw, "<f2").reshape(faces, n, n, 4)[..., :3].astype(np.float64)


def _small_float(bits: np.ndarray, mantissa_bits: int) -> np.ndarray:
    """Unsigned 5-bit-exponent float (bias 15) with ``mantissa_bits`` of mantissa."""
    e = (bits >> mantissa_bits) & 0x1F
    m = (bits & ((1 << mantissa_bits) - 1)).astype(np.float64) / (1 << mantissa_bits)
    normal = np.ldexp(1.0 + m, e.astype(np.int64) - 15)
    sub = np.ldexp(m, -14)
    return np.where(e == 0, sub, normal)


def decode_b10g11r11(raw: bytes, faces: int, n: int) -> np.ndarray:
    """B10G11R11_UFLOAT_PACK32 level → (faces, n, n, 3) float64 (R in bits 0–10)."""
    v = np.frombuffer(raw, "<u4").astype(np.int64)
    rgb = np.stack([_small_float(v & 0x7FF, 6), _small_float((v >> 11) & 0x7FF, 6),
                    _small_float((v >> 22) & 0x3FF, 5)], axis=-1)
    return rgb.reshape(faces, n, n, 3)


#: Largest relative rounding error of a B10G11R11 channel (half of the 2^-5 blue step).
B10G11R11_HALF_STEP = 2.0**-6


def decode_rg16_unorm(raw: bytes, n: int) -> np.ndarray:
    """R16G16_UNORM level → (n, n, 2) float64 in [0, 1]."""
    return np.frombuffer(raw, "<u2").reshape(n, n, 2).astype(np.float64) / 65535.0


def decode_bc6h_ufloat(raw: bytes, faces: int, n: int) -> np.ndarray:
    """BC6H_UFLOAT level → (faces, n, n, 3) float64, decoded by imagecodecs (not iblkit)."""
    import imagecodecs

    nb = -(-n // 4) * 4
    per = len(raw) // faces
    out = [np.asarray(imagecodecs.bcn_decode(raw[f * per:(f + 1) * per], 6,
                                             shape=(nb, nb, 3)), np.float64)[:n, :n]
           for f in range(faces)]
    return np.stack(out)


def rmsle(got: np.ndarray, want: np.ndarray) -> float:
    """Root mean square of log(1 + x) differences (negatives clamped to 0)."""
    d = np.log1p(np.maximum(got, 0.0)) - np.log1p(np.maximum(want, 0.0))
    return float(np.sqrt(np.mean(d * d)))


def cube_texel_means(img: np.ndarray, n: int, sub: int = 16, shift_px: float = 0.05
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(mean, slack), each (6, n, n, 3): the exact-area mean of the bilinear equirect over each
    cube texel, and how far it moves if every lookup lands ``shift_px`` equirect pixels off.

    Each texel is cut into sub × sub cells; each cell's bilinear value at its centre is
    weighted by its exact solid angle (the area-element integral, no |d|^-3 shortcut). The
    slack is the same mean of half the change across ±shift_px in u plus that in v: a GPU's
    f32 atan2/asin place taps about that far off (lavapipe's asin: ~0.03 px at 512 × 256);
    plus the bound for hardware bilinear weights of FILTER_BITS (NVIDIA keeps 8 bits).
    """
    fine = n * sub
    om = ibl_ref.cube_texel_solid_angles(fine)
    block_om = om.reshape(n, sub, n, sub).sum(axis=(1, 3))[..., None]
    dirs = ibl_ref.face_dirs(fine)
    h, w = img.shape[:2]
    du, dv = shift_px / w, shift_px / h
    mean = np.empty((6, n, n, 3))
    slack = np.empty((6, n, n, 3))

    def per_texel(val: np.ndarray) -> np.ndarray:
        return (val * om[..., None]).reshape(n, sub, n, sub, 3).sum(axis=(1, 3)) / block_om

    for f in range(6):
        u, v = ibl_ref.dir_to_equirect_uv(dirs[f])

        def look(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return ibl_ref.sample_bilinear_wrap(img, a, b)

        mean[f] = per_texel(look(u, v))
        slack[f] = per_texel(0.5 * (np.abs(look(u + du, v) - look(u - du, v))
                                    + np.abs(look(u, v + dv) - look(u, v - dv)))
                             + ibl_ref.bilinear_weight_bound(img, u, v))
    return mean, slack


def box_down(level: np.ndarray, times: int) -> np.ndarray:
    """``times`` per-face 2×2 means of a (6, n, n, c) level."""
    for _ in range(times):
        level = ibl_ref.box_downsample(level)
    return level


def alias_cell_pdf(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pdf per cell (Ht, Wt), cell solid angles (Ht,)): pdf ∝ cell luminance, ∫ pdf dω = 1.

    Cell (x, y) averages the Rec.709 luminance of pixels 2y..2y+1 × 2x..2x+1; its solid angle
    is (2π/Wt)(cos θ_y − cos θ_{y+1}) — so the density over (u, v) is ∝ luminance · sin θ.
    """
    img = np.maximum(np.asarray(rgb, np.float64), 0.0)
    ht, wt = img.shape[0] // 2, img.shape[1] // 2
    lum = img[: 2 * ht, : 2 * wt] @ ibl_ref.LUMA
    cells = lum.reshape(ht, 2, wt, 2).mean(axis=(1, 3))
    theta = np.pi * np.arange(ht + 1) / ht
    omega = (2 * np.pi / wt) * (np.cos(theta[:-1]) - np.cos(theta[1:]))
    return cells / np.sum(cells * omega[:, None]), omega
