"""``python train.py ...`` from a checkout: the same tool as the ``stressbot-train`` console script.

Its code, options and examples: :mod:`stressbot_gym.commands.train` (or ``python train.py --help``).
"""

import sys

from stressbot_gym.commands.train import DEFAULT_ALGO, DEFAULT_ENV, build_parser, main  # noqa: F401

if __name__ == "__main__":
    sys.exit(main())
