#!/usr/bin/env bash
# Regenerate the documentation gallery (docs/_static/gallery/*.gif): each GIF is one episode rendered by
# `evaluate.py --video 0 --video-format gif` (the numpy rasteriser, one frame per step, policies side by
# side), copied from the run folder. docs/gallery.md shows each GIF with the command below that made it.
#   bash scripts/gallery.sh                 set up .venv (scripts/setup.sh) first, then render
#   PYTHON_BIN=/path/to/python bash scripts/gallery.sh    use that interpreter and skip the setup
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${PYTHON_BIN:-}" ]; then
  bash scripts/setup.sh
  PYTHON_BIN=.venv/bin/python
fi
dest=docs/_static/gallery
mkdir -p "$dest"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# name  env id  seed  policies...
render() {
  local name=$1 env=$2 seed=$3
  shift 3
  echo "[gallery] $name: evaluate.py --env $env --seed $seed --episodes 1 --policies $* --video 0 --video-format gif"
  "$PYTHON_BIN" evaluate.py --env "$env" --seed "$seed" --episodes 1 --policies "$@" \
    --video 0 --video-format gif --no-plots --no-progress --out "$work/$name"
  cp "$work/$name/video_episode0.gif" "$dest/$name.gif"
}

render tworobots StressBot-TwoRobots-v0 1 ncca default-model
render threerobots StressBot-ThreeRobots-v0 0 ncca default-model
render random5easy StressBot-Random5Easy-v0 2 default-model
render obstacleseasy StressBot-ObstaclesEasy-v0 3 default-model
render paper6 StressBot-Paper6-v0 0 ncca
ls -l "$dest"
