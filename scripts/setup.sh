#!/usr/bin/env bash
# Sets up a fresh Debian/Ubuntu machine for iblkit: system packages only when missing
# (Python venv support, a Vulkan loader and, when no Vulkan driver is present, Mesa's CPU
# driver lavapipe; Chromium, Node.js and npm for the browser tests), then a virtual
# environment in .venv with iblkit, its test extras and the Ray extra, and the engines' pinned
# npm packages in tests/engines/node_modules (npm ci, only when the lock file changed).
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
python3 -c 'import venv, ensurepip' 2>/dev/null || need_apt+=(python3-venv python3-pip)
ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1' || need_apt+=(libvulkan1)
has_icd=0
for d in /usr/share/vulkan/icd.d /etc/vulkan/icd.d /usr/local/share/vulkan/icd.d; do
  compgen -G "$d/*.json" >/dev/null && has_icd=1
done
[ -n "${VK_DRIVER_FILES:-}${VK_ICD_FILENAMES:-}" ] && has_icd=1
[ "$has_icd" = 1 ] || need_apt+=(mesa-vulkan-drivers)
# the Ray cluster tests bring up `lo` in a private network namespace (unshare is util-linux)
command -v ip >/dev/null || need_apt+=(iproute2)
# the browser tests (tests/engines): Debian's Chromium, driven by Playwright (never a browser of
# Playwright's own), and npm for the engines' packages
[ -x /usr/bin/chromium ] || need_apt+=(chromium)
command -v npm >/dev/null || need_apt+=(nodejs npm)
# pyktx, libktx's Python binding, is built from its source package (below): a C compiler and
# Python's headers
command -v cc >/dev/null || need_apt+=(gcc libc6-dev)
python3 -c 'import os, sys, sysconfig
sys.exit(not os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' ||
  need_apt+=(python3-dev)

if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing system packages: ${need_apt[*]}"
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends "${need_apt[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# ray: the optional `iblkit[ray]` executor, so its cluster tests run (about 80 MB, ~10 s)
.venv/bin/python -m pip install -q -e ".[test,ray]"
# Khronos' libktx as a Python loader (pyktx, a cffi binding; PyPI has only its sdist, which
# needs libktx's headers and library): built against the libktx.so.4 of the ktx tool in the
# shared folder the tests find (tests/testenv.py; CI has ../shared) and libktx 4.4.2's own
# headers (third_party/libktx-4.4.2), so the tests read every KTX2 product with libktx too.
# The library is copied into the venv (the extension's rpath points there). Without the
# shared tool the tests that need it skip (and fail where CI is set).
shared=$(.venv/bin/python -c 'import sys; sys.path.insert(0, "tests")
from testenv import SHARED_DATA; print(SHARED_DATA.parent)')
libktx=$shared/tools/ktx-4.4.2/lib/libktx.so.4
if [ -f "$libktx" ] && ! .venv/bin/python -c 'import pyktx' 2>/dev/null; then
  echo "setup: building pyktx 4.4.2 against $libktx"
  .venv/bin/python -m pip install -q wheel  # the sdist's setup.py builds through bdist_wheel
  mkdir -p .venv/lib/libktx
  cp "$libktx" .venv/lib/libktx/libktx.so.4
  ln -sf libktx.so.4 .venv/lib/libktx/libktx.so
  # built here every time, never from pip's wheel cache: a cached wheel keeps the rpath of the
  # venv it was built in (another checkout's, perhaps gone), and an installed but unloadable
  # pyktx must be replaced, not reported as satisfied
  LIBKTX_VERSION=4.4.2 LIBKTX_INCLUDE_DIR="$PWD/third_party/libktx-4.4.2/include" \
    LIBKTX_LIB_DIR="$PWD/.venv/lib/libktx" \
    .venv/bin/python -m pip install -q --no-build-isolation --no-binary pyktx --no-cache-dir \
      --force-reinstall --no-deps "pyktx==4.4.2"
  .venv/bin/python -c 'import pyktx' || { echo "setup: pyktx does not load" >&2; exit 1; }
fi
# the engines the browser tests load our products into, at the versions of package-lock.json
engines=tests/engines
if ! cmp -s "$engines/package-lock.json" "$engines/node_modules/.iblkit-installed-lock"; then
  echo "setup: installing the engines' npm packages ($engines/package-lock.json)"
  npm ci --prefix "$engines" --ignore-scripts --no-audit --no-fund --loglevel=error
  cp "$engines/package-lock.json" "$engines/node_modules/.iblkit-installed-lock"
fi
# an editable install leaves iblkit's own bytecode to the first import, which a machine with
# PYTHONDONTWRITEBYTECODE never writes: each process would compile it again (0.05-0.1 s)
.venv/bin/python -m compileall -q src >/dev/null
echo "setup: done ($(.venv/bin/iblkit --version))"
