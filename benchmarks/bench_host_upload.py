"""The bake's host stages before the GPU work on a large map: the HDR load (decode and the
negative/NaN/Inf pass) and the equirect's upload, each in a fresh process.

    python benchmarks/bench_host_upload.py [--width 8192] [--repeat 5] [--base SRC]
        [--json FILE]

The input is the shared sunrise map upsampled to WIDTH×WIDTH/2 and written once as a
half-float ZIP EXR (the bake-8k input). Each repetition runs one child per source tree,
alternating (``--base``: another checkout's ``src`` to compare with, e.g. from ``git
archive``), and reports the medians of wall and process-CPU time for ``load_hdr`` and
``_upload_equirect`` and the child's peak RSS. Exits 1 when a child fails.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script

CHILD = """
import json, resource, sys, time
from pathlib import Path
from iblkit.gpu import get_context
from iblkit.ibl import cubemap
from iblkit.io import hdr
ctx = get_context()
t, c = time.perf_counter(), time.process_time()
img = hdr.load_hdr(Path(sys.argv[1]), keep_half=True)
load = (time.perf_counter() - t, time.process_time() - c)
t, c = time.perf_counter(), time.process_time()
tex, _ = cubemap._upload_equirect(ctx, img.pixels)
upload = (time.perf_counter() - t, time.process_time() - c)
ctx.queue.submit([])
print(json.dumps({"load": load, "upload": upload,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def prepare(width: int, folder: Path) -> Path:
    import numpy as np
    import OpenEXR

    from benchmarks.api import data_dir
    from benchmarks.workloads.bake import upsample

    with OpenEXR.File(str(data_dir() / "hdri" / "blender_sunrise.exr")) as f:
        rgb = np.asarray(f.channels()["RGB"].pixels, dtype=np.float32)
    big = upsample(rgb, width // rgb.shape[1]).astype(np.float16)
    path = folder / f"sunrise_{width}.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": big}) as f:
        f.write(str(path))
    return path


def child(src: Path, exr: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(src), *filter(None, [os.environ.get("PYTHONPATH")])])}
    done = subprocess.run([sys.executable, "-c", CHILD, str(exr)], capture_output=True,
                          text=True, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"bench_host_upload: child with {src} failed: "
                         f"{done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    if sys.argv[1:2] == ["--prepare-only"]:
        print(prepare(int(sys.argv[2]), Path(sys.argv[3])))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=8192)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--base", type=Path, help="another checkout's src to alternate with")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    trees = {"after": ROOT / "src", **({"base": args.base} if args.base else {})}
    runs: dict[str, list[dict]] = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        # prepared in a child: a forked child starts with this process's resident size as
        # its peak RSS, so the big arrays must never live here
        made = subprocess.run([sys.executable, __file__, "--prepare-only", str(args.width),
                               tmp], capture_output=True, text=True, check=False)
        if made.returncode != 0:
            raise SystemExit(f"bench_host_upload: preparing the input failed: {made.stderr}")
        exr = Path(made.stdout.strip())
        for _ in range(args.repeat):
            for name, src in trees.items():
                runs[name].append(child(src, exr))
    out = {}
    for name, rs in runs.items():
        med = {f"{stage}_{kind}_s": round(statistics.median(r[stage][i] for r in rs), 3)
               for stage in ("load", "upload") for i, kind in enumerate(("wall", "cpu"))}
        out[name] = {**med, "rss_mb": round(statistics.median(r["rss_mb"] for r in rs)),
                     "upload_wall_range_s": [round(min(r["upload"][0] for r in rs), 3),
                                             round(max(r["upload"][0] for r in rs), 3)]}
        print(f"{name}: {out[name]}")
    out["load_average_end"] = os.getloadavg()
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
