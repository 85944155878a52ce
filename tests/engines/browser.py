"""The browser test harness: a folder server on 127.0.0.1 and headless Chromium (Playwright with
the system browser, never a downloaded one) that opens a page, waits for its "rendered" signal
(harness.js) and hands back its pixels and console.

    with serve({"/": page_dir, "/data": tmp_path}) as base, open_browser(tmp) as browser:
        run = browser.render(f"{base}/index.html?env=/data/env.hdr")
        run.linear            # (H, W, 3) float64 linear RGB, row 0 at the top

Mounts: every server also serves ``/engines/`` (this folder: harness.js, scene.json) and
``/node_modules/`` (the pinned engines, tests/engines/package.json). Any console warning or
error, page error, failed request or HTTP error status fails the render (``RenderError``), unless
the caller allows it by a pattern that says why.
"""

from __future__ import annotations

import base64
import contextlib
import http.server
import os
import re
import shutil
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlsplit

import imagecodecs
import numpy as np

from scene import srgb_to_linear

ENGINES_DIR = Path(__file__).resolve().parent
NODE_MODULES = ENGINES_DIR / "node_modules"
#: The system Chromium (Debian's `chromium`, installed by scripts/setup.sh)
CHROMIUM = os.environ.get("IBLKIT_CHROMIUM", "/usr/bin/chromium")
#: Headless, as root, without a GPU: WebGL2 through ANGLE on SwiftShader (CPU), nothing from the
#: network, a fresh profile (Playwright adds --headless and --user-data-dir).
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--force-color-profile=srgb",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
)

_TYPES = {
    ".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8", ".json": "application/json",
    ".wasm": "application/wasm", ".ktx2": "image/ktx2", ".ktx": "image/ktx",
    ".png": "image/png", ".hdr": "image/vnd.radiance", ".exr": "image/x-exr",
    ".env": "application/octet-stream", ".bin": "application/octet-stream",
    ".gltf": "model/gltf+json", ".glb": "model/gltf-binary", ".txt": "text/plain",
}


class RenderError(AssertionError):
    """The page did not render cleanly (its own error, a console problem, a time-out)."""


def missing_requirements() -> str | None:
    """Why browser tests cannot run here (None when they can)."""
    if not Path(CHROMIUM).is_file():
        return f"no Chromium at {CHROMIUM} (bash scripts/setup.sh installs Debian's chromium)"
    if not (NODE_MODULES / "three" / "package.json").is_file():
        return f"no engine packages in {NODE_MODULES} (bash scripts/setup.sh runs npm ci)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[test]')"
    return None


# --- the server --------------------------------------------------------------------------------


def _resolve(mounts: Mapping[str, Path], url_path: str) -> Path | None:
    path = unquote(urlsplit(url_path).path)
    for prefix in sorted(mounts, key=len, reverse=True):
        root = mounts[prefix]
        stem = prefix.rstrip("/")
        if path != stem and not path.startswith(stem + "/"):
            continue
        rest = path[len(stem):].lstrip("/")
        target = (root / rest).resolve()
        if target != root and root not in target.parents:
            return None
        return target / "index.html" if target.is_dir() else target
    return None


@contextlib.contextmanager
def serve(mounts: Mapping[str, Path | str]) -> Iterator[str]:
    """Serve folders at URL prefixes on 127.0.0.1 (a free port); yields the base URL.

    ``/engines`` and ``/node_modules`` are always mounted. Responses are never cached, so two
    tests serving different files under one name cannot see each other's.
    """
    roots = {"/engines": ENGINES_DIR, "/node_modules": NODE_MODULES}
    roots.update({k: Path(v).resolve() for k, v in mounts.items()})

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            target = _resolve(roots, self.path)
            missing = target is None or not target.is_file()
            if missing and urlsplit(self.path).path == "/favicon.ico":
                self.send_response(204)  # the browser asks for one; no page needs it
                self.end_headers()
                return
            if missing:
                self.send_error(404)
                return
            body = target.read_bytes()
            self.send_response(200)
            self.send_header("Content-Type",
                             _TYPES.get(target.suffix.lower(), "application/octet-stream"))
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


# --- the browser -------------------------------------------------------------------------------


@dataclass
class Render:
    """What a page rendered: its pixels, what it said, what it reported."""

    url: str
    pixels: np.ndarray  # (H, W, 4): uint8 sRGB (a canvas shot or image) or float32 linear
    kind: str  # "canvas", "images" or "pixels"
    info: dict
    console: list[str] = field(default_factory=list)  # every console line, for diagnosis
    images: dict[str, np.ndarray] = field(default_factory=dict)  # renderedImages: name -> RGBA8

    @property
    def linear(self) -> np.ndarray:
        """(H, W, 3) float64 linear RGB, row 0 at the top (the first image of several)."""
        if self.kind == "pixels":
            return self.pixels[..., :3].astype(np.float64)
        return srgb_to_linear(self.pixels[..., :3])

    def linear_of(self, name: str) -> np.ndarray:
        """One of ``renderedImages``' renders as (H, W, 3) float64 linear RGB."""
        return srgb_to_linear(self.images[name][..., :3])


class Browser:
    """One headless Chromium (a fresh profile); each ``render`` opens a new page."""

    def __init__(self, profile_dir: Path) -> None:
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        try:
            self._context = self._pw.chromium.launch_persistent_context(
                str(profile_dir), executable_path=CHROMIUM, headless=True,
                args=list(CHROMIUM_ARGS), device_scale_factor=1,
                viewport={"width": 1280, "height": 720})
        except Exception:
            self._pw.stop()
            raise

    def close(self) -> None:
        self._context.close()
        self._pw.stop()

    def webgl2(self) -> dict:
        """The WebGL2 renderer and the extensions the engines need, from a blank page."""
        page = self._context.new_page()
        try:
            page.goto("about:blank")
            return page.evaluate("""() => {
                const gl = document.createElement('canvas').getContext('webgl2');
                if (!gl) return null;
                const dbg = gl.getExtension('WEBGL_debug_renderer_info');
                return { renderer: gl.getParameter(dbg ? dbg.UNMASKED_RENDERER_WEBGL
                                                       : gl.RENDERER),
                         extensions: gl.getSupportedExtensions() };
            }""")
        finally:
            page.close()

    def render(self, url: str, *, timeout_s: float = 120.0,
               allow: Sequence[str] = ()) -> Render:
        """Open ``url``, wait for harness.js' signal, return the pixels.

        Raises RenderError when the page fails, times out, or anything logs a warning or an
        error (console, uncaught exception, failed request, HTTP status >= 400) that matches
        none of the ``allow`` regular expressions.
        """
        page = self._context.new_page()
        lines: list[str] = []
        problems: list[str] = []

        def on_console(msg) -> None:
            where = msg.location.get("url") if msg.location else ""
            text = f"console.{msg.type}: {msg.text}" + (f" ({where})" if where else "")
            lines.append(text)
            if msg.type in ("warning", "error", "assert"):
                problems.append(text)

        in_flight: set = set()
        answered: set = set()  # requests whose response (status < 400) arrived

        def on_response(resp) -> None:
            if resp.status >= 400:
                problems.append(f"HTTP {resp.status}: {resp.url}")
            else:
                answered.add(resp.request)

        def on_failed(req) -> None:
            in_flight.discard(req)
            text = f"request failed: {req.url} ({req.failure})"
            # Chromium reports some fetches whose whole body the page did read (three's
            # FileLoader re-streams it) as ERR_ABORTED after the response: a body the page
            # really lacked shows as the page's own error, so only a note here
            if req in answered and req.failure == "net::ERR_ABORTED":
                lines.append(text)
            else:
                problems.append(text)

        page.on("console", on_console)
        page.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
        page.on("request", in_flight.add)
        page.on("requestfinished", in_flight.discard)
        page.on("requestfailed", on_failed)
        page.on("response", on_response)
        try:
            page.goto(url)
            try:
                page.wait_for_function(
                    "() => window.__iblkit && window.__iblkit.state !== 'pending'",
                    timeout=timeout_s * 1000, polling=100)
            except Exception as exc:
                raise RenderError(_report(url, f"no rendered signal in {timeout_s:.0f} s ({exc})",
                                          problems, lines)) from None
            state = page.evaluate("window.__iblkit")
            if state["state"] == "failed":
                raise RenderError(_report(url, f"the page failed: {state['error']}", problems,
                                          lines))
            if state["kind"] == "canvas":
                # the canvas' box in CSS pixels (device scale 1), shot from the page: an
                # element screenshot waits for "stable" frames a busy engine may not give
                box = page.evaluate(
                    "(sel) => { const r = document.querySelector(sel).getBoundingClientRect();"
                    " return {x: r.x, y: r.y, width: r.width, height: r.height}; }",
                    state["selector"])
                png = page.screenshot(clip=box, animations="disabled", timeout=timeout_s * 1000)
                pixels = _png_rgba(png)
            elif state["kind"] == "images":
                images = {name: _png_rgba(base64.b64decode(url.split(",", 1)[1]))
                          for name, url in state["images"].items()}
                pixels = next(iter(images.values()))
            else:
                raw = base64.b64decode(state["data"])
                pixels = np.frombuffer(raw, np.float32).reshape(state["height"], state["width"], 4)
            # late messages (a warning logged after the signal) count too, and requests still
            # finishing must not be cut off by closing the page (they would read as aborted)
            page.wait_for_timeout(100)
            for _ in range(100):
                if not in_flight:
                    break
                page.wait_for_timeout(50)
        finally:
            page.close()
        unexpected = [p for p in problems if not any(re.search(a, p) for a in allow)]
        if unexpected:
            raise RenderError(_report(url, "warnings or errors while rendering", unexpected,
                                      lines))
        if state["kind"] != "images":
            images = {"": pixels}
        return Render(url, pixels, state["kind"], state.get("info") or {}, lines, images)


def _png_rgba(png: bytes) -> np.ndarray:
    pixels = imagecodecs.png_decode(png)
    if pixels.shape[-1] == 3:
        pixels = np.concatenate([pixels, np.full_like(pixels[..., :1], 255)], -1)
    return pixels


def _report(url: str, what: str, problems: list[str], lines: list[str]) -> str:
    out = [f"{url}: {what}"]
    out += [f"  {p}" for p in problems[:40]]
    if not problems and lines:
        out.append("  console:")
        out += [f"    {line}" for line in lines[-20:]]
    return "\n".join(out)


@contextlib.contextmanager
def open_browser(profile_dir: Path) -> Iterator[Browser]:
    """A Chromium with a fresh profile in ``profile_dir`` (emptied first)."""
    shutil.rmtree(profile_dir, ignore_errors=True)
    profile_dir.mkdir(parents=True)
    browser = Browser(profile_dir)
    try:
        yield browser
    finally:
        browser.close()
