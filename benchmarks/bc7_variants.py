"""GPU time of BC7 kernel variants (WGSL files), alternated in one process.

    python3 benchmarks/bc7_variants.py SIZES QUALITIES RUNS LIMIT_S FILE...

SIZES and QUALITIES are comma-separated. The chain is the bc7-gpu workload's (the shared base
colour tiled to size², with its mips). Each variant's pipeline is compiled, then warmed for 1 s
per case, then RUNS rounds alternate the variants; each encode records its dispatches `rep`
times in one submission (about 60 ms of GPU work, as the harness's ``passes=auto``), timed by
timestamp queries: a chain's GPU ms is the median over its repeats, a variant's the median over
the rounds. Every variant's bytes are hashed (equal hashes: the same bytes). A FILE may carry
preset overrides for its runs, ``path@knob=value;knob=value`` (integers; ``slack`` a float).
Exits 124, saying so, once LIMIT_S seconds have passed. (The harness times one tree against one
base; this times any number of kernel texts under one tree's host code.)
"""

from __future__ import annotations

import hashlib
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repository: benchmarks

from benchmarks.workloads.gpu_textures import chain
from iblkit.codecs import bc7_gpu
from iblkit.gpu import PassTimer, get_context, kernels

SUBMISSION_MS = 60.0  # GPU work per timed submission


def overrides(variant: str) -> dict[str, Any]:
    """The preset knobs a variant sets (after its ``@``)."""
    knobs: dict[str, Any] = {}
    if "@" in variant:
        for pair in variant.split("@", 1)[1].split(";"):
            key, value = pair.split("=")
            knobs[key] = float(value) if key == "slack" else int(value)
    return knobs


def sm_clock() -> str:
    """The GPU's SM clock now (nvidia-smi), else "-"."""
    if shutil.which("nvidia-smi") is None:
        return "-"
    query = ["nvidia-smi", "--query-gpu=clocks.sm", "--format=csv,noheader"]
    return subprocess.run(query, capture_output=True, text=True).stdout.strip()


class Variants:
    """Kernel texts by variant, each with its own compiled pipelines."""

    def __init__(self, variants: list[str]) -> None:
        self.ctx = get_context()
        self.shipped = kernels.shader_source
        self.texts = {v: self._text(v.split("@", 1)[0]) for v in variants}
        self.pipelines: dict[str, dict] = {}
        self.one_pass = bc7_gpu.record_pass

    def _text(self, path: str) -> str:
        source = Path(path).read_text()
        return re.sub(r"^//!include (\w+)$", lambda m: self.shipped(m.group(1)), source,
                      flags=re.M)

    def encode(self, variant: str, quality: str, levels: list, rep: int = 1) -> tuple[bytes, float]:
        """One chain's blocks and GPU ms (the median over its `rep` recorded repeats)."""
        text = self.texts[variant]
        kernels.shader_source = lambda name: text if name == "bc7_encode" else self.shipped(name)
        self.ctx._pipelines = self.pipelines.setdefault(variant, {})
        timer = PassTimer(self.ctx, capacity=2048)
        one_pass = self.one_pass

        def record(enc, pipeline, group, workgroups, *, timer=None, name="", **kw):
            for i in range(rep):
                one_pass(enc, pipeline, group, workgroups, timer=timer, name=f"{name}#{i}", **kw)

        saved = bc7_gpu.GPU_QUALITY[quality]
        bc7_gpu.record_pass = record
        bc7_gpu.GPU_QUALITY[quality] = {**saved, **overrides(variant)}
        try:
            blocks = bc7_gpu.encode_bc7_levels(self.ctx, levels, quality=quality, timer=timer)
        finally:
            bc7_gpu.record_pass = one_pass
            bc7_gpu.GPU_QUALITY[quality] = saved
            kernels.shader_source = self.shipped
        by_repeat: dict[int, float] = {}
        for name, ms in timer.results().items():
            i = int(name.rsplit("#", 1)[1])
            by_repeat[i] = by_repeat.get(i, 0.0) + ms
        return b"".join(blocks), statistics.median(by_repeat.values())


def main(argv: list[str]) -> int:
    sizes = [int(s) for s in argv[0].split(",")]
    qualities = argv[1].split(",")
    runs = int(argv[2])
    limit_s = float(argv[3])
    deadline = time.monotonic() + limit_s
    variants = argv[4:]
    v = Variants(variants)
    print(v.ctx.info.label, flush=True)

    def in_time() -> bool:
        if time.monotonic() <= deadline:
            return True
        print(f"bc7_variants: TIMED OUT after {limit_s:g} s", flush=True)
        return False

    for size in sizes:
        levels = chain(size)
        mtexel = sum(lv.shape[0] * lv.shape[1] for lv in levels) / 1e6
        for q in qualities:
            rep = {}
            for var in variants:
                v.encode(var, q, levels)  # (compiles: the second encode is the first warm one)
                warm_until = time.monotonic() + 1.0
                _, ms = v.encode(var, q, levels)
                while time.monotonic() < warm_until:
                    _, ms = v.encode(var, q, levels)
                rep[var] = max(1, min(64, int(SUBMISSION_MS // max(ms, 0.01))))
                print(f"  warm {size} {q} {Path(var).name}: {ms:.3f} ms", flush=True)
                if not in_time():
                    return 124
            times: dict[str, list[float]] = {var: [] for var in variants}
            hashes: dict[str, str] = {}
            for _ in range(runs):
                for var in variants:
                    blocks, ms = v.encode(var, q, levels, rep[var])
                    times[var].append(ms)
                    digest = hashlib.sha256(blocks).hexdigest()[:12]
                    if hashes.setdefault(var, digest) != digest:
                        print(f"bc7_variants: {var}: two encodes of one chain differ", flush=True)
                        return 1
                    if not in_time():
                        return 124
            first = statistics.median(times[variants[0]])
            for var in variants:
                med = statistics.median(times[var])
                print(f"{size} {q:8s} {Path(var).name:24s} {med:9.3f} ms "
                      f"(min {min(times[var]):.3f}) {mtexel / med:7.3f} Gtexel/s "
                      f"x{first / med:5.3f}  rep {rep[var]}  {hashes[var]}", flush=True)
            print(f"  (SM clock after: {sm_clock()})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
