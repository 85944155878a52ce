"""``iblkit batch SPEC -o DIR``: bake every environment map and compress every material
texture that SPEC names, on this machine or on a Ray cluster, with one report."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from iblkit.cli import progress as stage
from iblkit.cli.bake import add_recipe_options, recipe_from
from iblkit.cli.checks import output_folder, positive_int
from iblkit.cli.texture import JOBS_HELP, add_alpha_option, max_size
from iblkit.text import printable


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number from 0 to 1, got {text!r}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    from iblkit.choices import NORMAL_Y_CHOICES
    from iblkit.texture.formats import FORMAT_CHOICES
    from iblkit.texture.options import PRESETS

    p = subparsers.add_parser(
        "batch", help="bake and compress a whole library (folder, glob, list, glTF) at once",
        description="Bake every environment map (.hdr, .exr) and compress every material "
        "texture (role from its file name or glTF slot) that SPEC names: a folder, a glob "
        "(quote it), a .txt list (one path a line) or .json array of paths, or .gltf/.glb "
        "files. Outputs go to DIR/env/<name>/ and DIR/textures/<name>.ktx2, a report with one "
        "record per item to DIR/batch-report.json. A failed item is reported and the others "
        "go on; the exit code is 1 if any failed. Rerunning resumes: finished items are cache "
        "hits.",
    )
    p.add_argument("spec", metavar="SPEC", help="a folder, a glob, a .txt/.json list, or glTF")
    p.add_argument("-o", "--output", metavar="DIR", type=Path, required=True,
                   help="output folder")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local: this machine (default); ray: a Ray cluster (pip install "
                   "'iblkit[ray]')")
    p.add_argument("--address", metavar="ADDR",
                   help="Ray cluster address (host:port; default: $RAY_ADDRESS, else a "
                   "local Ray started for this batch)")
    p.add_argument("--jobs", type=positive_int, metavar="N",
                   help=f"local: {JOBS_HELP}")
    p.add_argument("--actors", type=positive_int, metavar="N",
                   help="ray: GPU actors, for the bakes and the textures on the GPU "
                   "encoders (default: one per GPU, else 1 on lavapipe)")
    p.add_argument("--gpus-per-actor", type=_fraction, metavar="F",
                   help="ray: fraction of a GPU each actor reserves, e.g. 0.25 for four "
                   "actors a card (default 1; 0 on CPU-only clusters)")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="ray: times an item whose worker or node died is retried "
                   "(default 2)")
    p.add_argument("--item-timeout", type=float, default=1800.0, metavar="S",
                   help="ray: an item still unfinished after S seconds (e.g. a hung "
                   "worker) is reported as failed (default 1800)")
    p.add_argument("--shared-inputs", action="store_true",
                   help="ray: every worker sees the inputs at these paths (shared "
                   "filesystem): the driver neither reads nor ships them")
    add_recipe_options(p, encoder_help="BC6H and texture block encoders: auto (default: "
                       "iblkit's GPU kernels on a real GPU, the CPU encoders on a CPU driver "
                       "such as lavapipe), gpu or cpu (as 'iblkit bake' and 'iblkit "
                       "textures'; gpu needs the preset fast, default or best)")
    p.add_argument("--preset", choices=PRESETS, default="default", help="BC7 effort")
    p.add_argument("--normal-y", choices=NORMAL_Y_CHOICES, default="keep",
                   help="flip the green channel of normal maps")
    p.add_argument("--format", choices=FORMAT_CHOICES, default="auto",
                   help="texture GPU format (as 'iblkit textures')")
    p.add_argument("--max-size", type=max_size, metavar="N",
                   help="downscale textures so the largest side is at most N")
    p.add_argument("--no-mips", action="store_true", help="textures: base level only")
    add_alpha_option(p)
    p.set_defaults(func=run)


def _ray_options(args: argparse.Namespace) -> dict[str, Any]:
    if args.executor != "ray":
        given = [o for o, v in (("--address", args.address), ("--actors", args.actors),
                                ("--gpus-per-actor", args.gpus_per_actor)) if v is not None]
        if given:
            from iblkit.errors import UsageError

            raise UsageError(", ".join(given), "needs --executor ray")
        return {}
    return {"address": args.address, "actors": args.actors,
            "gpus_per_actor": args.gpus_per_actor, "retries": args.retries,
            "item_timeout": args.item_timeout, "shared_inputs": args.shared_inputs}


def run(args: argparse.Namespace) -> int:
    from iblkit.batch import run_batch
    from iblkit.texture.encoders import GPU_PRESETS

    if args.encoder == "gpu" and args.preset not in GPU_PRESETS:  # once, not once a texture
        from iblkit.errors import UsageError

        raise UsageError(f"--preset {args.preset}", "has no GPU encoder; with --encoder gpu "
                         f"use one of {', '.join(GPU_PRESETS)}")
    out = output_folder(args.output)
    from iblkit.texture.options import TextureOptions

    texture_options = TextureOptions(preset=args.preset, normal_y=args.normal_y,
                                     format=args.format, max_size=args.max_size,
                                     mips=not args.no_mips, zstd=args.zstd,
                                     encoder=args.encoder, alpha=args.alpha)
    with _progress(args.json) as (on_items, advance):
        report = run_batch(args.spec, out, executor=args.executor, recipe=recipe_from(args),
                           texture_options=texture_options, use_cache=not args.no_cache,
                           jobs=args.jobs, progress=advance, on_items=on_items,
                           targets=args.target, **_ray_options(args))
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        for note in report.notes:
            stage.note(note)
        _table(report)
    for r in report.failed:  # one line each, as any iblkit error
        print(f"iblkit: error: {printable(r['error'])}", file=sys.stderr)
    return 1 if report.failed else 0


@contextlib.contextmanager
def _progress(quiet: bool) -> Iterator[tuple[Callable[..., None], Callable[..., None]]]:
    """One display for the whole batch: a rich bar on a terminal, else a line per item."""
    state: dict[str, Any] = {"total": 0, "done": 0, "bar": None, "task": None}
    lock = threading.Lock()

    def on_items(items: list, notes: list[str]) -> None:
        state["total"] = len(items)
        if state["bar"] is not None:
            state["bar"].update(state["task"], total=len(items))

    def advance(record: dict[str, Any]) -> None:
        with lock:
            state["done"] += 1
            name = printable(Path(record["input"]).name)
            if state["bar"] is not None:
                from rich.markup import escape

                state["bar"].update(state["task"], advance=1, description=escape(name))
            elif not (quiet or stage.is_quiet()):
                status = "failed" if record["error"] else "ok"
                stage.plain_line(f"iblkit: [{state['done']}/{state['total']}] {name} {status}")

    if quiet or stage.is_quiet() or not stage.interactive():
        yield on_items, advance
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(),
                  console=Console(file=sys.stderr), transient=True) as bar:
        state["bar"], state["task"] = bar, bar.add_task("batch", total=None)
        yield on_items, advance


def _table(report: Any) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=f"iblkit batch → {escape(printable(report.output))}")
    for col in ("input", "kind", "result", "cache", "seconds", "encoder"):
        table.add_column(col, justify="right" if col == "seconds" else "left")
    for r in report.records:
        n = len(r["outputs"])
        result = f"[red]{escape(printable(r['error']))}[/red]" if r["error"] else f"{n} file(s)"
        table.add_row(escape(printable(Path(r["input"]).name)), r["kind"], result,
                      "hit" if r["cache_hit"] else "miss", f"{r['seconds']:.2f}",
                      escape(printable(r["encoder"] or "-")))
    console = Console()
    console.print(table)
    s = report.summary()
    console.print(f"{s['ok']}/{s['items']} done, {s['failed']} failed, {s['cache_hits']} cache "
                  f"hits, {s['seconds']:.1f} s ({s['items_per_s']} items/s); report: "
                  f"{escape(printable(report.path))}")
