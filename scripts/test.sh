#!/usr/bin/env bash
# Set up everything, then run the test suite (pass --slow to include full-size runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
marker=(-m "not slow")
if [ "${1:-}" = "--slow" ]; then marker=(); shift; fi
set +e
.venv/bin/python -m pytest "${marker[@]}" "$@"
rc=$?
set -e
# pytest exits 5 when it collected no test: that is a failure, never a pass.
[ $rc -eq 5 ] && echo "test: no tests were collected" >&2
exit $rc
