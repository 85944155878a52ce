"""The viewer's HTTP server: the page, three.js and one bake's files, on 127.0.0.1 only.

What it serves, and nothing else:

- ``/`` and ``/viewer/…``: the page (``iblkit/web/viewer``), ``/three/…``: the vendored three.js,
  ``/iblkit-three.js``: the three target's loader (all package data);
- ``/view.json``: what the page shows, and a model rewritten to use its KTX2 textures
  (``ViewSite.generated``);
- ``/bake/<name>``: the bake's files, by exact name from a fixed table (no path is ever built from
  the URL there);
- ``/model/<path>``: the files of the model's folder (``--model``), ``/textures/<name>.ktx2``:
  the KTX2 files of ``--textures``.

A URL path is refused before any file is looked at when it holds a backslash, a colon, a NUL or
another control character, a ``.``/``..``/empty segment or a segment starting with a dot, in
plain or percent-encoded form (400); a path that resolves outside its root (a symlink out), a
folder (no listings) or a missing file is a 404. Requests whose Host header names another host
are refused (400: a web page elsewhere cannot reach the server through DNS rebinding). Only GET
and HEAD. Every answer carries a Content-Security-Policy (``content_security_policy``): the page
runs only this server's scripts and its own import map, and connects nowhere else.
"""

from __future__ import annotations

import base64
import hashlib
import http.server
import logging
import re
import socket
import threading
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlsplit

from iblkit.errors import UsageError

log = logging.getLogger("iblkit.view")

#: The package's web assets (iblkit/web)
WEB = Path(__file__).resolve().parents[1] / "web"
HOST = "127.0.0.1"

TYPES = {
    ".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
    ".json": "application/json", ".wasm": "application/wasm", ".ktx2": "image/ktx2",
    ".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
    ".gltf": "model/gltf+json", ".glb": "model/gltf-binary", ".bin": "application/octet-stream",
    ".txt": "text/plain; charset=utf-8",
}


_INLINE_SCRIPT = re.compile(rb"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", re.S)


def content_security_policy(page: bytes) -> str:
    """The policy for ``page``: scripts from this server and the page's inline scripts (its
    import map) by their SHA-256; WebAssembly for three's zstd decoder; images, workers and
    fetches from this server and the ``blob:`` URLs three's loaders make; nothing else."""
    hashes = " ".join(
        "'sha256-" + base64.b64encode(hashlib.sha256(m.group(1)).digest()).decode() + "'"
        for m in _INLINE_SCRIPT.finditer(page))
    return ("default-src 'self'; "
            f"script-src 'self' {hashes} 'wasm-unsafe-eval'; "
            "img-src 'self' blob: data:; connect-src 'self' blob: data:; "
            "worker-src 'self' blob:; style-src 'self'; object-src 'none'; base-uri 'none'; "
            "form-action 'none'; frame-ancestors 'none'")


class BadPath(ValueError):
    """A request path the server refuses outright (400)."""


def url_segments(raw: str) -> list[str]:
    """The decoded segments of a request target's path; raises BadPath for anything that is
    not a plain relative file path (see the module docstring)."""
    # the path up to the query, taken as it is: urlsplit would read "//x/y" as host x
    path = urlsplit(raw).path if raw.lower().startswith(("http://", "https://")) \
        else raw.split("?", 1)[0].split("#", 1)[0]
    if not path.startswith("/") or "\\" in path:
        raise BadPath("not a plain path")
    try:
        decoded = unquote(path, errors="strict")
    except UnicodeDecodeError:
        raise BadPath("not UTF-8") from None
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in decoded) or "\\" in decoded \
            or ":" in decoded:  # ':' starts a drive or a stream name on Windows
        raise BadPath("control character, backslash or colon")
    parts = decoded[1:].split("/")
    if parts == [""]:
        return []
    # a trailing slash (a folder: never listed) leaves one empty last segment
    if any(p in ("", ".", "..") or p.startswith(".") for p in parts[:-1]) \
            or parts[-1] in (".", "..") or parts[-1].startswith("."):
        raise BadPath("empty, dot or hidden segment")
    return parts


def file_under(root: Path, parts: list[str]) -> Path | None:
    """``root/parts…`` when it is a file that still lies under ``root`` once every symlink
    is resolved; else None."""
    if not parts or parts[-1] == "":
        return None
    try:
        target = root.joinpath(*parts).resolve(strict=True)
    except (OSError, RuntimeError, ValueError):
        return None
    if not target.is_relative_to(root) or not target.is_file():
        return None
    return target


@dataclass
class ViewSite:
    """What one viewer serves: the bake's files by name, the model's folder, the textures
    folder (its .ktx2 files), and generated files by exact path (``view.json``, a model
    rewritten to use its KTX2 textures)."""

    bake_files: Mapping[str, Path]
    generated: Mapping[str, bytes]
    model_root: Path | None = None
    textures_root: Path | None = None
    web: Path = WEB
    _roots: dict[str, Path] = field(init=False)

    def __post_init__(self) -> None:
        self.web = self.web.resolve()
        self._roots = {"viewer": self.web / "viewer", "three": self.web / "three"}
        if self.model_root is not None:
            self._roots["model"] = self.model_root.resolve()
        # the bake's files resolved once (a symlink is followed to a file, never a folder)
        self.bake_files = {name: Path(p).resolve() for name, p in self.bake_files.items()}

    def lookup(self, raw: str) -> tuple[Path | bytes, str] | None:
        """(the file or bytes a request target names, its suffix), None for a 404; raises
        BadPath for a 400."""
        parts = url_segments(raw)
        if not parts:
            parts = ["viewer", "index.html"]
        key = "/".join(parts)
        if key in self.generated:
            return self.generated[key], Path(key).suffix.lower()
        head, rest = parts[0], parts[1:]
        if parts == ["iblkit-three.js"]:
            found = file_under(self.web, parts)
        elif head == "bake":
            path = self.bake_files.get("/".join(rest))
            found = path if path is not None and path.is_file() else None
        elif head == "textures" and self.textures_root is not None:
            found = file_under(self.textures_root.resolve(), rest) \
                if rest and rest[-1].lower().endswith(".ktx2") else None
        else:
            root = self._roots.get(head)
            found = file_under(root, rest) if root is not None else None
        return (found, found.suffix.lower()) if found is not None else None


def _handler(site: ViewSite, hosts: set[str]) -> type[http.server.BaseHTTPRequestHandler]:
    policy = content_security_policy((WEB / "viewer" / "index.html").read_bytes())

    class Handler(http.server.BaseHTTPRequestHandler):
        server_version = "iblkit-view"
        sys_version = ""

        def do_HEAD(self) -> None:
            self._answer(body=False)

        def do_GET(self) -> None:
            self._answer(body=True)

        def _answer(self, body: bool) -> None:
            try:
                host = self.headers.get("Host")
                if host is not None and host.lower() not in hosts:
                    self.send_error(400, "unexpected Host")
                    return
                try:
                    found = site.lookup(self.path)
                except BadPath:
                    self.send_error(400)
                    return
                if found is None:
                    self.send_error(404)
                    return
                what, suffix = found
                data = what if isinstance(what, bytes) else what.read_bytes()
                self.send_response(200)
                self.send_header("Content-Type", TYPES.get(suffix, "application/octet-stream"))
                self.send_header("Content-Length", str(len(data)))
                self.send_header("Cache-Control", "no-store")
                self.send_header("X-Content-Type-Options", "nosniff")
                self.send_header("Referrer-Policy", "no-referrer")
                self.send_header("Content-Security-Policy", policy)
                self.end_headers()
                if body:
                    self.wfile.write(data)
            except (BrokenPipeError, ConnectionResetError):
                pass  # the browser went away (a reload mid-transfer)
            except OSError as exc:
                log.warning("%s: %s", self.path, exc)
                with suppress(OSError):
                    self.send_error(500)

        def log_message(self, format: str, *args: object) -> None:
            log.debug("%s %s", self.address_string(), format % args)

    return Handler


class ViewServer(http.server.ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = False  # a port another server holds is an error, not shared

    def handle_error(self, request: object, client_address: object) -> None:
        log.debug("connection from %s ended with an error", client_address, exc_info=True)


def make_server(site: ViewSite, port: int = 0) -> ViewServer:
    """A server for ``site`` on 127.0.0.1:``port`` (0: a free port); not yet serving."""
    if not 0 <= port <= 65535:
        raise UsageError(f"--port {port}", "must be 0..65535")
    hosts: set[str] = set()  # filled once the port is known
    try:
        server = ViewServer((HOST, port), _handler(site, hosts))
    except OSError as exc:
        raise UsageError(f"--port {port}", f"cannot listen on {HOST}:{port} ({exc.strerror})"
                         ) from None
    bound = server.server_address[1]
    hosts.update({f"{HOST}:{bound}", f"localhost:{bound}"})
    return server


def url_of(server: ViewServer) -> str:
    return f"http://{HOST}:{server.server_address[1]}/"


@contextmanager
def serving(site: ViewSite, port: int = 0) -> Iterator[str]:
    """Serve ``site`` from a background thread; yields the page's URL (tests, benchmarks)."""
    server = make_server(site, port)
    thread = threading.Thread(target=server.serve_forever, daemon=True, name="iblkit-view")
    thread.start()
    try:
        yield url_of(server)
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def free_port() -> int:
    """A port free right now on 127.0.0.1 (for tests that start the CLI with --port)."""
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]
