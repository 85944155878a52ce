"""``iblkit demo``: bake the bundled sample and write pictures a person can look at."""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

from iblkit.cli.bake import print_summary
from iblkit.cli.checks import output_folder
from iblkit.cli.progress import stage_progress
from iblkit.ibl.bake import BakeRecipe, bake_environment
from iblkit.preview.contact_sheet import contact_sheet


def sample_path() -> Path:
    """The CC0 sample environment shipped with the package (512×256 EXR)."""
    return Path(str(resources.files("iblkit").joinpath("data", "sample_sunrise_512.exr")))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="bake the bundled sample environment and draw a contact sheet",
        description="Bake the bundled CC0 sample environment (512×256 EXR) with the default "
        "recipe and write, beside the products, contact_sheet.png (every product, "
        "tonemapped), preview.png and compare.png (spheres lit by the products next to a "
        "Monte Carlo reference).")
    p.add_argument("-o", "--output", type=Path, default=Path("demo-out"),
                   help="output folder (default: ./demo-out)")
    p.add_argument("--no-cache", action="store_true", help="ignore cached products")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    output_folder(args.output)
    with stage_progress() as notify:
        bake = bake_environment(sample_path(), output_dir=args.output, recipe=BakeRecipe(),
                                use_cache=not args.no_cache, progress=notify)
    print_summary(bake)
    sheet = contact_sheet(bake, args.output / "contact_sheet.png")
    print(f"contact sheet: {sheet}")
    from iblkit.preview.compare import write_demo_pictures

    for picture in write_demo_pictures(bake, args.output):
        print(f"picture: {picture}")
    return 0
