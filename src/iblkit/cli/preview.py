"""``iblkit preview``: a split-sum render of spheres under an environment, or its reference."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from iblkit.errors import UsageError
from iblkit.preview.tonemap import TONEMAPS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "preview", help="render spheres lit by an environment (split-sum or Monte Carlo)",
        description="Render the skybox and a grid of spheres (roughness 0 to 1; a dielectric "
        "row and a metal row) lit by the baked split-sum products. ENV is an .hdr/.exr "
        "(baked first with the default recipe, through the cache) or a bake folder.")
    p.add_argument("env", help="equirect HDR (.hdr/.exr) or bake folder (manifest.json)")
    p.add_argument("-o", "--output", type=Path, default=Path("preview.png"),
                   help="output PNG (default preview.png)")
    p.add_argument("--width", type=int, default=480, help="image width (480)")
    p.add_argument("--height", type=int, default=240, help="image height (240)")
    p.add_argument("--exposure", type=float, default=0.0, help="exposure in EV (0)")
    p.add_argument("--tonemap", choices=TONEMAPS, default="aces", help="tone curve (aces)")
    p.add_argument("--yaw", type=float, default=0.0, help="environment rotation about +Y (deg)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--reference", action="store_true",
                      help="render the Monte Carlo reference (original equirect) instead")
    mode.add_argument("--compare", action="store_true",
                      help="write split-sum | reference | error heat map and print the "
                      "relative RMSE per sphere")
    p.add_argument("--samples", type=int, default=256,
                   help="reference samples per pixel and strategy (256)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from iblkit.cli.progress import stage_progress
    from iblkit.gpu import get_context
    from iblkit.preview.compare import compare_picture, error_report, sphere_errors
    from iblkit.preview.reference import render_reference
    from iblkit.preview.render import Scene, render_split_sum, write_png
    from iblkit.preview.tonemap import tonemap
    from iblkit.runtime import EnvironmentLighting, resolve_bake

    if args.samples < 1:
        raise UsageError(f"--samples {args.samples}", "must be at least 1")
    env = Path(args.env)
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
            write_png(args.output, tonemap(split[..., :3], args.exposure, args.tonemap))
            print(args.output)
            return 0
        ref = render_reference(lighting, _source_pixels(lighting, env), args.width,
                               args.height, samples=args.samples, scene=scene,
                               yaw_deg=args.yaw)
    if args.reference:
        from iblkit.preview.compare import with_background

        ref = with_background(ref, split)
        write_png(args.output, tonemap(ref[..., :3], args.exposure, args.tonemap))
    else:
        write_png(args.output, compare_picture(split, ref, exposure=args.exposure,
                                               curve=args.tonemap))
        for line in error_report(sphere_errors(split, ref), scene):
            print(line)
    print(args.output, file=sys.stderr if args.compare else sys.stdout)
    return 0


def _source_pixels(lighting: Any, env: Path) -> Any:
    """The original equirect the reference is lit by (the bake's source for a folder)."""
    from iblkit.io.hdr import load_hdr

    src = env if env.is_file() else lighting.source_path
    if src is None or not src.is_file():
        raise UsageError(env, "the reference needs the source HDR; the bake's manifest names "
                         f"{src or 'none'}, which is not a file")
    return load_hdr(src).pixels
