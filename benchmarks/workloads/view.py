"""Frame rate of ``iblkit view``'s page (issue 28 item 5).

``view-fps`` (was view_fps.py; ``HDR`` -> ``hdr=``, ``--size`` -> ``size=``, ``--seconds`` ->
``seconds=``, ``--runs`` -> ``runs=``, ``--gpu`` -> ``gpu=yes``, ``--uncapped`` ->
``uncapped=yes``, ``--chromium`` -> ``chromium=``, ``--timeout`` -> ``timeout=``, ``--json`` ->
the run's results.json): the default scene (the default recipe's bake of the sample, or of
``hdr=``; prepared once, untimed) at 1920×1080 in Chromium, drawn every frame (``?fps=1``),
frames per second over ``seconds`` after a 2 s warm-up, ``runs`` times on one page. ``gpu=yes``
runs Chromium on the machine's GPU (ANGLE on Vulkan, GPU blocklist ignored) instead of the
browser tests' SwiftShader (CPU); ``uncapped=yes`` lifts the 60 Hz frame cap (no vsync, no
frame rate limit) so the figure is what the page could draw, not the display's rate. The info
names the WebGL renderer; a page that fails, logs a problem or times out fails the
repetition. On a CPU-only machine the figure says nothing about a GPU: quote it with its
renderer. Skipped (with the reason) where Chromium or playwright is not installed.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.api import Options, Param, SkipWorkload, row

#: The browser tests' Chromium and flags (tests/engines/browser.py; a workload imports nothing
#: of tests/): Debian's system browser, headless, WebGL2 through ANGLE on SwiftShader.
CHROMIUM = os.environ.get("IBLKIT_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ("--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--force-color-profile=srgb", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-extensions")
GPU_ARGS = ("--no-sandbox", "--use-angle=vulkan", "--enable-features=Vulkan",
            "--ignore-gpu-blocklist", "--enable-gpu-rasterization", "--disable-quic",
            "--no-first-run", "--disable-background-networking", "--disable-extensions")
UNCAPPED_ARGS = ("--disable-gpu-vsync", "--disable-frame-rate-limit")
WARM_UP_MS = 2000  # shader compiles, first uploads

PARAMS = (
    Param("hdr", "", "the environment (empty: iblkit view's sample)"),
    Param("size", "1920x1080", "viewport WIDTHxHEIGHT", smoke="320x180"),
    Param("seconds", "5", "the measured window per run", smoke="1"),
    Param("runs", "2", "runs on the one page", smoke="1"),
    Param("gpu", "no", "Chromium on the GPU (ANGLE on Vulkan), not SwiftShader"),
    Param("uncapped", "no", "no vsync / frame rate limit"),
    Param("chromium", CHROMIUM, "the Chromium executable"),
    Param("timeout", "300", "seconds for the page to render"),
)


def _bake_dir(opts: Options) -> Path:
    return Path(opts.work) / "view-fps" / "bake"


def _hdr(opts: Options) -> Path:
    from iblkit.view.bundle import SAMPLE

    given = opts.param("hdr")
    return Path(given) if given else SAMPLE


def _requirements(opts: Options) -> None:
    chromium = opts.param("chromium")
    if not Path(chromium).is_file():
        raise SkipWorkload(f"Chromium not installed at {chromium} (scripts/setup.sh; "
                           "IBLKIT_CHROMIUM or --param chromium=PATH)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:
        raise SkipWorkload("playwright is not installed (pip install -e '.[test]')") from exc


def prepare(opts: Options) -> dict[str, Any]:
    """The default recipe's bake (what the script took from the cache), once, untimed."""
    _requirements(opts)
    from iblkit.view.bundle import prepare as prepare_bundle

    t0 = time.perf_counter()
    prepare_bundle(_hdr(opts), _bake_dir(opts).parent, compare=False)
    return {"info": {"bake_s": time.perf_counter() - t0}}


def _measure(page, url: str, seconds: float, timeout_s: float) -> dict[str, Any]:
    page.goto(url)
    page.wait_for_function("() => window.__iblkit && window.__iblkit.state !== 'pending'",
                           timeout=timeout_s * 1000, polling=100)
    state = page.evaluate("window.__iblkit")
    if state["state"] != "rendered":
        raise RuntimeError(f"the page failed: {state.get('error')}")
    page.wait_for_timeout(WARM_UP_MS)
    start = page.evaluate("performance.now()")
    frames0 = page.evaluate("window.__iblkit.frames")
    page.wait_for_timeout(seconds * 1000)
    end = page.evaluate("performance.now()")
    frames1 = page.evaluate("window.__iblkit.frames")
    fps = (frames1 - frames0) / ((end - start) / 1000)
    return {"fps": fps, "frame_ms": 1000 / fps if fps else float("inf"),
            "frames": frames1 - frames0, "window_s": (end - start) / 1000,
            "canvas": [state["info"]["width"], state["info"]["height"]],
            "overlay": page.evaluate("window.__iblkit.fps")}


def run(opts: Options) -> dict[str, Any]:
    _requirements(opts)
    from playwright.sync_api import sync_playwright

    from iblkit.view.bundle import prepare as prepare_bundle
    from iblkit.view.server import serving

    bake = _bake_dir(opts)
    if not (bake / "manifest.json").is_file():
        raise RuntimeError(f"the bake {bake} was not prepared")
    width, height = (int(v) for v in opts.param("size").lower().split("x"))
    seconds, timeout_s = opts.number("seconds"), opts.number("timeout")
    flags = [*(GPU_ARGS if opts.flag("gpu") else CHROMIUM_ARGS),
             *(UNCAPPED_ARGS if opts.flag("uncapped") else ())]
    runs: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="iblkit-fps-", dir=opts.work) as tmp:
        bundle = prepare_bundle(bake, Path(tmp), compare=False)  # the prepared bake folder
        with serving(bundle.site()) as url, sync_playwright() as pw:
            browser = pw.chromium.launch_persistent_context(
                str(Path(tmp) / "profile"), executable_path=opts.param("chromium"),
                headless=True, args=flags, device_scale_factor=1,
                viewport={"width": width, "height": height})
            try:
                page = browser.new_page()
                errors: list[str] = []
                page.on("console", lambda m: errors.append(m.text)
                        if m.type in ("error", "warning") else None)
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto("about:blank")
                renderer = page.evaluate("""() => { const gl = document.createElement('canvas')
                    .getContext('webgl2'); const d = gl.getExtension('WEBGL_debug_renderer_info');
                    return gl.getParameter(d ? d.UNMASKED_RENDERER_WEBGL : gl.RENDERER); }""")
                for _ in range(int(opts.param("runs"))):
                    runs.append(_measure(page, f"{url}?fps=1&ui=0", seconds, timeout_s))
                if errors:
                    raise RuntimeError("page problems: " + " | ".join(errors[:5]))
            finally:
                browser.close()
    label = f"view {width}x{height}" + (" uncapped" if opts.flag("uncapped") else "")
    return {"rows": [row(label, "Chromium", r["window_s"], fps=r["fps"],
                         frame_ms=r["frame_ms"], frames=r["frames"],
                         canvas=f"{r['canvas'][0]}x{r['canvas'][1]}") for r in runs],
            "info": {"renderer": renderer, "size": [width, height], "flags": flags,
                     "runs": runs, "pmrem": str(bundle.pmrem)}}
