"""Run inside a private network namespace (only ``lo``) by tests/test_batch_ray.py: start a
2-CPU Ray head on 127.0.0.1, run the batch scenarios against it by address, stop it.

``python ray_scenarios.py WORK`` reads WORK/plan.json and writes WORK/results.json. Every
step has a timeout; the cluster is stopped in ``finally`` (and the namespace's processes die
with it anyway: the caller runs this in its own PID namespace).
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

PORT = 6399
ADDRESS = f"127.0.0.1:{PORT}"
BIN = Path(sys.executable).parent


def sh(*args: str, env: dict, timeout: float) -> dict:
    t0 = time.monotonic()
    try:
        p = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:
        rc, out, err = "timeout", str(exc.stdout or ""), str(exc.stderr or "")
    return {"rc": rc, "stdout": out[-20000:], "stderr": err[-4000:],
            "seconds": round(time.monotonic() - t0, 2)}


def node_address(env: dict) -> str:
    code = (f"import ray; ray.init(address={ADDRESS!r}, logging_level='ERROR'); "
            "print(ray.nodes()[0]['NodeManagerAddress']); ray.shutdown()")
    r = sh(sys.executable, "-c", code, env=env, timeout=60)
    return r["stdout"].strip().splitlines()[-1] if r["rc"] == 0 else f"error: {r['stderr']}"


def main(work: Path) -> None:
    plan = json.loads((work / "plan.json").read_text())
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32),
           "IBLKIT_CACHE_DIR": str(work / "ray-cache"), "RAY_USAGE_STATS_ENABLED": "0",
           # the first env and the first texture item SIGKILL their worker once
           "IBLKIT_BATCH_KILL_ONCE": f"env={work / 'killed-env'},"
                                     f"texture={work / 'killed-texture'}"}
    results: dict = {}
    batch = [str(BIN / "iblkit"), "batch", plan["library"], "--executor", "ray",
             "--address", ADDRESS, "-q", "--json", *plan["flags"]]
    try:
        results["start"] = sh(str(BIN / "ray"), "start", "--head", f"--port={PORT}",
                              "--num-cpus=2", "--num-gpus=0", "--include-dashboard=false",
                              "--disable-usage-stats", f"--temp-dir={work / 'ray-tmp'}",
                              env=env, timeout=120)
        if results["start"]["rc"] != 0:
            return
        results["node_address"] = node_address(env)
        if results["node_address"] != "127.0.0.1":
            return  # never run anything on a cluster that is not on loopback
        # workers are killed mid-item; --no-cache keeps the shared cache cold for the next
        results["killed"] = sh(*batch, "-o", str(work / "out-killed"), "--no-cache",
                               env=env, timeout=240)
        # two batches at once, sharing the (cold) cache folder of the workers
        with ThreadPoolExecutor(2) as pool:
            # the second also trusts the shared filesystem: the driver ships no input
            runs = [pool.submit(sh, *batch, "-o", str(work / f"out-shared{k}"), *extra,
                                env=env, timeout=240)
                    for k, extra in ((1, ()), (2, ("--shared-inputs",)))]
            results["shared"] = [r.result() for r in runs]
        # an item that cannot finish in time (as on a vanished node) is reported, not awaited
        listed = work / "timeout.txt"
        listed.write_text(f"{plan['library']}/sky00.exr\n{plan['library']}/mat00_basecolor.png\n")
        results["timeout"] = sh(*batch[:2], str(listed), *batch[3:], "-o", str(work / "out-t"),
                                "--no-cache", "--item-timeout", "0.5", env=env, timeout=120)
    finally:
        results["stop"] = sh(str(BIN / "ray"), "stop", "--force", env=env, timeout=60)
        (work / "results.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
