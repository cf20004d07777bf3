"""The former home of the compiled contact and step kernels, kept so that old import paths work.

The contact kernels (the transcription of the collision geometry) are in
:mod:`stressbot_gym.sim.contact_kernels`, beside the geometry; the step stages (actuation, the
per-robot pass and observation, sums, rewards, the single env's step) are in
:mod:`stressbot_gym.batched.step_kernels`.  Every name here is the same object as there.
"""

from __future__ import annotations

from stressbot_gym.batched.step_kernels import actuate_exact, post_step, rewards, row_sums, step_single
from stressbot_gym.sim.contact_kernels import StaticWorld, free_inputs, static_world, sweep_batch

__all__ = [
    "StaticWorld",
    "actuate_exact",
    "free_inputs",
    "post_step",
    "rewards",
    "row_sums",
    "static_world",
    "step_single",
    "sweep_batch",
]
