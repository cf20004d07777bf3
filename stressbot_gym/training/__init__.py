"""Training SB3 agents on StressBot envs: the library behind ``train.py``.

- :mod:`.config`: :class:`~.config.TrainConfig`, the typed, checked settings of one run;
- :mod:`.hyperparams`: rl-zoo3 YAML files, zoo keys, schedules, the check of every value;
- :mod:`.policy_kwargs`: ``policy_kwargs`` read as data (never ``eval``);
- :mod:`.runs`: run folders (claimed, marked, locked), config.json, checkpoints, evaluations.csv;
- :mod:`.trainer`: the :class:`~.trainer.Trainer`, its callback, training-time evaluation, and
  :func:`~.trainer.start_run` / :func:`~.trainer.resume_run`;
- :mod:`.imitation`: NC-CA demonstrations (cached as npz), behaviour cloning and DAgger
  (``train.py --pretrain``);
- :mod:`.curriculum`: policy transfer between rungs and the rung-by-rung run (``train.py --curriculum``).

``config``, ``hyperparams``, ``policy_kwargs``, ``runs``, ``imitation`` and ``curriculum`` import
neither torch nor SB3 at import time; ``trainer`` does.
"""
