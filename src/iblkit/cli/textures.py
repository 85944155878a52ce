"""``iblkit textures PATH``: every material texture of a folder or a .gltf/.glb asset.

Roles come from the glTF material slots, or, for a folder, from the file names
(basecolor/albedo/diffuse/emissive: color; normal/nrm: normal; roughness, metallic, ao,
orm, height, mask: linear). Files whose role is unknown are skipped with a note; when
nothing is left to do, that is an error.
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

from iblkit.cli import progress as stage
from iblkit.cli.checks import output_folder, positive_int
from iblkit.cli.texture import JOBS_HELP, add_common_options, options, progress_bar, show_results
from iblkit.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "textures", help="compress all textures of a folder or a glTF asset into KTX2",
        description="Compress every material texture of a folder (role from each file name: "
        "basecolor/albedo/diffuse/emissive → color, normal/nrm → normal, roughness/metallic/"
        "ao/orm/height/mask → linear) or of a .gltf/.glb asset (role from its material slots) "
        "into KTX2 files with full mip chains, several at a time.",
    )
    p.add_argument("path", metavar="PATH", type=Path, help="a folder, a .gltf or a .glb file")
    p.add_argument("--jobs", type=positive_int, metavar="N", help=JOBS_HELP)
    add_common_options(p)
    p.set_defaults(func=run)


def nothing_to_do(path: Path, notes: list[str]) -> InputError:
    """The error for an input that yields no texture, saying why and what to do instead."""
    hint = "; give files a role word (e.g. rock_basecolor.png) or use " \
        "'iblkit texture FILE... --role ROLE'"
    if path.is_dir():
        if not notes:
            return InputError(path, "nothing to do: no PNG, JPEG or TGA image in this folder")
        return InputError(path, f"nothing to do: no role word in the names of its {len(notes)} "
                          "image(s)" + hint)
    if notes:
        return InputError(path, f"nothing to do: all {len(notes)} image(s) were skipped "
                          "(notes above)")
    return InputError(path, "nothing to do: the asset's materials use no texture")


def run(args: argparse.Namespace) -> int:
    from iblkit.texture.batch import collect_items, process_textures, shared_submissions

    output_folder(args.output)
    with collect_items(args.path) as (items, notes):
        jobs = []
        if args.pack:
            from iblkit.texture.pack import folder_packs, gltf_packs

            plan = folder_packs if args.path.is_dir() else partial(gltf_packs, args.path)
            jobs, items = plan(items)
        if not items and not jobs:
            for note in notes:
                stage.note(note)
            raise nothing_to_do(args.path, notes)
        packed = []
        opts = options(args)
        where = {"output_dir": args.output, "use_cache": not args.no_cache}
        if jobs:  # first: a pack whose inputs do not fit fails before the long encodes
            from iblkit.texture.pack import run_packs

            with shared_submissions(True, opts.encoder, opts.preset) as batcher:
                packed = run_packs(jobs, args.jobs, opts, gpu_batch=batcher or False, **where)
        with progress_bar(len(items), args.json) as bar:  # on a real GPU: worker processes
            results = process_textures(items, args.jobs, bar, opts, **where) + packed
    show_results(results, notes, args.json)
    return 0
