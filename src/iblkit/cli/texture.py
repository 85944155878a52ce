"""``iblkit texture FILE... --role R``: compress material textures into KTX2 (BC7 / BC5).

Also holds the options, progress bar and summary table shared with ``iblkit textures``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from iblkit.choices import ALPHA_POLICIES, ENCODER_CHOICES, NORMAL_Y_CHOICES
from iblkit.cli import progress as stage
from iblkit.cli.checks import add_zstd_option, input_file, output_folder, positive_int
from iblkit.errors import UsageError
from iblkit.text import printable
from iblkit.texture.formats import FORMAT_CHOICES
from iblkit.texture.options import PRESETS, TextureOptions
from iblkit.texture.roles import Role, TextureResult

#: What ``--jobs`` defaults to, as --help says it.
JOBS_HELP = ("textures processed at once (default: one per CPU core, at most 16 in worker "
             "processes on a real GPU, at most 8 on threads otherwise); their memory stays "
             "within the image limit together")


def add_common_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``texture`` and ``textures``."""
    p.add_argument(
        "-o", "--output", metavar="DIR", type=Path, default=Path("."),
        help="write <name>.ktx2 files into DIR (default: the current folder, like texconv "
        "and toktx); the table lists each file written",
    )
    p.add_argument(
        "--preset", choices=PRESETS, default="default",
        help="BC7 quality/speed trade-off (default: %(default)s). Cost on a 1024² base colour "
        "with its 11 mips, 2-core VM: fast 1.5 s (50.6 dB), default 2.8 s (51.9 dB), best "
        "5.0 s (52.3 dB); see docs/textures.md",
    )
    p.add_argument(
        "--normal-y", choices=NORMAL_Y_CHOICES, default="keep",
        help="flip the green channel of normal maps (use 'flip' for DirectX-style sources)",
    )
    p.add_argument(
        "--format", choices=FORMAT_CHOICES, default="auto",
        help="GPU format: auto (by role: BC7 colour/linear, BC4 mask, BC5 normal), bc7, or bc1 "
        "(opaque colour/linear, half the size of BC7)",
    )
    p.add_argument(
        "--max-size", type=max_size, metavar="N",
        help="downscale so the largest side is at most N (aspect kept, sides multiples of 4)",
    )
    p.add_argument("--no-mips", action="store_true", help="write the base level only")
    p.add_argument(
        "--pack", choices=("orm",),
        help="orm: pack occlusion (R), roughness (G) and metallic (B) maps into one BC7 "
        "texture; inputs are told apart by their file names (glTF: by material slots)",
    )
    add_zstd_option(p)
    p.add_argument(
        "--encoder", choices=ENCODER_CHOICES, default="auto",
        help="block encoder: the GPU's (WGSL), the CPU's, or auto = GPU on a real GPU, CPU on a "
             "CPU driver (default: %(default)s)",
    )
    add_alpha_option(p)
    p.add_argument("--no-cache", action="store_true", help="ignore cached results, rebuild")
    p.add_argument("--json", action="store_true", help="print the results as JSON")


def add_alpha_option(p: argparse.ArgumentParser) -> None:
    """``--alpha {keep,ignore}``, shared with ``iblkit batch``."""
    p.add_argument(
        "--alpha", choices=ALPHA_POLICIES, default=None,
        help="keep: opaque texels decode alpha exactly 255 and glTF MASK cut-outs stay as they "
        "are; ignore: alpha is not used (glTF OPAQUE), its bits go to RGB and the file says "
        "'iblkit.alpha: ignored' (default: the glTF material decides, else keep)",
    )


def max_size(text: str) -> int:
    """argparse type of ``--max-size``: an integer of at least 4."""
    try:
        size = int(text)
    except ValueError:
        size = 0
    if size < 4:
        raise argparse.ArgumentTypeError(f"max size must be an integer >= 4, got {text!r}")
    return size


#: Level used by a bare ``--zstd`` (toktx's ``--zcmp`` default as well).
def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "texture", help="compress texture files with a given role into KTX2 with full mips",
        description="Compress PNG, JPEG or TGA files of one role into KTX2 files with full "
        "mip chains (colour: BC7 sRGB with sRGB-correct mips; linear: BC7 unorm; normal: BC5) "
        "written as <name>.ktx2 into the output folder. Results are cached by content hash.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", type=Path, help="PNG, JPEG or TGA files")
    p.add_argument(
        "--role", choices=[r.value for r in Role],
        help="color: BC7 sRGB; linear: BC7 unorm; mask: BC4 (one channel: roughness, "
        "metallic, occlusion, height ...); normal: BC5 (tangent X, Y)",
    )
    p.add_argument("--jobs", type=positive_int, metavar="N", help=JOBS_HELP)
    add_common_options(p)
    p.set_defaults(func=run)


def options(args: argparse.Namespace) -> TextureOptions:
    """The texture settings of parsed options (``--pack``, the output folder and the cache
    flags are not settings: the callers use them themselves)."""
    return TextureOptions(
        preset=args.preset, normal_y=args.normal_y, format=args.format,
        max_size=args.max_size, mips=not args.no_mips, zstd=args.zstd,
        encoder=getattr(args, "encoder", "auto"), alpha=args.alpha,
    )


@contextlib.contextmanager
def progress_bar(total: int, quiet: bool) -> Iterator[Callable[[TextureResult], None] | None]:
    """A rich progress bar on stderr over ``total`` textures, as a per-result callback; one
    plain line per texture when stderr is not a terminal."""
    if quiet or stage.is_quiet() or total == 0:
        yield None
        return
    if not stage.interactive():
        done = 0
        lock = threading.Lock()  # results arrive from worker threads

        def line(res: TextureResult) -> None:
            nonlocal done
            with lock:
                done += 1
                stage.plain_line(f"iblkit: [{done}/{total}] {Path(res.source).name}")

        yield line
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress(
        "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
        TimeElapsedColumn(), console=Console(file=sys.stderr), transient=True,
    ) as bar:
        task = bar.add_task("textures", total=total)

        def advance(res: TextureResult) -> None:
            name = escape(printable(Path(res.source).name))  # file names may hold markup
            bar.update(task, advance=1, description=name)

        yield advance


def _figure(res: TextureResult) -> str:
    q = res.quality
    key = {Role.NORMAL.value: "psnr_rg", Role.MASK.value: "psnr_r"}.get(res.role, "psnr_rgb")
    value = q.get(key)
    if value is None:
        return "-"
    text = "exact" if value == float("inf") else f"{value:.2f} dB"
    if "bc7_psnr_rgb" in q:  # BC1: what BC7 would have given
        bc7 = q["bc7_psnr_rgb"]
        text += " (BC7 " + ("exact" if bc7 == float("inf") else f"{bc7:.2f} dB") + ")"
    if res.role == Role.NORMAL.value and "angle_mean_deg" in q:
        text += f" ({q['angle_mean_deg']:.2f}°)"
    return text


def _encoder(res: TextureResult) -> str:
    """The block encoder's short name (no variant suffixes, no version) and why it ran."""
    name = res.encoder.split("@")[0].split("+")[0]
    return f"{name} ({res.encoder_reason})" if res.encoder_reason else name


def show_results(results: list[TextureResult], notes: list[str], as_json: bool,
                 title: str = "iblkit textures") -> None:
    """Print the results as JSON or as a summary table with each written file; notes go
    to stderr."""
    if as_json:
        print(json.dumps({"results": [r.to_dict() for r in results], "notes": notes}, indent=2))
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    for note in notes:
        stage.note(printable(note))
    table = Table(title=title, title_justify="left",
                  caption="PSNR: RGB (R for masks, RG and mean angle for normals), base level")
    zstd = any(r.zstd_ratio is not None for r in results)
    columns = ["source", "role", "size", "levels", "format", "PSNR", "encoder", "alpha", "time",
               "cache", "written to"]
    columns[8:8] = ["zstd ratio"] if zstd else []
    notes_column = any(r.notes for r in results)
    columns += ["notes"] if notes_column else []
    right = ("levels", "time", "zstd ratio")
    for col in columns:
        table.add_column(col, justify="right" if col in right else "left")
    for r in results:
        ratio = [f"{r.zstd_ratio:.2f}×" if r.zstd_ratio else "-"] if zstd else []
        extra = [escape("; ".join(r.notes) or "-")] if notes_column else []
        table.add_row(
            escape(printable(Path(r.source).name)), r.role, f"{r.width}×{r.height}", str(r.levels),
            r.vk_format.removesuffix("_BLOCK"), _figure(r), escape(_encoder(r)),
            escape(f"{r.alpha} ({r.alpha_reason})" if r.alpha else "-"), *ratio,
            f"{r.seconds:.2f} s",
            "hit" if r.cache_hit else "miss", escape(printable(r.output)), *extra,
        )
    # Piped output has no terminal width; keep file names whole instead of 80 columns (the
    # table takes only the width its cells need).
    Console(width=None if sys.stdout.isatty() else 400).print(table)


def run(args: argparse.Namespace) -> int:
    from iblkit.texture.batch import TextureItem, process_textures

    output_folder(args.output)
    if args.pack:
        from iblkit.texture.pack import inputs_by_name, pack_orm

        if args.role not in (None, Role.LINEAR.value):
            raise UsageError(f"--role {args.role}", "--pack orm always makes a linear texture")
        files = [input_file(f) for f in args.files]
        results = [pack_orm(**inputs_by_name(files), options=options(args),  # type: ignore[arg-type]
                            output_dir=args.output, use_cache=not args.no_cache)]
        show_results(results, [], args.json)
        return 0
    if args.role is None:
        raise UsageError("texture", "--role is required (or --pack orm)")
    items = [TextureItem(input_file(f), Role(args.role)) for f in args.files]
    with progress_bar(len(items), args.json) as progress:
        results = process_textures(items, args.jobs, progress, options(args),
                                   output_dir=args.output, use_cache=not args.no_cache)
    show_results(results, [], args.json, title="iblkit texture")
    return 0
