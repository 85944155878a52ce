"""The Ray executor: bakes in a pool of actors (one wgpu device and its compiled pipelines
each, a fraction of a GPU each so several can share a card; lavapipe on CPU-only nodes),
textures as tasks of one CPU each.

A worker or actor that dies mid-item is retried by Ray (``retries`` times); the item's
outputs are staged and renamed into place only when complete (:mod:`~iblkit.batch.work`),
so a retry leaves the same bytes as a run without the kill. An item still unfinished after
``item_timeout`` seconds (a node that vanished, a hung driver) is reported as failed and its
worker released; the batch never waits forever.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from iblkit.batch.work import Task, output_rel, place_files, run_task
from iblkit.cache import content_hash
from iblkit.errors import IblkitError, UsageError
from iblkit.text import printable

#: How often the driver looks at deadlines while waiting for results (seconds).
POLL_S = 0.5
#: Texture tasks in flight per CPU of the cluster: enough to keep every CPU busy while
#: bounding what the driver has put in the object store.
TASKS_PER_CPU = 2


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise UsageError("--executor ray", "Ray is not installed; pip install 'iblkit[ray]'"
                         ) from exc
    return ray


def _fetcher(ray: Any, refs: list[Any]) -> Callable[[], bytes] | None:
    # the ref travels inside a list, so Ray does not fetch it unless the worker asks
    return (lambda: ray.get(refs[0])) if refs else None


class _Baker:
    """A bake actor: its process keeps one device and its pipelines for every item."""

    def run(self, task: Task, refs: list[Any]) -> dict[str, Any]:
        import ray

        return run_task(task, _fetcher(ray, refs))


def _texture(task: Task, refs: list[Any]) -> dict[str, Any]:
    import ray

    return run_task(task, _fetcher(ray, refs))


def _failed(task: Task, why: str) -> dict[str, Any]:
    """The record of an item that never returned one."""
    record = run_task(replace(task, item=replace(task.item, error=why)))["record"]
    record["node"] = None
    return record


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return printable(f"{type(exc).__name__}: {text[0] if text else ''}")[:300]


def run_ray(
    tasks: Sequence[Task],
    done: Callable[[int, dict[str, Any]], None],
    *,
    address: str | None = None,
    actors: int | None = None,
    gpus_per_actor: float | None = None,
    retries: int = 2,
    item_timeout: float = 1800.0,
    shared_inputs: bool = False,
) -> None:
    """Run every task on the Ray cluster at ``address``; ``done(index, record)`` as each
    finishes. Connects (or starts a local Ray when no address is known) and disconnects.

    ``shared_inputs``: every worker sees the inputs at the driver's paths, so the driver
    neither reads nor ships them (it would otherwise read the whole library once)."""
    ray = _import_ray()
    if retries < 0 or item_timeout <= 0:
        raise UsageError("--retries/--item-timeout", "must be >= 0 and > 0")
    # Ray's error printer writes to stdout (e.g. "worker died"): keep stdout for --json
    with contextlib.redirect_stdout(sys.stderr):
        _run_ray(ray, tasks, done, address, actors, gpus_per_actor, retries, item_timeout,
                 shared_inputs)


def _run_ray(ray: Any, tasks: Sequence[Task], done: Callable[[int, dict[str, Any]], None],
             address: str | None, actors: int | None, gpus_per_actor: float | None,
             retries: int, item_timeout: float, shared_inputs: bool) -> None:
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise IblkitError(f"ray cluster {address or '(auto)'}",
                              f"cannot connect: {_first_line(exc)}") from exc
    try:
        _Run(ray, tasks, done, actors, gpus_per_actor, retries, item_timeout,
             shared_inputs).loop()
    finally:
        if started:
            ray.shutdown()


class _Run:
    def __init__(self, ray: Any, tasks: Sequence[Task], done: Callable[[int, dict], None],
                 actors: int | None, gpus_per_actor: float | None, retries: int,
                 item_timeout: float, shared_inputs: bool) -> None:
        self.ray, self.tasks, self.done = ray, tasks, done
        self.shared_inputs = shared_inputs
        self.retries, self.item_timeout = retries, item_timeout
        resources = ray.cluster_resources()
        gpus, cpus = float(resources.get("GPU", 0)), float(resources.get("CPU", 1))
        if gpus_per_actor is None:
            gpus_per_actor = 1.0 if gpus else 0.0
        if gpus_per_actor > gpus:
            raise UsageError("--gpus-per-actor", f"the cluster has {gpus:g} GPU(s)")
        self.frac = gpus_per_actor
        self.n_actors = actors or (max(1, int(gpus // gpus_per_actor)) if gpus_per_actor else 1)
        self.window = max(1, int(cpus * TASKS_PER_CPU))
        self.baker = ray.remote(num_cpus=1, num_gpus=self.frac, max_restarts=retries,
                                max_task_retries=retries, max_concurrency=1)(_Baker)
        self.texture = ray.remote(num_cpus=1, max_retries=retries)(_texture)
        self.free: list[Any] = []
        self.spawned = 0
        # ref -> (task index, actor or None, submitted at)
        self.pending: dict[Any, tuple[int, Any, float]] = {}

    def _actor(self) -> Any | None:
        """A free bake actor, made on demand: the pool size, plus one per actor lost."""
        if self.free:
            return self.free.pop()
        busy = sum(a is not None for _, a, _ in self.pending.values())
        if busy < self.n_actors and self.spawned < self.n_actors * (2 + self.retries):
            self.spawned += 1
            return self.baker.remote()
        return None

    def _submit(self, i: int, actor: Any | None) -> bool:
        task = self.tasks[i]
        if task.item.error is not None:
            self.done(i, _failed(task, task.item.error))
            return False
        ship, refs = task, []
        if not self.shared_inputs:
            try:  # read once: the hash tells workers whether their copy is the same file
                data = task.item.path.read_bytes()
            except OSError as exc:
                self.done(i, _failed(task, f"{task.item.label}: cannot read: "
                                     f"{exc.strerror or exc}"))
                return False
            ship, refs = replace(task, source_hash=content_hash(data)), [self.ray.put(data)]
        ref = (actor.run.remote(ship, refs) if actor is not None
               else self.texture.remote(ship, refs))
        self.pending[ref] = (i, actor, time.monotonic())
        return True

    def loop(self) -> None:
        env = collections.deque(i for i, t in enumerate(self.tasks) if t.item.kind == "env")
        tex = collections.deque(i for i, t in enumerate(self.tasks) if t.item.kind != "env")
        ray = self.ray
        while env or tex or self.pending:
            while env:
                actor = self._actor()
                if actor is None:
                    break
                if not self._submit(env.popleft(), actor):
                    self.free.append(actor)
            while tex and sum(a is None for _, a, _ in self.pending.values()) < self.window:
                self._submit(tex.popleft(), None)
            if not self.pending:
                if env:  # every actor lost and the budget spent
                    while env:
                        i = env.popleft()
                        self.done(i, _failed(self.tasks[i], f"{self.tasks[i].item.label}: "
                                             "no bake actor left (workers kept dying)"))
                continue
            ready, _ = ray.wait(list(self.pending), num_returns=1, timeout=POLL_S)
            for ref in ready:
                self._collect(ref)
            self._expire()
            if not env:  # no bake left: give the actors' CPUs and GPUs back to the tasks
                for actor in self.free:
                    ray.kill(actor, no_restart=True)
                self.free.clear()

    def _collect(self, ref: Any) -> None:
        ray = self.ray
        i, actor, _ = self.pending.pop(ref)
        task = self.tasks[i]
        try:
            result = ray.get(ref)
            record = result["record"]
            if result["files"] and record["error"] is None:
                place_files(result["files"], Path(task.out_dir),
                            task.staging, output_rel(task.item))
        except Exception as exc:  # the worker died more often than the retries allow
            record = _failed(task, f"{task.item.label}: worker lost after "
                             f"{self.retries + 1} attempt(s): {_first_line(exc)}")
            if actor is not None:
                ray.kill(actor, no_restart=True)
                actor = None
        if actor is not None:
            self.free.append(actor)
        self.done(i, record)

    def _expire(self) -> None:
        now = time.monotonic()
        for ref, (i, actor, t0) in list(self.pending.items()):
            if now - t0 <= self.item_timeout:
                continue
            del self.pending[ref]
            if actor is not None:
                self.ray.kill(actor, no_restart=True)
            else:
                self.ray.cancel(ref, force=True)
            task = self.tasks[i]
            self.done(i, _failed(task, f"{task.item.label}: no result after "
                                 f"{self.item_timeout:g} s (its node may be gone)"))
