"""``iblkit texture FILE... --role R``: compress material textures into KTX2 (BC7 / BC5).

Also holds the options, progress bar and summary table shared with ``iblkit textures``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from iblkit.text import printable
from iblkit.texture.encoders import ENCODERS
from iblkit.texture.process import NORMAL_Y, PRESETS, Role, TextureResult


def add_common_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``texture`` and ``textures``."""
    p.add_argument(
        "-o", "--output", metavar="DIR", type=Path,
        help="write <name>.ktx2 files into DIR (default: leave them in the cache)",
    )
    p.add_argument(
        "--preset", choices=PRESETS, default="default",
        help="BC7 quality/speed trade-off (default: %(default)s)",
    )
    p.add_argument(
        "--normal-y", choices=NORMAL_Y, default="keep",
        help="flip the green channel of normal maps (use 'flip' for DirectX-style sources)",
    )
    p.add_argument(
        "--encoder", choices=ENCODERS, default="auto",
        help="block encoder: the GPU's (WGSL), the CPU's, or auto = GPU on a real GPU, CPU on a "
             "CPU driver (default: %(default)s)",
    )
    p.add_argument("--no-cache", action="store_true", help="ignore cached results, rebuild")
    p.add_argument("--json", action="store_true", help="print the results as JSON")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "texture", help="compress texture files with a given role into KTX2 with full mips"
    )
    p.add_argument("files", nargs="+", metavar="FILE", type=Path, help="PNG, JPEG or TGA files")
    p.add_argument(
        "--role", required=True, choices=[r.value for r in Role],
        help="color: BC7 sRGB; linear: BC7 unorm; normal: BC5 (tangent X, Y)",
    )
    p.add_argument("--jobs", type=int, metavar="N", help="textures processed in parallel")
    add_common_options(p)
    p.set_defaults(func=run)


def options(args: argparse.Namespace) -> dict[str, object]:
    """process_textures keyword arguments from parsed options."""
    return {
        "output_dir": args.output,
        "preset": args.preset,
        "normal_y": args.normal_y,
        "use_cache": not args.no_cache,
        "encoder": getattr(args, "encoder", "auto"),
    }


@contextlib.contextmanager
def progress_bar(total: int, quiet: bool) -> Iterator[Callable[[TextureResult], None] | None]:
    """A rich progress bar on stderr over ``total`` textures, as a per-result callback."""
    if quiet or total == 0:
        yield None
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
    key = "psnr_rg" if res.role == Role.NORMAL.value else "psnr_rgb"
    value = q.get(key)
    if value is None:
        return "-"
    text = "exact" if value == float("inf") else f"{value:.2f} dB"
    if res.role == Role.NORMAL.value and "angle_mean_deg" in q:
        text += f" ({q['angle_mean_deg']:.2f}°)"
    return text


def show_results(results: list[TextureResult], notes: list[str], as_json: bool) -> None:
    """Print the results as JSON or as a summary table; notes go to stderr."""
    if as_json:
        print(json.dumps({"results": [r.to_dict() for r in results], "notes": notes}, indent=2))
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    for note in notes:
        print(f"iblkit: note: {printable(note)}", file=sys.stderr)
    table = Table(title="iblkit textures", title_justify="left",
                  caption="PSNR: RGB (RG and mean angle for normals), base level")
    for col in ("file", "role", "size", "levels", "format", "PSNR", "time", "cache"):
        table.add_column(col, justify="right" if col in ("levels", "time") else "left")
    for r in results:
        table.add_row(
            escape(printable(Path(r.source).name)), r.role, f"{r.width}×{r.height}", str(r.levels),
            r.vk_format.removesuffix("_BLOCK"), _figure(r), f"{r.seconds:.2f} s",
            "hit" if r.cache_hit else "miss",
        )
    # Piped output has no terminal width; keep file names whole instead of 80 columns.
    Console(width=None if sys.stdout.isatty() else 160).print(table)


def run(args: argparse.Namespace) -> int:
    from iblkit.texture.batch import TextureItem, process_textures

    items = [TextureItem(f, Role(args.role)) for f in args.files]
    with progress_bar(len(items), args.json) as progress:
        results = process_textures(items, args.jobs, progress, **options(args))
    show_results(results, [], args.json)
    return 0
