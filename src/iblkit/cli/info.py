"""`iblkit info FILE.ktx2 [--json]`: validate a KTX2 file and summarise what it holds."""

from __future__ import annotations

import argparse
import json

from iblkit.io.ktx2 import describe, read_ktx2


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``info`` subcommand to the CLI's subparsers."""
    parser = subparsers.add_parser(
        "info",
        help="validate a KTX2 file and print its format, size, levels, DFD and key/values",
        description="Read FILE strictly (any KTX2 rule it breaks is an error) and summarise it.",
    )
    parser.add_argument("file", help="KTX2 file to inspect")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=run)


def _human(summary: dict) -> str:
    dfd = summary["dfd"]
    kind = "cubemap, 6 faces" if summary["cubemap"] else "2-D"
    lines = [
        f"file              {summary['file']}",
        f"format            {summary['format']} (vkFormat {summary['vkFormat']}, "
        f"wgpu {summary['wgpuFormat']})",
        f"size              {summary['width']} x {summary['height']}, {kind}",
        f"levels            {summary['levelCount']}",
        f"supercompression  {summary['supercompression']}",
        f"dfd               {dfd['colorModel']}, transfer {dfd['transfer']}, primaries "
        f"{dfd['primaries']}, {len(dfd['samples'])} sample(s)",
        "",
        f"{'level':>5}  {'size':>11}  {'bytes':>10}  {'offset':>10}  {'stored':>10}",
    ]
    for lv in summary["levels"]:
        size = f"{lv['width']}x{lv['height']}"
        lines.append(
            f"{lv['level']:>5}  {size:>11}  {lv['bytes']:>10}  {lv.get('offset', '-'):>10}  "
            f"{lv.get('length', '-'):>10}"
        )
    if summary["keyValues"]:
        lines.append("")
        width = max(len(k) for k in summary["keyValues"])
        lines += [f"{k:<{width}}  {v}" for k, v in summary["keyValues"].items()]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the summary of ``args.file`` (JSON with ``args.json``); IblkitError propagates."""
    summary = {"file": str(args.file), **describe(read_ktx2(args.file))}
    print(json.dumps(summary, indent=2) if args.json else _human(summary))
    return 0
