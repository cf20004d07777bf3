"""Evaluation as a library: the one episode runner, the resumable sweep, statistics and figures.

``evaluate.py`` is argument parsing over this package:

- :mod:`~stressbot_gym.evaluation.runner`: :func:`run_episode`, THE episode loop (evaluate, training-time
  evaluation, the replay recorder and the benchmarks all play episodes through it);
- :mod:`~stressbot_gym.evaluation.comparison`: every policy on the same seeded episodes, in a locked,
  tool-owned, resumable run folder, optionally in worker processes;
- :mod:`~stressbot_gym.evaluation.stats`: summaries with 95 % intervals, the printed table, CSV / JSONL;
- :mod:`~stressbot_gym.evaluation.plots`: the metric bars and trajectory figures.
"""

from stressbot_gym.evaluation.runner import ROW_FIELDS, make_env, run_episode
from stressbot_gym.evaluation.stats import SUMMARY_FIELDS, bootstrap_interval, summarize, wilson_interval

__all__ = [
    "ROW_FIELDS",
    "SUMMARY_FIELDS",
    "bootstrap_interval",
    "make_env",
    "run_episode",
    "summarize",
    "wilson_interval",
]
