"""``iblkit view``'s server against raw HTTP (http.client and sockets, no browser): it serves the
page, three.js, the bake's listed files and the model's folder, and nothing else — traversal in
every spelling, absolute paths, symlinks out, NUL, backslashes, folders, other hosts and methods
get a 400/404/501 without a traceback; it listens on 127.0.0.1 only. And the CLI: it prints the
URL, serves, and stops on Ctrl-C (SIGINT) or SIGTERM with exit code 0 and no traceback."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import http_get as get
from iblkit.cache import content_hash
from iblkit.view.bundle import prepare
from iblkit.view.server import HOST, free_port, serving, url_segments

SECRET = b"not for the browser"


def fake_bake(folder: Path) -> Path:
    """A bake folder with a three target (placeholder bytes, real hashes): enough for the
    server and the CLI with --no-compare, which never decode them."""
    (folder / "three").mkdir(parents=True)
    files = {}
    for name in ("sky_pmrem.ktx2", "sky_skybox.ktx2"):
        data = f"placeholder {name}".encode()
        (folder / "three" / name).write_bytes(data)
        files[name] = {"bytes": len(data), "xxh3_128": content_hash(data)}
    manifest = {"iblkit": "test", "source": {"path": "sky.hdr"}, "products": {},
                "targets": {"three": {"version": "1", "folder": "three", "files": files,
                                      "specular": {"face_size": 8, "levels": 1,
                                                   "roughness": [0.0]}}}}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


@pytest.fixture
def site(tmp_path):
    bake = fake_bake(tmp_path / "bake")
    model_dir = tmp_path / "model"
    model_dir.mkdir()
    (model_dir / "thing.gltf").write_text('{"asset": {"version": "2.0"}}')
    (model_dir / "tex").mkdir()
    (model_dir / "tex" / "a.ktx2").write_bytes(b"ktx2")
    (model_dir / ".hidden").write_bytes(SECRET)
    (tmp_path / "secret.txt").write_bytes(SECRET)
    (bake / "three" / "unlisted.bin").write_bytes(SECRET)
    try:
        (model_dir / "out").symlink_to(tmp_path / "secret.txt")
        (model_dir / "outdir").symlink_to(tmp_path)
    except OSError:
        pass
    bundle = prepare(bake, tmp_path / "work", model=model_dir / "thing.gltf", compare=False)
    return bundle.site()


@pytest.fixture
def server(site):
    with serving(site) as url:
        yield int(url.rsplit(":", 1)[1].strip("/"))


def raw(port: int, request: bytes) -> bytes:
    """Bytes sent as they are (what http.client would refuse to send)."""
    with socket.create_connection((HOST, port), timeout=10) as s:
        s.sendall(request)
        chunks = []
        while True:
            b = s.recv(65536)
            if not b:
                break
            chunks.append(b)
    return b"".join(chunks)


def test_serves_the_page_three_the_bake_and_the_model(server):
    status, body, headers = get(server, "/")
    assert status == 200 and b"iblkit view" in body and headers["Content-Type"].startswith(
        "text/html")
    for target, kind in [("/viewer/viewer.js", "text/javascript"),
                         ("/three/build/three.module.js", "text/javascript"),
                         ("/three/LICENSE", "application/octet-stream"),
                         ("/iblkit-three.js", "text/javascript"),
                         ("/viewer/scene.json", "application/json"),
                         ("/bake/three/sky_pmrem.ktx2", "image/ktx2"),
                         ("/bake/manifest.json", "application/json"),
                         ("/model/thing.gltf", "model/gltf+json"),
                         ("/model/tex/a.ktx2", "image/ktx2")]:
        status, body, headers = get(server, target)
        assert status == 200 and body, target
        assert headers["Content-Type"].startswith(kind), (target, headers["Content-Type"])
        assert headers["Cache-Control"] == "no-store"
    status, body, _ = get(server, "/view.json")
    cfg = json.loads(body)
    assert (cfg["pmrem"], cfg["skybox"], cfg["model"]) == (
        "/bake/three/sky_pmrem.ktx2", "/bake/three/sky_skybox.ktx2", "/model/thing.gltf")
    assert get(server, "/bake/three/sky_pmrem.ktx2?x=1#y")[0] == 200  # query ignored
    status, body, headers = get(server, "/viewer/viewer.js", method="HEAD")
    assert status == 200 and body == b"" and int(headers["Content-Length"]) > 0


def test_every_answer_carries_a_policy_that_admits_only_the_page_s_own_import_map(server):
    import base64
    import hashlib

    status, page, headers = get(server, "/")
    assert status == 200
    policy = headers["Content-Security-Policy"]
    rules = dict(r.strip().split(" ", 1) for r in policy.split(";"))
    assert rules["default-src"] == "'self'" and rules["object-src"] == "'none'"
    assert rules["frame-ancestors"] == "'none'" and "unsafe-inline" not in policy
    # the one inline script is the import map: its hash, computed here from the served page
    start = page.index(b'<script type="importmap">') + len(b'<script type="importmap">')
    inline = page[start:page.index(b"</script>", start)]
    digest = base64.b64encode(hashlib.sha256(inline).digest()).decode()
    assert rules["script-src"].split() == ["'self'", f"'sha256-{digest}'", "'wasm-unsafe-eval'"]
    assert page.count(b"<script") == 2  # the import map and the module by src
    for target in ("/viewer/viewer.js", "/bake/three/sky_pmrem.ktx2", "/view.json"):
        assert get(server, target)[2]["Content-Security-Policy"] == policy, target


BAD_400 = [
    "/../secret.txt", "/model/../secret.txt", "/model/../../etc/passwd", "/%2e%2e/secret.txt",
    "/model/%2e%2e/secret.txt", "/model/%2E%2E%2Fsecret.txt", "/model/..%2fsecret.txt",
    "/model/.%2e/secret.txt", "/model//etc/passwd", "/model/%2fetc%2fpasswd",
    "/model/..\\secret.txt", "/model/%5c..%5csecret.txt", "/model/a%00.gltf",
    "/model/thing.gltf%00", "/model/.hidden", "/model/%2ehidden", "/model/./thing.gltf",
    "/model/%ff%fe", "/bake/../manifest.json", "/viewer/%0d%0aX-Injected:%201",
    "/model/C:%5cWindows%5cwin.ini", "/model/thing.gltf:stream", "/model/c%3a/x",
]
BAD_404 = [
    "/secret.txt", "/etc/passwd", "/model/", "/model/tex", "/model/tex/", "/model/out",
    "/model/outdir/secret.txt", "/bake/three/unlisted.bin", "/bake/three/", "/bake/",
    "/bake/three", "/viewer/", "/three/", "/three/build", "/model/%252e%252e/secret.txt",
    "/model/missing.glb", "/nothing", "/favicon.ico", "/model/tex/a.ktx2/",
    "//etc/passwd",  # http.server (3.11+) collapses leading slashes: /etc/passwd
]


@pytest.mark.parametrize("target", BAD_400)
def test_refuses_bad_paths_with_400(server, target):
    status, body, _ = get(server, target)
    assert status == 400, (target, status)
    assert SECRET not in body and b"Traceback" not in body


@pytest.mark.parametrize("target", BAD_404)
def test_nothing_outside_or_unlisted_is_found(server, target):
    status, body, _ = get(server, target)
    assert status == 404 or (status == 400 and target.startswith("//")), (target, status)
    assert SECRET not in body and b"Traceback" not in body and b"Directory listing" not in body


def test_raw_requests_absolute_forms_hosts_and_methods(server, capfd):
    # an absolute URL as the request target, and an absolute path with a drive letter
    for target in (b"http://127.0.0.1/../secret.txt", b"/C:/Windows/win.ini",
                   b"/C:%5cWindows%5cwin.ini", b"*"):
        reply = raw(server, b"GET " + target + b" HTTP/1.0\r\n\r\n")
        assert reply.split(b" ", 2)[1] in (b"400", b"404"), (target, reply[:60])
        assert SECRET not in reply
    # a raw backslash, a raw NUL, spaces, an oversized line (HTTP/1.1 with a valid Host)
    host = f"Host: 127.0.0.1:{server}".encode()
    for line, code in ((b"GET /model/..\\..\\secret.txt HTTP/1.1", b"400"),
                       (b"GET /model/a\x00b HTTP/1.1", b"400"), (b"GET /a b c d HTTP/1.1", b"400"),
                       (b"GET /" + b"a" * 70000 + b" HTTP/1.1", b"414")):
        reply = raw(server, line + b"\r\n" + host + b"\r\n\r\n")
        assert reply.split(b" ", 2)[1] == code, (line[:40], reply[:60])
        assert SECRET not in reply
    # not HTTP at all: http.server answers in HTTP/0.9 style (no status line), code 400
    assert b"Error code: 400" in raw(server, b"NONSENSE\r\n\r\n")
    # DNS rebinding: a page of another origin reaching 127.0.0.1 names its own host
    assert get(server, "/", headers={"Host": "evil.example:80"})[0] == 400
    assert get(server, "/", headers={"Host": f"localhost:{server}"})[0] == 200
    for method in ("POST", "PUT", "DELETE", "OPTIONS", "TRACE"):
        assert get(server, "/", method=method)[0] == 501
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err


def test_listens_on_loopback_only(site):
    with serving(site) as url:
        port = int(url.rsplit(":", 1)[1].strip("/"))
        assert url.startswith("http://127.0.0.1:")
        # the listening socket is bound to 127.0.0.1, not 0.0.0.0
        others = [a for a in _local_addresses() if not a.startswith("127.")]
        for address in others:
            with pytest.raises(OSError):
                socket.create_connection((address, port), timeout=2).close()


def _local_addresses() -> list[str]:
    try:
        out = subprocess.run(["hostname", "-I"], capture_output=True, text=True, timeout=5)
        return out.stdout.split()
    except (OSError, subprocess.SubprocessError):
        return []


def test_url_segments():
    assert url_segments("/") == []
    assert url_segments("/a/b%20c.ktx2?q") == ["a", "b c.ktx2"]
    for bad in ("/a/../b", "/%2e%2e", "a", "/a//b", "/a\\b", "/a%00", "/.git/config"):
        with pytest.raises(ValueError):
            url_segments(bad)


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_cli_prints_the_url_and_stops_cleanly(tmp_path, stop):
    bake = fake_bake(tmp_path / "bake")
    port = free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "iblkit", "view", str(bake), "--no-browser", "--no-compare",
         "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env)
    try:
        url = proc.stdout.readline().strip()
        assert url == f"http://127.0.0.1:{port}/", (url, proc.stderr.read() if not url else "")
        assert get(port, "/view.json")[0] == 200
        # a second viewer on the same port: one clear error line, exit 2
        second = subprocess.run(
            [sys.executable, "-m", "iblkit", "view", str(bake), "--no-browser", "--no-compare",
             "--port", str(port)], capture_output=True, text=True, timeout=60)
        assert second.returncode == 2 and second.stderr.startswith("iblkit: error: --port")
        assert "Traceback" not in second.stderr
        time.sleep(0.2)
        proc.send_signal(stop)
        _out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "viewer stopped" in err


def test_cli_bad_inputs_one_line(tmp_path):
    (tmp_path / "notes.txt").write_text("x")
    for args, code in [([str(tmp_path / "missing.exr")], 1), ([str(tmp_path / "notes.txt")], 1),
                       ([str(tmp_path), "--port", "70000"], 2), ([str(tmp_path)], 1)]:
        r = subprocess.run([sys.executable, "-m", "iblkit", "view", *args, "--no-browser"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == code, (args, r.stderr)
        assert r.stderr.startswith("iblkit: error: ") and len(r.stderr.splitlines()) == 1, \
            r.stderr


def test_the_page_loads_nothing_from_elsewhere():
    """Works offline: the page's own files name no other origin (the vendored three.js holds
    URLs only in comments and error texts, never in an import)."""
    import re

    from iblkit.view.server import WEB

    for f in sorted((WEB / "viewer").iterdir()):
        text = f.read_text("utf-8")
        assert not re.search(r"(?<![\w.])(https?:)?//[\w-]+\.", text), f.name
    imports = re.compile(r"""^import\s*['"]([^'"]+)['"]"""
                         r"""|^(?:import|export)\b[^;'"]*?\bfrom\s*['"]([^'"]+)['"]"""
                         r"""|\bimport\(\s*['"]([^'"]+)['"]""", re.M)
    found = 0
    for f in [*sorted((WEB / "three").rglob("*.js")), WEB / "iblkit-three.js"]:
        for groups in imports.findall(f.read_text("utf-8")):
            target = "".join(groups)
            assert target == "three" or target.startswith("."), (f.name, target)
            found += 1
    assert found >= 10  # the pattern sees the imports at all (15 in three r188)
