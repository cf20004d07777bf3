"""``python -m stressbot_gym``: what the package holds and how to run its tools.

python -m stressbot_gym              # an overview: the ids by family, the tools, where to read on
python -m stressbot_gym --ids        # every registered id, one per line (native, adapter, RL option)
python -m stressbot_gym --version
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from stressbot_gym import __version__
from stressbot_gym.registration import SPECS, adapter_ids, mixture_ids, rl_option_ids

FAMILIES = {
    "paper": "the paper's scenarios",
    "ladder": "the RL ladder, easier tasks up to the paper's",
    "scale": "large swarms",
}
TOOLS = (
    ("stressbot-evaluate", "every policy on the same seeded episodes: tables, CSV / JSON, plots, videos"),
    ("stressbot-train", "an SB3 agent (PPO, A2C, DQN, SAC, TD3, MaskablePPO) on a StressBot id"),
)


def overview() -> str:
    lines = [
        f"stressbot-gym {__version__}: group-based control of MicroStressBot swarms with one global signal",
        "",
    ]
    for family, what in FAMILIES.items():
        specs = [s for s in SPECS if s.family == family]
        lines.append(f"{what} ({len(specs)} ids):")
        lines += [f"  {s.id:<34} {s.description}" for s in specs]
        lines.append("")
    lines.append(
        f"plus {len(adapter_ids())} adapter ids (actions SB3 accepts), {len(rl_option_ids())} RL option "
        f"ids and {len(mixture_ids())} mixture id(s) for the generalist (python -m stressbot_gym --ids "
        "lists them all)"
    )
    lines += ["", "tools (each has --help; in a checkout also python train.py / python evaluate.py):"]
    lines += [f"  {name:<20} {what}" for name, what in TOOLS]
    lines += [
        "",
        'gymnasium.make("StressBot-Paper6-v0") after `import stressbot_gym`; the README and docs/ '
        "have the rest.",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m stressbot_gym", description=__doc__.splitlines()[0])
    p.add_argument("--ids", action="store_true", help="print every registered id, one per line")
    p.add_argument("--version", action="version", version=f"stressbot-gym {__version__}")
    args = p.parse_args(argv)
    if args.ids:
        print("\n".join([*(s.id for s in SPECS), *adapter_ids(), *rl_option_ids(), *mixture_ids()]))
    else:
        print(overview())
    return 0


if __name__ == "__main__":
    sys.exit(main())
