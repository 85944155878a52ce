"""The batch's memory bound: the gates keep the maps held within a texel budget; a batch
under a one-map budget writes the same bytes as the same maps baked one after another."""

from __future__ import annotations

import threading
import time

import pytest

from batch_data import make_library, product_bytes, recipe
from iblkit.ibl.bake_gates import BakeGates


def _run_threads(n: int, work) -> None:
    threads = [threading.Thread(target=work, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
        assert not t.is_alive()


def test_hold_keeps_the_maps_within_the_texel_budget():
    gates = BakeGates(held_texels=3 * 100)
    now, peak, lock = [0], [0], threading.Lock()

    def bake(i: int) -> None:
        with gates.hold(100):
            with lock:
                now[0] += 1
                peak[0] = max(peak[0], now[0])
            time.sleep(0.02)
            with lock:
                now[0] -= 1

    _run_threads(8, bake)
    assert peak[0] == gates.peak_held == 3


def test_a_map_larger_than_the_budget_runs_alone():
    gates = BakeGates(held_texels=100)
    inside = []

    def bake(i: int) -> None:
        with gates.hold(250):
            inside.append(gates.maps_held)
            time.sleep(0.01)

    _run_threads(4, bake)
    assert inside == [1, 1, 1, 1] and gates.peak_held == 1


def test_a_failed_bake_releases_its_room():
    gates = BakeGates(held_texels=10)
    with pytest.raises(RuntimeError), gates.hold(10):
        raise RuntimeError("a bake failed")
    assert gates.maps_held == 0 and gates.texels_held == 0
    with gates.hold(10):  # nothing left held
        pass


def test_a_bounded_batch_writes_the_bytes_of_bakes_one_by_one(ctx, tmp_path, monkeypatch):
    from iblkit import bake_environment
    from iblkit.batch import run_batch

    lib = make_library(tmp_path / "lib", envs=5, textures=0)
    made: list[BakeGates] = []

    class Watched(BakeGates):  # the executor's gates, kept for the checks below
        def __init__(self) -> None:
            super().__init__(held_texels=64 * 32)  # one of the 64×32 maps at a time
            made.append(self)

    import iblkit.ibl.bake_gates as gates_module

    monkeypatch.setattr(gates_module, "BakeGates", Watched)
    report = run_batch(lib, tmp_path / "out", recipe=recipe(), use_cache=False)
    assert not report.failed
    assert len(made) == 1
    assert made[0].peak_held == 1  # the budget, below the executor's threads
    for sky in sorted(lib.glob("*.exr")):  # the same maps, one bake at a time, no gates
        bake_environment(sky, output_dir=tmp_path / "ref" / "env" / sky.stem, recipe=recipe(),
                         use_cache=False)
    got, want = product_bytes(tmp_path / "out" / "env"), product_bytes(tmp_path / "ref" / "env")
    assert len(want) == 5 * 5 and got == want  # five products per map
