"""The generalist: one MaskablePPO policy for every swarm size and group count.

A specialist's MLP reads a flat vector whose length and order are fixed by one rung's robots and
groups.  :class:`GeneralistPolicy` instead reads the observation as a set of robot *tokens* and scores
each group from its members, so the same weights play a swarm of any size ``n`` and any ``m <= 8``
groups (docs/generalist.md).

Input: the ``Generalist`` option's observation (:data:`stressbot_gym.options.rl_options.GENERALIST`
with ``pad_robots``): ``N`` rows of :data:`TOKEN_FEATURES` features, robot-major, each

``goal_dist, goal_cos, goal_sin, cos_theta, sin_theta, member_0 .. member_7, gap_robot, gap_obstacle,
gap_wall, present``

(:mod:`stressbot_gym.options.features`; lengths in units of ``u_max``, member bits written for 8 groups,
``present`` 0 on the padding rows).  ``N`` is read off the observation's length at every call, so a
model trained on 6 rows plays 30 (the masks below make padding rows count for nothing).

Network, with ``H = embed_dim`` and ``p_i`` the presence bit:

1. encoder: ``e_i = MLP(x_i)`` (two ReLU layers of ``H``) over the token without its member bits, and
   with the number of groups robot ``i`` is in (``/ 8``) instead: which groups it is in only enters
   through step 3, so relabelling the groups permutes their logits and nothing else;
2. context: ``h_i = MLP([e_i, mean_p(e)])``, where ``mean_p`` averages over the present robots;
3. group ``j`` with members ``b_ij p_i``: ``z_j = [mean over members of h, max over members of h,
   mean over the others of h, mean_p(h), share of robots in j, 1 if j is empty]``;
4. actor: ``logits[j, k] = MLP(z_j)[k]`` for the ``n_bins`` inputs ``k``, the same MLP for every group
   (a group is scored by who is in it, not by its label; the groups the env lacks are masked off by
   the ``Generalist`` option's ``action_masks()``);
5. critic: ``V = Linear(ReLU(Linear([mean_p(h), max_p(h)])))``.

Every pooling is a masked mean or max over robots, so permuting the robots (rows and their member
bits together) leaves every logit and the value unchanged, relabelling the groups (the same
permutation of every row's member bits) permutes the groups' logits, and padding rows change nothing
(``tests/test_networks.py``).  Only torch and stable-baselines3 / sb3-contrib here (no gymnasium, no
env): :mod:`stressbot_gym.model_files` names :class:`GeneralistPolicy` as a data-only policy alias.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

__all__ = [
    "GROUPS",
    "MEMBER_OFFSET",
    "TOKEN_FEATURES",
    "GeneralistPolicy",
    "SwarmNet",
]

GROUPS = 8
"""Groups the tokens' member bits and the action are written for (Table I's largest m, 254 robots)."""
MEMBER_OFFSET = 5
"""Column of ``member_0`` in a token (after goal distance, goal bearing and heading)."""
TOKEN_FEATURES = MEMBER_OFFSET + GROUPS + 3 + 1
"""Features per robot token: 5, the 8 member bits, 3 gaps, ``present``."""

_NEG = -1e9  # the max over an empty set of members: masked out before it is used


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class SwarmNet(nn.Module):
    """Robot tokens -> per-group logits and a value latent (the module docstring's steps 1-5).

    Plays the role of SB3's ``MlpExtractor`` in :class:`GeneralistPolicy`: ``forward`` returns
    ``(latent_pi, latent_vf)``, where ``latent_pi`` already is the ``(B, groups * n_bins)`` logits.

    Args:
        n_bins: inputs offered per group (the binned action's ``n_bins``).
        embed_dim: width ``H`` of every hidden layer.
        groups: groups of the tokens and the action (:data:`GROUPS`).
        token_features: features per token (:data:`TOKEN_FEATURES`).
    """

    def __init__(
        self, n_bins: int, embed_dim: int = 64, groups: int = GROUPS, token_features: int = TOKEN_FEATURES
    ) -> None:
        super().__init__()
        h = int(embed_dim)
        self.n_bins, self.groups, self.token_features = int(n_bins), int(groups), int(token_features)
        # the member bits are read as a set (step 3), never by label: the encoder sees how many groups a
        # robot is in, not which
        self.encoder = _mlp([self.token_features - self.groups + 1, h, h])
        self.mixer = _mlp([2 * h, h, h])
        self.group_head = nn.Sequential(_mlp([4 * h + 2, h]), nn.Linear(h, self.n_bins))
        self.value_head = _mlp([2 * h, h])
        self.latent_dim_pi = self.groups * self.n_bins
        self.latent_dim_vf = h

    def tokens(self, features: th.Tensor) -> th.Tensor:
        """``(B, N * F)`` flat observations -> ``(B, N, F)``; ``ValueError`` if ``F`` does not divide."""
        size = features.shape[-1]
        if size % self.token_features:
            raise ValueError(
                f"an observation of {size} values is not whole rows of {self.token_features} token "
                "features; the generalist plays the Generalist option's observation (pad_robots set)"
            )
        return features.reshape(features.shape[0], size // self.token_features, self.token_features)

    def _trunk(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        x = self.tokens(features)
        present = x[..., -1:].clamp(0.0, 1.0)  # (B, N, 1)
        count = present.sum(dim=1).clamp(min=1.0)  # (B, 1)
        bits = x[..., MEMBER_OFFSET : MEMBER_OFFSET + self.groups]
        own = th.cat(
            (
                x[..., :MEMBER_OFFSET],
                x[..., MEMBER_OFFSET + self.groups :],
                bits.sum(-1, keepdim=True) / self.groups,
            ),
            -1,
        )
        e = self.encoder(own) * present
        ctx = e.sum(dim=1) / count
        h = self.mixer(th.cat((e, ctx[:, None, :].expand_as(e)), dim=-1)) * present
        pooled = h.sum(dim=1) / count
        return x, present, h, pooled

    def _value_latent(self, present: th.Tensor, h: th.Tensor, pooled: th.Tensor) -> th.Tensor:
        top = th.where(present > 0, h, th.full_like(h, _NEG)).amax(dim=1)
        top = th.where(present.sum(dim=1) > 0, top, th.zeros_like(top))
        return self.value_head(th.cat((pooled, top), dim=-1))

    def _logits(self, x: th.Tensor, present: th.Tensor, h: th.Tensor, pooled: th.Tensor) -> th.Tensor:
        members = x[..., MEMBER_OFFSET : MEMBER_OFFSET + self.groups].clamp(0.0, 1.0) * present  # (B, N, M)
        others = (1.0 - members) * present
        n_mem = members.sum(dim=1)  # (B, M)
        n_oth = others.sum(dim=1)
        mean_mem = th.einsum("bnm,bnh->bmh", members, h) / n_mem.clamp(min=1.0)[..., None]
        mean_oth = th.einsum("bnm,bnh->bmh", others, h) / n_oth.clamp(min=1.0)[..., None]
        masked = th.where(members[..., None] > 0, h[:, :, None, :], th.full_like(h[:, :, None, :], _NEG))
        max_mem = masked.amax(dim=1)  # (B, M, H)
        empty = (n_mem == 0).to(h.dtype)
        max_mem = max_mem * (1.0 - empty)[..., None]
        share = n_mem / present.sum(dim=1).clamp(min=1.0)
        z = th.cat(
            (
                mean_mem,
                max_mem,
                mean_oth,
                pooled[:, None, :].expand_as(mean_mem),
                share[..., None],
                empty[..., None],
            ),
            dim=-1,
        )
        return self.group_head(z).reshape(x.shape[0], self.groups * self.n_bins)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        x, present, h, pooled = self._trunk(features)
        return self._logits(x, present, h, pooled), self._value_latent(present, h, pooled)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        x, present, h, pooled = self._trunk(features)
        return self._logits(x, present, h, pooled)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        _x, present, h, pooled = self._trunk(features)
        return self._value_latent(present, h, pooled)


class GeneralistPolicy(MaskableActorCriticPolicy):
    """sb3-contrib's masked actor-critic with :class:`SwarmNet` in place of the MLP (policy alias
    ``"GeneralistPolicy"`` of ``maskable_ppo``; ``policy_kwargs`` ``embed_dim`` and the optimiser's).

    The observation space must be whole :data:`TOKEN_FEATURES`-rows and the action ``Discrete(groups *
    n_bins)``; both are checked here.  At play time any number of rows is accepted (call
    ``get_distribution`` / ``predict_values`` on the tensor; SB3's ``predict`` checks the training shape).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        embed_dim: int = 64,
        ortho_init: bool = False,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        shape = getattr(observation_space, "shape", None)
        if (
            not isinstance(observation_space, spaces.Box)
            or len(shape or ()) != 1
            or shape[0] % TOKEN_FEATURES
        ):
            raise ValueError(
                f"GeneralistPolicy needs a flat Box of whole {TOKEN_FEATURES}-feature robot rows (the "
                f"Generalist option with pad_robots), got {observation_space}"
            )
        if not isinstance(action_space, spaces.Discrete) or int(action_space.n) % GROUPS:
            raise ValueError(
                f"GeneralistPolicy needs a Discrete({GROUPS} * n_bins) action (pad_groups={GROUPS}), "
                f"got {action_space}"
            )
        if isinstance(embed_dim, bool) or int(embed_dim) != embed_dim or embed_dim < 1:
            raise ValueError(f"embed_dim must be a positive integer, got {embed_dim!r}")
        self.embed_dim = int(embed_dim)
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=[],
            ortho_init=ortho_init,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = SwarmNet(int(self.action_space.n) // GROUPS, self.embed_dim)

    def _build(self, lr_schedule: Schedule) -> None:
        self._build_mlp_extractor()
        # The extractor's actor output already is the logits; the critic's a hidden layer.
        self.action_net = nn.Identity()
        self.value_net = nn.Linear(self.mlp_extractor.latent_dim_vf, 1)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def act(
        self, observation: np.ndarray, action_masks: np.ndarray | None, deterministic: bool = True
    ) -> int:
        """The action for one observation of any number of rows (what SB3's ``predict`` does for the
        training shape): the most likely allowed action, or a sample with ``deterministic=False``."""
        obs = th.as_tensor(np.asarray(observation, dtype=np.float32).reshape(1, -1), device=self.device)
        masks = None if action_masks is None else np.asarray(action_masks, dtype=bool).reshape(1, -1)
        with th.no_grad():
            dist = self.get_distribution(obs, action_masks=masks)
            return int(dist.get_actions(deterministic=deterministic).reshape(()).item())

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        fixed = ("net_arch", "activation_fn", "features_extractor_class", "features_extractor_kwargs")
        for key in (*fixed, "normalize_images"):
            data.pop(key, None)
        data.update(embed_dim=self.embed_dim)
        return data
