#!/usr/bin/env bash
# Install everything (scripts/setup.sh), then run the main job (results under results/):
#  1. evaluate.py on its defaults: NC-CA, NC, random and the shipped model on the default rung;
#  2. the hardest rung where a shipped learned model reached >= 80 % (the score benchmarks/ladder.py
#     recorded in stressbot_gym/models/scores.json for that very file, checked by its sha256), NC-CA beside it,
#     RUN_EPISODES (default 30) held-out episodes; skipped when that rung is the default one;
#  3. the paper-scenario comparison: NC-CA and NC on the paper's Random5, ObstaclesA/B and Paper6,
#     PAPER_EPISODES (default 3) episodes each, so the whole job stays a few minutes;
#  4. when the generalist is shipped (stressbot_gym/models/maskable_ppo_generalist.zip): it and NC-CA on
#     StressBot-Random14Easy-v0, a swarm size it never trained on, GENERALIST_EPISODES (default 3) episodes.
# With arguments only step 1 runs, as evaluate.py "$@".
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if [ "$#" -gt 0 ]; then
  exec .venv/bin/python evaluate.py "$@"
fi
.venv/bin/python evaluate.py
default_env="$(.venv/bin/python -c 'import evaluate; print(evaluate.DEFAULT_ENV)')"
hardest="$(.venv/bin/python -m benchmarks.ladder --hardest-shipped || true)"
echo
if [ -z "$hardest" ]; then
  echo "run.sh: no shipped learned model has a recorded score >= 80 % on any rung (stressbot_gym/models/scores.json)"
elif [ "$hardest" = "$default_env" ]; then
  echo "run.sh: the hardest rung where a shipped learned model reached >= 80 % is the default one, $hardest (above)"
else
  echo "run.sh: the hardest rung where a shipped learned model reached >= 80 %: $hardest"
  .venv/bin/python evaluate.py --env "$hardest" --policies ncca default-model --episodes "${RUN_EPISODES:-30}"
fi
echo
echo "run.sh: the paper's scenarios, NC-CA vs NC (${PAPER_EPISODES:-3} episodes each)"
.venv/bin/python -m benchmarks.ladder --rungs paper --baselines ncca nc --no-learned \
  --episodes "${PAPER_EPISODES:-3}" --out results/run_paper
if [ -f stressbot_gym/models/maskable_ppo_generalist.zip ]; then
  echo
  echo "run.sh: the generalist (trained on 2-6 robots) and NC-CA on 14 robots (${GENERALIST_EPISODES:-3} episodes)"
  .venv/bin/python evaluate.py --env StressBot-Random14Easy-v0 --policies generalist ncca \
    --episodes "${GENERALIST_EPISODES:-3}"
fi
