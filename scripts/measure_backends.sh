#!/usr/bin/env bash
# evaluate.py's backends side by side on the same NC-CA episodes (docs/ray.md, "What scales"):
# in-process, 2 worker processes, a local 2-CPU Ray cluster; ROUNDS rounds, niced, with the load.
#   bash scripts/measure_backends.sh [EPISODES=6] [ROUNDS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
EPISODES=${1:-6}
ROUNDS=${2:-3}
PY=${PYTHON:-.venv/bin/python}
TMP=$(mktemp -d)
for round in $(seq "$ROUNDS"); do
  for mode in "--workers 1" "--workers 2" "--backend ray --workers 2"; do
    out="$TMP/$round-${mode// /_}"
    start=$(date +%s.%N)
    # shellcheck disable=SC2086
    line=$(nice -n 10 "$PY" evaluate.py --env StressBot-Random5-v0 --policies ncca --episodes "$EPISODES" \
      --no-plots --no-progress --out "$out" $mode 2>/dev/null | grep "episodes in")
    end=$(date +%s.%N)
    printf 'round %s | %-26s | %s | total %.1f s | load %s\n' "$round" "$mode" "${line%%;*}" \
      "$(echo "$end - $start" | bc)" "$(cut -d' ' -f1 /proc/loadavg)"
  done
done
rm -rf "$TMP"
