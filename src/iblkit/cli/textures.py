"""``iblkit textures PATH``: every material texture of a folder or a .gltf/.glb asset.

Roles come from the glTF material slots, or, for a folder, from the file names
(basecolor/albedo/diffuse/emissive: color; normal/nrm: normal; roughness, metallic, ao,
orm, height, mask: linear). Files whose role is unknown are skipped with a note.
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

from iblkit.cli.texture import add_common_options, options, progress_bar, show_results


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "textures", help="compress all textures of a folder or a glTF asset into KTX2"
    )
    p.add_argument("path", metavar="PATH", type=Path, help="a folder, a .gltf or a .glb file")
    p.add_argument("--jobs", type=int, metavar="N", help="textures processed in parallel")
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from iblkit.texture.batch import collect_items, process_textures

    with collect_items(args.path) as (items, notes):
        jobs = []
        if args.pack:
            from iblkit.texture.pack import folder_packs, gltf_packs

            plan = folder_packs if args.path.is_dir() else partial(gltf_packs, args.path)
            jobs, items = plan(items)
        packed = []
        if jobs:  # first: a pack whose inputs do not fit fails before the long encodes
            from iblkit.texture.pack import run_packs

            packed = run_packs(jobs, **options(args))
        with progress_bar(len(items), args.json) as bar:
            results = process_textures(items, args.jobs, bar, **options(args)) + packed
    show_results(results, notes, args.json)
    return 0
