"""The bake folder: cache entries placed as products, ``manifest.json`` written last."""

from __future__ import annotations

from pathlib import Path

from iblkit.atomic import atomic_place, atomic_write_bytes
from iblkit.cache import content_hash
from iblkit.ibl.manifest import MANIFEST_NAME, Manifest, invalidate_manifest
from iblkit.timing import current as current_clock
from iblkit.timing import section


def output_name(product: str) -> str:
    return f"{product}.bin" if product == "alias_table" else f"{product}.ktx2"


def place_outputs(files: dict[str, Path], manifest: Manifest, output_dir: str | Path | None
                  ) -> tuple[dict[str, Path], Path | None]:
    """Copy the products into ``output_dir`` (if any) and write its manifest.

    Returns the products' paths (the cache entries without ``output_dir``) and the manifest's.
    """
    if output_dir is None:
        stamp_wall(manifest)
        return dict(files), None
    out = Path(output_dir)
    manifest_path = out / MANIFEST_NAME
    # an old manifest must not survive beside new products: drop it before replacing any
    # (a bake killed midway then leaves no manifest, i.e. "incomplete")
    invalidate_manifest(manifest_path)
    paths = {}
    with section("outputs"):
        for name, p in files.items():
            target = out / output_name(name)
            atomic_place(p, target)  # a reflink where the filesystem has them, else a copy
            paths[name] = target
    # the hashes were taken from the cache entries these are copies of
    for name, entry in manifest.products.items():
        entry.file = paths[name].name
        entry.xxh3_128 = entry.xxh3_128 or content_hash(paths[name])
    stamp_wall(manifest)
    # the manifest goes last: its presence means every product beside it is complete
    atomic_write_bytes(manifest_path, manifest.to_json())
    return paths, manifest_path


def stamp_wall(manifest: Manifest) -> None:
    """Final wall stages and total (up to the manifest write) from the active clock."""
    clock = current_clock()
    if clock is None:
        return
    t = manifest.timings
    t.wall = dict(clock.ms)
    t.total_wall = round(clock.elapsed_ms(), 3)
    t.unattributed = round(t.total_wall - sum(clock.ms.values()), 3)
