"""Run inside a private network namespace (only ``lo``) by tests/test_batch_ray.py: start a
2-CPU Ray head on 127.0.0.1, run the batch scenarios against it by address, stop it. The
GPU-texture scenarios run textures in chunks on the actors (--encoder gpu, lavapipe), once
with an actor SIGKILLed mid-chunk. The node-loss scenario adds a second node in a PID
namespace of its own and SIGKILLs all of it mid-batch (a node that disappears); the last two
each start a fresh head and SIGKILL its gcs_server and raylet, or its gcs_server alone,
mid-batch (a head that disappears).

``python ray_scenarios.py WORK`` reads WORK/plan.json and writes WORK/results.json. Every
step has a timeout; the cluster is stopped in ``finally`` (and the namespace's processes die
with it anyway: the caller runs this in its own PID namespace).
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

PORT = 6399
ADDRESS = f"127.0.0.1:{PORT}"
BIN = Path(sys.executable).parent
#: Ray's GCS declares a node dead after this many missed 1 s health checks (default 5 of
#: 3 s): the node-loss scenario waits for that, so keep it short but not hair-trigger on a
#: busy 2-core machine.
HEALTH = {"RAY_health_check_period_ms": "1000", "RAY_health_check_timeout_ms": "3000",
          "RAY_health_check_failure_threshold": "4"}


def sh(*args: str, env: dict, timeout: float) -> dict:
    t0 = time.monotonic()
    try:
        p = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:
        rc, out, err = "timeout", str(exc.stdout or ""), str(exc.stderr or "")
    return {"rc": rc, "stdout": out[-20000:], "stderr": err[-4000:],
            "seconds": round(time.monotonic() - t0, 2)}


def joined(node: subprocess.Popen, log: Path, timeout: float) -> bool:
    """Whether ``ray start`` says the node runs (it does once the GCS has registered it)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and node.poll() is None:
        if b"Ray runtime started." in log.read_bytes():
            return True
        time.sleep(0.1)
    return False


def node_loss(work: Path, plan: dict, env: dict, batch: list[str]) -> dict:
    """A second node joins (2 CPUs and 1 GPU, declared: the bake actor can live only there;
    textures spill onto it once the head's 2 CPUs are busy) in a PID namespace of its own;
    once a bake and a texture are held mid-item on it (the IBLKIT_BATCH_HOLD_ONCE hook, in
    its environment only), the namespace is SIGKILLed (every process of the node at once)
    and the batch must end on its own."""
    held = {k: work / f"held-{k}" for k in ("env", "texture")}
    node_env = {**env, "IBLKIT_BATCH_HOLD_ONCE": ",".join(f"{k}={p}" for k, p in held.items())}
    node_env.pop("IBLKIT_BATCH_KILL_ONCE")
    result: dict = {"held": []}
    with open(work / "node2.log", "wb") as log:
        node = subprocess.Popen(["unshare", "-p", "-m", "-f", "--mount-proc", "--kill-child",
                                 str(BIN / "ray"), "start", f"--address={ADDRESS}",
                                 "--num-cpus=2", "--num-gpus=1", "--block"],
                                env=node_env, stdout=log, stderr=subprocess.STDOUT)
    try:
        t_join = time.monotonic()
        if not joined(node, work / "node2.log", timeout=60):
            return {**result, "rc": "second node did not join"}
        result["join_seconds"] = round(time.monotonic() - t_join, 2)
        listed = work / "node-loss.txt"
        listed.write_text("".join(f"{plan['library']}/{n}\n" for n in plan["node_loss_items"]))
        t0 = time.monotonic()
        # --encoder cpu: with `auto` and the GPU this node declares, the textures would go to
        # the GPU actors, which only this node can hold; this scenario wants them retried as
        # CPU tasks on the head (chunks no node left can hold: tests/test_ray_faults.py)
        run = subprocess.Popen([*batch[:2], str(listed), *batch[3:], "-o",
                                str(work / "out-node"), "--no-cache", "--encoder", "cpu"],
                               env=env, text=True, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
        while time.monotonic() - t0 < 90 and run.poll() is None and not all(
                p.exists() for p in held.values()):
            time.sleep(0.1)
        result["held"] = sorted(k for k, p in held.items() if p.exists())
        result["held_after"] = round(time.monotonic() - t0, 2)
        node.kill()  # unshare --kill-child: the node's init, so every process of it, dies
        node.wait()
        _collect(run, result, time.monotonic())
        result["seconds"] = round(time.monotonic() - t0, 2)
        return result
    finally:
        node.kill()
        node.wait()


def head_pids(temp_dir: Path) -> dict[str, list[int]]:
    """The pids of the gcs_server and raylet processes of the head started with
    ``--temp-dir=temp_dir`` (their command lines name its session folder)."""
    found: dict[str, list[int]] = {"gcs_server": [], "raylet": []}
    for proc in Path("/proc").iterdir():
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        name = Path(argv[0].decode(errors="replace")).name if argv else ""
        if name in found and str(temp_dir).encode() in b" ".join(argv):
            found[name].append(int(proc.name))
    return found


def head_loss(work: Path, plan: dict, env: dict, batch: list[str], tag: str,
              kill: tuple[str, ...]) -> dict:
    """A fresh 3-CPU head whose workers hold the first bake and the first texture
    (IBLKIT_BATCH_HOLD_ONCE, in the head's environment only); once both are held and the
    other textures are placed in WORK/out-TAG, the head's ``kill`` processes (gcs_server,
    raylet) are SIGKILLed and the batch (a driver on the head, as ``iblkit batch --address``
    runs) must end on its own. With the raylet left alive, the driver is as one on a worker
    node whose head machine vanished: only the GCS stops answering."""
    held = {k: work / f"{tag}-held-{k}" for k in ("env", "texture")}
    temp_dir = work / f"rt-{tag}"  # short: Ray's socket paths under it must fit 107 bytes
    head_env = {**env, "IBLKIT_BATCH_HOLD_ONCE": ",".join(f"{k}={p}" for k, p in held.items())}
    head_env.pop("IBLKIT_BATCH_KILL_ONCE")
    result: dict = {"held": [], "start": sh(
        str(BIN / "ray"), "start", "--head", f"--port={PORT}", "--num-cpus=3", "--num-gpus=0",
        "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp_dir}",
        env=head_env, timeout=120)}
    if result["start"]["rc"] != 0:
        return {**result, "rc": "head did not start"}
    result["pids"] = pids = head_pids(temp_dir)
    if not (pids["gcs_server"] and pids["raylet"]):
        return {**result, "rc": "head processes not found"}
    listed = work / f"{tag}-loss.txt"
    items = plan["head_loss_items"]
    listed.write_text("".join(f"{plan['library']}/{n}\n" for n in items))
    out = work / f"out-{tag}"
    textures = sum(not n.endswith(".exr") for n in items)
    t0 = time.monotonic()
    run = subprocess.Popen([*batch[:2], str(listed), *batch[3:], "-o", str(out), "--no-cache"],
                           env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    def placed() -> list[str]:
        return sorted(p.name for p in (out / "textures").glob("*.ktx2"))

    # every texture but the held one finishes first: those must stay placed
    while time.monotonic() - t0 < 90 and run.poll() is None and not (
            all(p.exists() for p in held.values()) and len(placed()) == textures - 1):
        time.sleep(0.1)
    result["held"] = sorted(k for k, p in held.items() if p.exists())
    result["placed_before_kill"] = placed()
    for name in kill:
        for pid in pids[name]:
            os.kill(pid, signal.SIGKILL)
    _collect(run, result, time.monotonic())
    return result


def _collect(run: subprocess.Popen, result: dict, t_kill: float) -> None:
    """Wait (at most 120 s) for the batch run after the kill and record how it ended."""
    try:
        stdout, stderr = run.communicate(timeout=120)
        rc = run.returncode
    except subprocess.TimeoutExpired:
        run.kill()
        stdout, stderr = run.communicate()
        rc = "timeout"
    result.update(rc=rc, stdout=stdout[-20000:], stderr=stderr[-4000:],
                  seconds_after_kill=round(time.monotonic() - t_kill, 2))


def gpu_textures(work: Path, plan: dict, env: dict, batch: list[str], results: dict) -> None:
    """Textures on the GPU encoders (lavapipe here): in chunks on two actors, each sharing
    one batcher; then again with the texture kill hook re-armed (its marker removed: the
    workers read the hook from the head's environment), so the first texture to stage its
    outputs SIGKILLs its actor mid-chunk and the chunk is re-run on a fresh actor."""
    run = [*batch[:2], plan["gpu_library"], *batch[3:], "--encoder", "gpu", "--preset", "fast",
           "--no-cache", "--actors", "2"]
    results["gpu"] = sh(*run, "-o", str(work / "out-gpu"), env=env, timeout=240)
    marker = work / "killed-texture"
    marker.unlink(missing_ok=True)
    results["gpu_killed"] = sh(*run, "-o", str(work / "out-gpu-killed"), env=env, timeout=240)
    results["gpu_killed"]["killed"] = marker.exists()


def node_address(env: dict) -> str:
    code = (f"import ray; ray.init(address={ADDRESS!r}, logging_level='ERROR'); "
            "print(ray.nodes()[0]['NodeManagerAddress']); ray.shutdown()")
    r = sh(sys.executable, "-c", code, env=env, timeout=60)
    return r["stdout"].strip().splitlines()[-1] if r["rc"] == 0 else f"error: {r['stderr']}"


def main(work: Path) -> None:
    plan = json.loads((work / "plan.json").read_text())
    env = {**os.environ, **HEALTH, "RAY_AUTH_TOKEN": secrets.token_hex(32),
           "IBLKIT_CACHE_DIR": str(work / "ray-cache"), "RAY_USAGE_STATS_ENABLED": "0",
           # the first env and the first texture item SIGKILL their worker once
           "IBLKIT_BATCH_KILL_ONCE": f"env={work / 'killed-env'},"
                                     f"texture={work / 'killed-texture'}",
           # the timeout scenario's bake is held past its deadline (HOLD_S) once its marker
           # is removed: a tiny bake may otherwise finish inside 0.5 s
           "IBLKIT_BATCH_HOLD_ONCE": f"env={work / 'held-timeout'}"}
    (work / "held-timeout").touch()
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
        (work / "held-timeout").unlink()  # its bake now holds (killed at the deadline)
        results["timeout"] = sh(*batch[:2], str(listed), *batch[3:], "-o", str(work / "out-t"),
                                "--no-cache", "--item-timeout", "0.5", env=env, timeout=120)
        gpu_textures(work, plan, env, batch, results)
        results["node_loss"] = node_loss(work, plan, env, batch)
        # each head-loss scenario destroys its cluster: a fresh one each, last
        for tag, kill in (("head", ("gcs_server", "raylet")), ("gcs", ("gcs_server",))):
            results[f"stop_before_{tag}"] = sh(str(BIN / "ray"), "stop", "--force", env=env,
                                               timeout=60)
            results[f"{tag}_loss"] = head_loss(work, plan, env, batch, tag, kill)
    finally:
        results["stop"] = sh(str(BIN / "ray"), "stop", "--force", env=env, timeout=60)
        (work / "results.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
