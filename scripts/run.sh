#!/usr/bin/env bash
# Install everything (scripts/setup.sh), then run the main job: evaluate.py on its defaults
# (every policy on the same seeded episodes of the default rung; results under results/evaluate/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python evaluate.py "$@"
