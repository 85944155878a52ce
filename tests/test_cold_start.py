"""Cold start on CPU drivers: Mesa's shader cache, the encoder's early compile, its progress."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from iblkit.gpu import driver_cache

_MESA_VARS = ("MESA_SHADER_CACHE_DIR", "MESA_GLSL_CACHE_DIR", "MESA_SHADER_CACHE_DISABLE",
              "MESA_GLSL_CACHE_DISABLE")


@pytest.fixture
def no_mesa_choice(monkeypatch):
    for var in _MESA_VARS:  # set first, so that teardown also removes what prepare() sets
        monkeypatch.setenv(var, "")
        monkeypatch.delenv(var)


def test_unusable_mesa_folder_moves_to_the_iblkit_cache(tmp_path, monkeypatch, no_mesa_choice):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("x")  # a file where the cache folder's parent should be: Mesa gives up
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "cache"))
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path / "iblkit"))
    driver_cache.prepare()
    assert os.environ["MESA_SHADER_CACHE_DIR"] == str(tmp_path / "iblkit")


def test_usable_mesa_folder_and_user_choice_are_left_alone(tmp_path, monkeypatch,
                                                           no_mesa_choice):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    driver_cache.prepare()
    assert "MESA_SHADER_CACHE_DIR" not in os.environ
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file" / "x"))
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("MESA_SHADER_CACHE_DISABLE", "1")
    driver_cache.prepare()
    assert "MESA_SHADER_CACHE_DIR" not in os.environ


def _named_worker(name: bytes, busy_s: float, stop: threading.Event) -> threading.Thread:
    """A thread called ``name`` (as Mesa's writers are) that computes for busy_s, then sleeps."""

    def run() -> None:
        libc = ctypes.CDLL(None)
        libc.prctl(15, ctypes.c_char_p(name), 0, 0, 0)  # PR_SET_NAME
        end = time.monotonic() + busy_s
        while time.monotonic() < end and not stop.is_set():
            sum(range(2000))
        stop.wait()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


@pytest.mark.skipif(not hasattr(ctypes, "CDLL"), reason="needs libc")
def test_settle_waits_for_busy_cache_writers_and_gives_up_at_its_limit():
    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc")
    stop = threading.Event()
    try:
        _named_worker(b"python:disk$0", 0.4, stop)
        time.sleep(0.05)
        t0 = time.monotonic()
        assert driver_cache.settle(timeout_s=5.0)
        assert time.monotonic() - t0 >= 0.2  # it waited for the busy writer
        _named_worker(b"python:disk$1", 60.0, stop)
        time.sleep(0.05)
        t0 = time.monotonic()
        assert not driver_cache.settle(timeout_s=0.3)
        assert time.monotonic() - t0 < 2.0
    finally:
        stop.set()


class _Timed:
    """Stand-in for the bake's stage timer: records notifications and stage times."""

    def __init__(self) -> None:
        from iblkit.timing import StageClock

        self.events: list[tuple[str, str]] = []
        self.clock = StageClock(lambda s, e: self.events.append((s, e)))
        self.wall = self.clock.ms

    def __call__(self, stage: str, announce: bool = False):
        return self.clock.stage(stage, announce=announce)


def _primer(delay_s: float):
    from iblkit.ibl.warmup import Primer

    p = Primer()
    p.created.set()
    threading.Timer(delay_s, p.done.set).start()
    return p


def test_slow_driver_compile_is_a_stage_with_its_whole_time():
    timed = _Timed()
    from iblkit.ibl.warmup import await_compile

    with timed.clock.active():
        await_compile(_primer(1.5), timed)
    assert timed.events == [("compile", "start"), ("compile", "done")]
    assert timed.wall["compile"] >= 1400  # includes the silent first part of the wait


def test_quick_compile_shows_no_stage():
    timed = _Timed()
    from iblkit.ibl.warmup import await_compile

    await_compile(_primer(0.01), timed)
    await_compile(None, timed)
    assert timed.events == [] and timed.wall == {}


def test_upper_mips_encode_exactly_like_the_same_level_on_its_own(ctx):
    """The encoder binds the whole chain and reads the level it is told (one driver variant)."""
    from iblkit.codecs.bc6h import encode_bc6h, upload_half
    from iblkit.gpu.textures import create_cube, write_level

    rng = np.random.default_rng(7)
    chain = create_cube(ctx, 16, mips=3)
    levels = []
    for m in range(3):
        s = 16 >> m
        lv = np.ones((6, s, s, 4), np.float16)
        lv[..., :3] = rng.lognormal(0, 2, (6, s, s, 3)).astype(np.float16)
        write_level(ctx, chain, lv, m)
        levels.append(lv)
    for quality in ("fast", "best"):
        got = encode_bc6h(ctx, chain, quality=quality, mips=[1, 2]).read_levels(ctx)
        for i, m in enumerate((1, 2)):
            alone = encode_bc6h(ctx, upload_half(ctx, levels[m]), quality=quality)
            assert got[i] == alone.read_levels(ctx)[0], (quality, m)


_PRIME_PROBE = """
import time
from iblkit.codecs.bc6h import encode_bc6h, prime, upload_half
from iblkit.gpu import get_context
from iblkit.gpu.resources import wait_idle
from iblkit.gpu.textures import create_cube
import numpy as np
ctx = get_context()
if ctx.info.adapter_type != "CPU":
    print("skip")
    raise SystemExit
prime(ctx)
def timed(tex, mips):
    t0 = time.perf_counter()
    encode_bc6h(ctx, tex, mips=mips)
    wait_idle(ctx)
    return time.perf_counter() - t0
print(timed(create_cube(ctx, 32, mips=6), [0, 3]),
      timed(upload_half(ctx, np.ones((1, 12, 12, 3), np.float16)), [0]))
"""


@pytest.mark.slow
def test_prime_compiles_the_variant_a_bake_uses(tmp_path):
    """With no shader cache, after prime a bake-shaped encode (power-of-two cube, mips) needs
    no compile, while an encode of another shape (1-layer, 1 mip, 12x12) does."""
    env = {**os.environ, "MESA_SHADER_CACHE_DISABLE": "1"}
    out = subprocess.run([sys.executable, "-c", _PRIME_PROBE], env=env, capture_output=True,
                         text=True, timeout=600, check=True).stdout.split()
    if out == ["skip"]:
        pytest.skip("lavapipe compiles at first dispatch; GPU drivers at pipeline creation")
    bake_shaped, other = map(float, out)
    assert bake_shaped < 0.25 * other, (bake_shaped, other)
