"""``python evaluate.py ...`` from a checkout (the main job): the tool ``stressbot-evaluate`` installs.

Its code, options and examples: :mod:`stressbot_gym.commands.evaluate` (``python evaluate.py --help``).
"""

import sys

from stressbot_gym.commands.evaluate import (  # noqa: F401
    DEFAULT_ENV,
    DEFAULT_EPISODES,
    DEFAULT_POLICIES,
    build_parser,
    main,
)

if __name__ == "__main__":
    sys.exit(main())
