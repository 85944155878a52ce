"""What opening the GPU costs, per step and per optional feature: fresh processes, alternated.

    python benchmarks/bench_device_open.py [--runs 5] [--time-limit 300]

Each measure runs in its own fresh process (the instance, adapters and device are per
process), the measures alternating run by run; medians and (min–max) in ms:

- ``request``: wgpu's ``request_adapter`` ("high-performance"), which ``get_context`` takes
  when the answer is a GPU, against ``enumerate``: every adapter's Python object (what it did
  before, and still does for an adapter name or a CPU answer). Both include the instance's
  creation; the backend import is before the clock.
- ``device: <feature>``: ``request_device`` with that one optional feature (``none``: without
  any, ``iblkit``: the set iblkit asks for, ``+shader-f16``: that set and the unused
  ``shader-f16``), the limits raised as iblkit raises them.

``--time-limit`` (s, all of it): a run that would not fit ends the script with what was
measured and a TIMED OUT line (exit 2).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

_CHILD = r"""
import json, sys, time
from iblkit.gpu import device
mode = sys.argv[1]
gpu = device._wgpu(None, False, {})
t0 = time.perf_counter()
if mode == "request":
    gpu.request_adapter_sync(power_preference="high-performance")
    print(json.dumps({"ms": (time.perf_counter() - t0) * 1e3})); sys.exit()
adapters = gpu.enumerate_adapters_sync()
ms = (time.perf_counter() - t0) * 1e3
if mode == "enumerate":
    print(json.dumps({"ms": ms, "adapters": len(adapters)})); sys.exit()
a = device._pick(adapters, None)
have = set(a.features)
wanted = {"none": [], "iblkit": list(device.OPTIONAL_FEATURES),
          "+shader-f16": [*device.OPTIONAL_FEATURES, "shader-f16"]}.get(mode, [mode])
feats = sorted(f for f in wanted if f in have)
limits = dict(a.limits)
req = {k: limits[k] for k in device._RAISED_LIMITS if k in limits}
t1 = time.perf_counter()
a.request_device_sync(required_features=feats, required_limits=req)
print(json.dumps({"ms": (time.perf_counter() - t1) * 1e3, "features": feats,
                  "adapter": device._info_of(a).label}))
"""
FEATURES = ("texture-compression-bc", "timestamp-query", "shader-f16", "float32-filterable",
            "texture-format16bit-norm")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=300.0)
    args = ap.parse_args()
    modes = ["request", "enumerate", "none", "iblkit", "+shader-f16", *FEATURES]
    got: dict[str, list[float]] = {m: [] for m in modes}
    notes: dict[str, str] = {}
    deadline = time.monotonic() + args.time_limit
    timed_out = False
    for _ in range(args.runs):
        for mode in modes:
            left = deadline - time.monotonic()
            if left <= 1:
                timed_out = True
                break
            try:
                out = subprocess.run([sys.executable, "-c", _CHILD, mode], capture_output=True,
                                     text=True, timeout=left, check=True)
            except subprocess.TimeoutExpired:
                timed_out = True
                break
            except subprocess.CalledProcessError as exc:
                print(f"{mode}: failed: {exc.stderr.strip().splitlines()[-1:]}")
                return 1
            rec = json.loads(out.stdout.strip().splitlines()[-1])
            got[mode].append(rec["ms"])
            if "adapter" in rec:
                notes["adapter"] = rec["adapter"]
            if mode == "enumerate":
                notes["adapters"] = str(rec["adapters"])
            if rec.get("features") is not None and mode not in FEATURES:
                notes[mode] = ",".join(rec["features"]) or "-"
        if timed_out:
            break
    print(f"adapter: {notes.get('adapter', '?')}; adapters listed: {notes.get('adapters', '?')}")
    print("| measure | runs | median ms | (min–max) | features asked for |")
    print("|---|---|---|---|---|")
    for mode, v in got.items():
        if v:
            label = mode if mode in ("request", "enumerate") else f"device: {mode}"
            feats = notes.get(mode, mode if mode in FEATURES else "")
            print(f"| {label} | {len(v)} | {statistics.median(v):.1f} | "
                  f"({min(v):.1f}–{max(v):.1f}) | {feats} |")
    if timed_out:
        print("TIMED OUT: the runs above are all that fitted in --time-limit")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
