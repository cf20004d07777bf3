"""The command-line tools: ``stressbot-train`` / ``python train.py`` and ``stressbot-evaluate`` / ``python
evaluate.py``.

Each module here is a thin argument parser over the library (:mod:`stressbot_gym.training`,
:mod:`stressbot_gym.evaluation`) and the policies (:mod:`stressbot_gym.agents`); it is the top layer, which
nothing else in the package imports. ``console_main`` is each tool's console-script entry point
(``[project.scripts]`` in pyproject.toml); the repository's ``train.py`` and ``evaluate.py`` call ``main``.
"""
