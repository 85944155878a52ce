"""``iblkit gpu``: the adapter iblkit would use, its features and limits."""

from __future__ import annotations

import argparse
import json

from iblkit.gpu import OPTIONAL_FEATURES, get_context, list_adapters

_SHOWN_LIMITS = (
    "max-texture-dimension-2d",
    "max-texture-array-layers",
    "max-buffer-size",
    "max-storage-buffer-binding-size",
    "max-compute-workgroups-per-dimension",
    "max-compute-invocations-per-workgroup",
    "max-compute-workgroup-storage-size",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "gpu", help="report the GPU adapter, backend, driver, features and limits",
        description="Report the adapter iblkit would use (chosen by --adapter or "
        "$IBLKIT_ADAPTER, else the best one), its backend and driver, the optional features "
        "iblkit uses and the limits that bound the bake sizes.")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--all", action="store_true", help="also list every adapter wgpu can see")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # listing first: the process's wgpu instance then has every backend, OpenGL included
    adapters = [a.to_dict() for a in list_adapters()] if args.all else None
    ctx = get_context()
    report = ctx.describe()
    if adapters is not None:
        report["adapters"] = adapters
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    info = ctx.info
    table = Table(title="iblkit GPU", show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    table.add_row("adapter", info.name)
    table.add_row("vendor", info.vendor or "-")
    table.add_row("backend", info.backend)
    table.add_row("type", info.adapter_type)
    table.add_row("driver", info.driver)
    for feat in OPTIONAL_FEATURES:
        table.add_row(feat, "yes" if ctx.has(feat) else "no (slower or decoded fallback)")
    for name in _SHOWN_LIMITS:
        if name in ctx.limits:
            table.add_row(name, f"{ctx.limits[name]:,}")
    if args.all:
        for a in report["adapters"]:
            table.add_row("seen", f"{a['name']} ({a['backend']}, {a['adapter_type']})")
    Console().print(table)
    return 0
