#!/usr/bin/env bash
# Set up everything, then run the main job on the sample bundled with the package.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/iblkit gpu
.venv/bin/iblkit demo -o demo-out "$@"
