#!/usr/bin/env bash
# Install everything (scripts/setup.sh), then lint and run the test suite on every core (pytest-xdist).
#   bash scripts/test.sh           every test (what CI runs)
#   bash scripts/test.sh --fast    the unit tier only: no `slow` or `integration` test (tests/conftest.py)
# Other arguments go to pytest. Each test file runs whole in one worker (--dist loadfile), so its
# module fixtures are built once; the 20 slowest tests are reported at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
tier=()
if [ "${1:-}" = "--fast" ]; then
  shift
  tier=(-m "not slow and not integration")
fi
bash scripts/setup.sh
# numba keeps each compiled kernel on disk (cache=True); fill that cache once, one part per core, while
# ruff runs, instead of in every test worker (scripts/warm_jit.py; seconds when already warm).
.venv/bin/python scripts/warm_jit.py --part 1 &
w1=$!
.venv/bin/python scripts/warm_jit.py --part 2 &
w2=$!
trap 'kill $w1 $w2 2>/dev/null || true' EXIT
.venv/bin/ruff check .
.venv/bin/ruff format --check .
wait $w1 $w2 || echo "[test] warm_jit.py failed; the tests report why"
.venv/bin/python -m pytest -n auto --dist loadfile --durations=20 ${tier[@]+"${tier[@]}"} "$@"
