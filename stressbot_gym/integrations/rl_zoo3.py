"""rl-zoo3 scripts with the stressbot-gym ids registered: ``python -m stressbot_gym.integrations.rl_zoo3``.

``rl_zoo3.train`` and ``rl_zoo3.enjoy`` take ``--gym-packages stressbot_gym``; ``rl_zoo3.record_video``
(and ``record_training``) have no such option and gymnasium has no plugin hook, so they cannot see
the ids on their own.  This launcher imports ``stressbot_gym`` and then runs the named rl-zoo3
module as ``__main__`` with the remaining arguments::

    python -m stressbot_gym.integrations.rl_zoo3 record_video --algo ppo \\
        --env StressBot-OneRobot-Discrete-v0 -f logs --exp-id 1 -n 500 -o videos

rl-zoo3 imports ``requests`` without declaring it: install the ``rl_zoo3`` (or ``dev``) extra.
"""

from __future__ import annotations

import runpy
import sys

from stressbot_gym.integrations.common import require

SCRIPTS = ("train", "enjoy", "record_video", "record_training")


def main(argv: list[str] | None = None) -> None:
    """Run ``rl_zoo3.<script>`` with ``argv[1:]`` as its command line (``argv``: default ``sys.argv[1:]``)."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] not in SCRIPTS:
        got = repr(args[0]) if args else "nothing"
        raise SystemExit(
            f"usage: python -m stressbot_gym.integrations.rl_zoo3 {{{','.join(SCRIPTS)}}} [ARGS ...]; "
            f"got {got}"
        )
    require("rl_zoo3", "rl_zoo3")
    require("requests", "rl_zoo3")
    import stressbot_gym  # noqa: F401  (registers the ids)

    script = args[0]
    sys.argv = [f"rl_zoo3.{script}", *args[1:]]
    runpy.run_module(f"rl_zoo3.{script}", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
