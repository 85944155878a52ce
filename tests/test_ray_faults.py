"""The Ray executor's fault handling against a stand-in for Ray (issue 17, item 3).

tests/test_batch_ray.py kills a real second node; this covers, in milliseconds, what that
run cannot all reach at once: an item whose retries a node loss used up, bakes and textures
that no node left can hold, a bake actor that died and is retried on a fresh one, outputs the
driver cannot write, and the node bookkeeping itself. The stand-in knows only what the
executor asks of Ray: nodes, remote functions and actors, wait, get, kill, cancel.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from iblkit.batch import ray_exec, ray_nodes
from iblkit.batch.ray_nodes import NodeWatch
from iblkit.batch.spec import BatchItem
from iblkit.batch.work import Task

HEAD = "a" * 56
GPU_NODE = "b" * 56


class NodeDiedError(Exception):
    pass


class ActorDiedError(Exception):
    pass


def _node(node_id: str, address: str, alive: bool = True, **res: float) -> dict:
    return {"NodeID": node_id, "NodeManagerAddress": address, "Alive": alive,
            "Resources": res}


class Ref:
    def __init__(self, outcome: Any) -> None:
        self.outcome = outcome  # None: still running; an exception: what get raises


class StandInRay:
    """Each submitted item's outcome comes from ``script(kind, name, attempt)``; ``on_wait``
    runs before each ``wait`` that finds nothing ready (a node dies there)."""

    exceptions = SimpleNamespace(NodeDiedError=NodeDiedError)

    def __init__(self, nodes: list[dict], script, on_wait=None) -> None:
        self._nodes, self.script, self.on_wait = nodes, script, on_wait
        self.attempts: dict[str, int] = {}
        self.killed: list[Any] = []
        self.cancelled: list[Ref] = []
        self.actors = 0

    def nodes(self) -> list[dict]:
        return [dict(n) for n in self._nodes]

    def cluster_resources(self) -> dict[str, float]:
        total: dict[str, float] = {}
        for n in self._nodes:
            for k, v in n["Resources"].items():
                total[k] = total.get(k, 0.0) + v
        return total

    def _run(self, kind: str, task: Task) -> Ref:
        name = task.item.name
        self.attempts[name] = self.attempts.get(name, 0) + 1
        return Ref(self.script(kind, name, self.attempts[name]))

    def remote(self, **_options: Any):
        def wrap(target):
            if isinstance(target, type):  # the bake actor class
                def make() -> Any:
                    self.actors += 1
                    return SimpleNamespace(run=SimpleNamespace(
                        remote=lambda task, refs: self._run("env", task)))
                return SimpleNamespace(remote=make)
            return SimpleNamespace(remote=lambda task, refs: self._run("texture", task))
        return wrap

    def wait(self, refs: list[Ref], num_returns: int, timeout: float):
        ready = [r for r in refs if r.outcome is not None][:num_returns]
        if not ready:
            if self.on_wait is not None:
                self.on_wait(self)
            time.sleep(0.001)
        return ready, [r for r in refs if r not in ready]

    def get(self, ref: Ref, timeout: float | None = None) -> dict:
        if isinstance(ref.outcome, Exception):
            raise ref.outcome
        return ref.outcome

    def kill(self, actor: Any, no_restart: bool) -> None:
        self.killed.append(actor)

    def cancel(self, ref: Ref, force: bool) -> None:
        self.cancelled.append(ref)


def _ok(name: str) -> dict:
    return {"record": {"name": name, "error": None, "outputs": [name]}, "files": None}


def _tasks(tmp_path: Path, *kinds_names: tuple[str, str]) -> list[Task]:
    (tmp_path / ".m").write_bytes(b"")
    return [Task(BatchItem(kind, tmp_path / f"{name}.x", name, f"{name}.x"), str(tmp_path),
                 ".m", ".s") for kind, name in kinds_names]


def _run(ray: StandInRay, tasks: list[Task], retries: int) -> dict[str, dict]:
    records: dict[str, dict] = {}
    run = ray_exec._Run(ray, tasks, lambda i, r: records.__setitem__(tasks[i].item.name, r),
                        None, None, retries, 5.0, True)  # a deadline for a broken watch
    run.loop()
    assert len(records) == len(tasks)
    return records


@pytest.fixture(autouse=True)
def _poll_every_time(monkeypatch):
    monkeypatch.setattr(ray_nodes, "POLL_S", 0.0)


def test_a_texture_whose_retries_a_node_loss_used_up_names_the_node(tmp_path):
    nodes = [_node(HEAD, "10.0.0.1", CPU=2), _node(GPU_NODE, "10.0.0.2", CPU=2)]
    died = NodeDiedError(f"Task failed because the node it was running on is dead or "
                         f"unavailable. Node IP: 10.0.0.2, node ID: {GPU_NODE}.\nmore")

    def script(kind, name, attempt):
        return died if name == "t1" else _ok(name)

    ray = StandInRay(nodes, script)
    records = _run(ray, _tasks(tmp_path, ("texture", "t1"), ("texture", "t2")), retries=0)
    assert records["t2"]["error"] is None
    assert records["t1"]["error"] == (
        f"t1.x: lost with node 10.0.0.2 ({GPU_NODE[:8]}) after 1 attempt(s): NodeDiedError: "
        "Task failed because the node it was running on is dead or unavailable. Node IP: "
        f"10.0.0.2, node ID: {GPU_NODE}.")
    assert records["t1"]["outputs"] == []


def test_bakes_no_node_left_can_hold_are_reported_not_awaited(tmp_path):
    nodes = [_node(HEAD, "10.0.0.1", CPU=2), _node(GPU_NODE, "10.0.0.2", CPU=2, GPU=1)]

    def script(kind, name, attempt):
        return None if kind == "env" else _ok(name)  # the bake never returns

    def lose_gpu_node(ray):
        ray._nodes[1]["Alive"] = False

    ray = StandInRay(nodes, script, on_wait=lose_gpu_node)
    tasks = _tasks(tmp_path, ("env", "e1"), ("env", "e2"), ("texture", "t1"))
    records = _run(ray, tasks, retries=2)
    why = (f"node 10.0.0.2 ({GPU_NODE[:8]}) was lost and no node left can run a bake "
           "(1 CPU, 1 GPU)")
    assert records["e1"]["error"] == f"e1.x: {why}"  # running on the lost node
    assert records["e2"]["error"] == f"e2.x: {why}"  # queued behind it
    assert records["t1"]["error"] is None  # the head still runs textures
    assert ray.attempts == {"e1": 1, "t1": 1} and len(ray.killed) == 1


def test_textures_no_node_left_can_hold_are_reported(tmp_path):
    # a head that runs no work (0 CPUs, as is common) and one worker node that dies
    nodes = [_node(HEAD, "10.0.0.1", CPU=0), _node(GPU_NODE, "10.0.0.2", CPU=1)]
    ray = StandInRay(nodes, lambda kind, name, attempt: None,
                     on_wait=lambda r: r._nodes[1].update(Alive=False))
    records = _run(ray, _tasks(tmp_path, ("texture", "t1")), retries=2)
    assert records["t1"]["error"] == (f"t1.x: node 10.0.0.2 ({GPU_NODE[:8]}) was lost and no "
                                      "node left can run a texture (1 CPU)")
    assert len(ray.cancelled) == 1


@pytest.mark.parametrize("retries", [0, 1, 2])
def test_a_bake_whose_actor_died_is_retried_on_a_fresh_actor(tmp_path, retries):
    nodes = [_node(HEAD, "10.0.0.1", CPU=2)]

    def script(kind, name, attempt):  # the first actor dies mid-item
        return ActorDiedError("The actor died unexpectedly") if attempt == 1 else _ok(name)

    ray = StandInRay(nodes, script)
    records = _run(ray, _tasks(tmp_path, ("env", "e1")), retries=retries)
    if retries:
        assert records["e1"]["error"] is None and ray.attempts["e1"] == 2
        assert ray.actors == 2
    else:
        assert records["e1"]["error"] == ("e1.x: worker lost after 1 attempt(s): "
                                          "ActorDiedError: The actor died unexpectedly")


def test_node_watch_keeps_the_lost_nodes_and_judges_by_totals():
    nodes = [_node(HEAD, "10.0.0.1", CPU=2), _node(GPU_NODE, "10.0.0.2", CPU=4, GPU=0.5)]
    ray = StandInRay(nodes, None)
    watch = NodeWatch(ray)
    assert watch.can_run(1, 0.5) and not watch.can_run(1, 1) and not watch.can_run(5, 0)
    assert watch.lost == {} and watch.describe_lost() == "no node was lost"
    assert watch.named(f"node ID: {GPU_NODE}") == f"node 10.0.0.2 ({GPU_NODE[:8]})"
    ray._nodes.pop()  # gone from the table altogether, as well as marked dead
    assert watch.refresh(force=True)
    assert watch.lost == {GPU_NODE: "10.0.0.2"} and not watch.can_run(1, 0.5)
    assert watch.describe_lost() == f"node 10.0.0.2 ({GPU_NODE[:8]}) was lost"
    ray._nodes[0]["Alive"] = False
    watch.refresh(force=True)
    assert watch.describe_lost() == (f"nodes 10.0.0.2 ({GPU_NODE[:8]}), 10.0.0.1 "
                                     f"({HEAD[:8]}) were lost")
    assert watch.named("an error naming no node") is None


def test_outputs_the_driver_cannot_write_are_the_items_error_not_a_retry(tmp_path):
    (tmp_path / "out").write_bytes(b"")  # the output folder is a file: nothing can go in
    (task,) = _tasks(tmp_path, ("texture", "t1"))
    task = Task(task.item, str(tmp_path / "out"), task.marker, task.staging)
    ray = StandInRay([_node(HEAD, "10.0.0.1", CPU=2)], lambda kind, name, attempt: {
        "record": {"name": name, "error": None, "outputs": ["textures/t1.ktx2"]},
        "files": {"textures/t1.ktx2": b"KTX"}})
    records = _run(ray, [task], retries=2)
    assert records["t1"]["error"].startswith(f"t1.x: cannot write its outputs in {tmp_path}")
    assert ray.attempts == {"t1": 1}
