"""XXH3 of the BC6H blocks of real faces, every quality: diff its output across two checkouts.

For each shared map: the 256² source cube with its mip chain and a 128² 8-mip prefiltered cube
(built on the device, by kernels the comparison does not touch), each encoded whole and mip 0
alone. Run it on both checkouts on the same device and compare the lines::

    python -m benchmarks.bc6h_hashes > a.txt   # in each checkout, then: diff a.txt b.txt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import xxhash

from benchmarks.shared_data import HDRI

_MAPS = HDRI


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default="blender_courtyard,blender_interior,blender_studio")
    ap.add_argument("--data", type=Path, default=_MAPS)
    args = ap.parse_args(argv)
    from iblkit.codecs.bc6h import QUALITY, encode_bc6h
    from iblkit.gpu import get_context
    from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
    from iblkit.ibl.prefilter import PrefilterConfig, prefilter
    from iblkit.io.hdr import load_hdr

    ctx = get_context()
    print(f"# {ctx.info.label}")
    for name in args.maps.split(","):
        img = load_hdr(args.data / f"{name}.exr")
        cube = equirect_to_cube(ctx, img.pixels, 256).texture
        generate_cube_mips(ctx, cube)
        spec = prefilter(ctx, cube, PrefilterConfig(size=128, mip_count=8, samples=256))
        for kind, tex in (("cube", cube), ("prefiltered", spec)):
            for quality in QUALITY:
                whole = xxhash.xxh3_64()
                for level in encode_bc6h(ctx, tex, quality=quality).read_levels(ctx):
                    whole.update(level)
                mip0 = encode_bc6h(ctx, tex, quality=quality, mips=[0]).read_levels(ctx)[0]
                print(name, kind, quality, whole.hexdigest(), xxhash.xxh3_64(mip0).hexdigest(),
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
