"""``iblkit preview``: a split-sum render of spheres under an environment, or its reference."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from iblkit.cli.checks import finite_float, output_file, positive_int
from iblkit.errors import InputError, UsageError
from iblkit.preview.tonemap import TONEMAPS

#: Picture formats by suffix (Pillow format names).
PICTURE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}
#: Largest picture side: the reference's work grows with the pixel count.
MAX_SIDE = 8192


def register(sub: argparse._SubParsersAction) -> None:
    from iblkit.preview.compare import COMPARE_SAMPLES

    p = sub.add_parser(
        "preview", help="render spheres lit by an environment (split-sum or Monte Carlo)",
        description="Render the skybox and a grid of spheres (roughness 0 to 1; a dielectric "
        "row and a metal row) lit by the baked split-sum products. ENV is an .hdr/.exr "
        "(baked first with the default recipe, through the cache) or a bake folder.")
    p.add_argument("env", help="equirect HDR (.hdr/.exr) or bake folder (manifest.json)")
    p.add_argument("-o", "--output", type=Path, default=Path("preview.png"),
                   help="output picture, .png or .jpg (default preview.png)")
    p.add_argument("--width", type=positive_int, default=480, help="image width (480)")
    p.add_argument("--height", type=positive_int, default=240, help="image height (240)")
    p.add_argument("--exposure", type=finite_float, default=0.0, help="exposure in EV (0)")
    p.add_argument("--tonemap", choices=TONEMAPS, default="aces", help="tone curve (aces)")
    p.add_argument("--yaw", type=finite_float, default=0.0,
                   help="environment rotation about +Y (deg)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--reference", action="store_true",
                      help="render the Monte Carlo reference (original equirect) instead")
    mode.add_argument("--compare", action="store_true",
                      help="write split-sum | reference | error heat map (labelled, with its "
                      "colour scale) and print the relative RMSE per sphere beside the "
                      "reference's own Monte Carlo noise")
    p.add_argument("--samples", type=positive_int, default=COMPARE_SAMPLES,
                   help=f"reference samples per pixel and strategy ({COMPARE_SAMPLES}: enough "
                   "that the noise stays below the split-sum error on the shared test maps; "
                   "the time grows with it, about 1.1 s per 64 at 480×240 on a 2-core CPU)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    output_file(args.output, tuple(PICTURE_FORMATS))
    for name in ("width", "height"):
        if getattr(args, name) > MAX_SIDE:
            raise UsageError(f"--{name} {getattr(args, name)}", f"must be at most {MAX_SIDE}")
    env = Path(args.env)
    if not env.exists():
        raise InputError(env, "no such file or folder")

    from iblkit.cli.progress import note, stage_progress
    from iblkit.gpu import get_context
    from iblkit.preview.compare import (
        compare_picture,
        error_report,
        noisy_spheres,
        reference_in_halves,
        sphere_errors,
    )
    from iblkit.preview.reference import render_reference
    from iblkit.preview.render import Scene, render_split_sum
    from iblkit.preview.tonemap import tonemap
    from iblkit.runtime import EnvironmentLighting, resolve_bake

    with stage_progress() as notify:
        if env.is_dir():
            bake = resolve_bake(env)
        else:
            from iblkit.ibl.bake import bake_environment

            bake = bake_environment(env, progress=notify)
    scene = Scene()
    with EnvironmentLighting.load(get_context(), bake) as lighting:
        split = render_split_sum(lighting, args.width, args.height, scene=scene,
                                 yaw_deg=args.yaw)
        if not (args.reference or args.compare):
            write_picture(args.output, tonemap(split[..., :3], args.exposure, args.tonemap))
            print(args.output)
            return 0
        pixels = _source_pixels(lighting, env)
        if args.reference:
            ref = render_reference(lighting, pixels, args.width, args.height,
                                   samples=args.samples, scene=scene, yaw_deg=args.yaw)
        else:
            ref, noise = reference_in_halves(lighting, pixels, args.width, args.height,
                                             samples=args.samples, scene=scene,
                                             yaw_deg=args.yaw)
    if args.reference:
        from iblkit.preview.compare import with_background

        ref = with_background(ref, split)
        write_picture(args.output, tonemap(ref[..., :3], args.exposure, args.tonemap))
    else:
        errors = sphere_errors(split, ref)
        write_picture(args.output, compare_picture(split, ref, exposure=args.exposure,
                                                   curve=args.tonemap, samples=args.samples))
        for line in error_report(errors, scene, noise):
            print(line)
        noisy = noisy_spheres(errors, noise)
        if noisy:
            note(f"sphere(s) {', '.join(map(str, noisy))}: the error is within the "
                 "reference's Monte Carlo noise (above 5 %); raise --samples to resolve it")
    print(args.output, file=sys.stderr if args.compare else sys.stdout)
    return 0


def write_picture(path: Path, rgb8: Any) -> Path:
    """A PNG or JPEG (by suffix), written atomically."""
    import io

    import numpy as np
    from PIL import Image

    from iblkit.atomic import atomic_write_bytes

    fmt = PICTURE_FORMATS[path.suffix.lower()]
    buf = io.BytesIO()
    extra = {"quality": 92} if fmt == "JPEG" else {}
    Image.fromarray(np.ascontiguousarray(rgb8[..., :3])).save(buf, format=fmt, **extra)
    return atomic_write_bytes(path, buf.getvalue())


def _source_pixels(lighting: Any, env: Path) -> Any:
    """The original equirect the reference is lit by (the bake's source for a folder)."""
    from iblkit.io.hdr import load_hdr

    src = env if env.is_file() else lighting.source_path
    if src is None or not src.is_file():
        raise UsageError(env, "the reference needs the source HDR; the bake's manifest names "
                         f"{src or 'none'}, which is not a file")
    return load_hdr(src).pixels
