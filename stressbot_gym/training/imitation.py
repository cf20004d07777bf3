"""Learning from the scripted expert: NC-CA demonstrations, behaviour cloning and DAgger for SB3 models.

The learner acts through a flat ``Discrete`` action adapter (``wrappers.DiscreteAction``, or a
``StructuredAction`` of form ``"discrete"``), possibly with the collision-aware option and the action
mask of :mod:`stressbot_gym.options.wrappers`; NC-CA (:class:`stressbot_gym.agents.ncca.NCCAPolicy`) plans a
continuous ``u``.  The label of a state is therefore a *projection* of the expert's action::

    label = argmin over the allowed actions i of  |u_i - u_expert| + (u_max + 1) [g_i != g_expert]

i.e. the nearest allowed bin of the expert's group (allowed: the env's ``action_masks()`` where it has
one, else every action), falling back to another group only when the mask forbids every bin of the
expert's.  Which states are labelled is the choice of :data:`EXECUTE_MODES`:

* ``"expert"``: the expert's own continuous action is executed (through the adapter's inner env), so
  the states are the expert's, but a learner acting with bins can drift off them;
* ``"label"``: the quantised label is executed, so every state is one the learner can reach; NC-CA
  re-plans from the actual state after each deviation (``NCPolicyBase`` follows a plan only while the
  state is where the plan predicted it), which makes these demonstrations slower to collect;
* ``"learner"`` (DAgger, :func:`dagger`): the model being trained acts and the expert only labels.

The expert is always queried from the env's exact current state, never from a stale plan.  The library
never imports the policies (``agents``, see tests/test_layering.py): callers pass the expert as a factory
``expert(env, seed) -> Policy``, e.g. ``lambda env, seed: NCCAPolicy(env, seed=seed, check_values=False)``
(``check_values=False``: the learner's observation may be egocentric; NC-CA reads the exact state).
Demonstrations are plain arrays (:class:`Demos`), cached as ``.npz`` (read with
``allow_pickle=False``) under a name keyed by every setting that changes them, saved every few
episodes so an interrupted collection resumes; episode ``k`` resets with ``seed_base + k``
(:data:`DEMO_SEED_BASE`, disjoint from the held-out seeds ``0..`` and the trainer's seeds).

:func:`pretrain_policy` trains the policy network of any SB3 ``OnPolicyAlgorithm`` (PPO, A2C,
sb3-contrib's ``MaskablePPO``) on them: cross-entropy on the labels (masked for a maskable policy, so
forbidden actions get no probability) plus, optionally, the critic regressed on the demonstrations'
discounted returns, so that RL fine-tuning does not start from a random critic.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from stressbot_gym.envs.adapters import discrete_adapter
from stressbot_gym.io import write_json_atomic
from stressbot_gym.training.config import (
    EVAL_SEED_BASE,
    EXECUTE_MODES,
    TRAIN_SEED_BASE,
    env_make_kwargs,
    make_env,
)

__all__ = [
    "DEMO_SEED_BASE",
    "EXECUTE_MODES",
    "Demos",
    "ExpertFactory",
    "ExpertLabeler",
    "cached_demos",
    "collect_demos",
    "dagger",
    "demos_file",
    "pretrain_policy",
]

DEMO_SEED_BASE = 700_000_000
"""Demonstration episode ``k`` resets with ``DEMO_SEED_BASE + k``: far above the held-out seeds
``0..`` and the training seeds ``TRAIN_SEED_BASE + 10_000 s + k``, below the periodic evaluation's
``EVAL_SEED_BASE + k``."""
assert TRAIN_SEED_BASE + 10_000 * 10_000 < DEMO_SEED_BASE < EVAL_SEED_BASE - 10_000_000
LABEL_RULE = "nearest-allowed-u-v1"
"""Names the projection of the expert's action (part of the cache key: a new rule, new files)."""
_SAVE_EVERY = 10  # episodes between saves of a collection in progress
ExpertFactory = Callable[[gym.Env, int], Any]
"""``expert(env, seed)``: a fresh expert policy (``predict(obs) -> ((group, u), state)``) for one episode."""


@dataclass(frozen=True)
class Demos:
    """Labelled states, one row per step, episodes in order."""

    obs: np.ndarray
    """``(N, *obs shape)`` float32: the learner's observation of the state."""
    actions: np.ndarray
    """``(N,)`` int64: the label (:class:`ExpertLabeler`)."""
    masks: np.ndarray
    """``(N, n_actions)`` bool: the allowed actions (all True for an env without a mask)."""
    rewards: np.ndarray
    """``(N,)`` float32: the reward of the step executed from the state."""
    episode: np.ndarray
    """``(N,)`` int64: the episode index ``k`` (its seed is ``seed_base + k``)."""
    last: np.ndarray
    """``(N,)`` bool: the step ended its episode (terminated or truncated)."""
    terminated: np.ndarray
    """``(N,)`` bool: the step ended its episode by termination (no bootstrap)."""
    u_error: np.ndarray
    """``(N,)`` float64: ``|u_label - u_expert|`` [length units] (0 where the label is the expert's)."""
    success: np.ndarray
    """``(E,)`` bool: episode ``k`` ended in success."""

    @property
    def n_episodes(self) -> int:
        return int(self.success.shape[0])

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def first(self, n_episodes: int) -> Demos:
        """The first ``n_episodes`` episodes."""
        keep = self.episode < n_episodes
        return Demos(**{f.name: getattr(self, f.name)[keep] for f in fields(self) if f.name != "success"},
                     success=self.success[:n_episodes])  # fmt: skip

    def successful(self) -> Demos:
        """Only the steps of episodes that ended in success (what the expert should be imitated on)."""
        keep = self.success[self.episode]
        return Demos(**{f.name: getattr(self, f.name)[keep] for f in fields(self) if f.name != "success"},
                     success=self.success)  # fmt: skip

    def returns(self, gamma: float) -> np.ndarray:
        """``(N,)`` discounted returns of the rest of each episode (0 after its last step)."""
        out = np.zeros(len(self), dtype=np.float64)
        acc = 0.0
        for i in range(len(self) - 1, -1, -1):
            if self.last[i]:
                acc = 0.0
            acc = float(self.rewards[i]) + gamma * acc
            out[i] = acc
        return out

    @staticmethod
    def concat(parts: list[Demos]) -> Demos:
        """The episodes of ``parts`` one after the other, renumbered."""
        offset, rows = 0, []
        for d in parts:
            rows.append({**{f.name: getattr(d, f.name) for f in fields(d)}, "episode": d.episode + offset})
            offset += d.n_episodes
        return Demos(**{k: np.concatenate([r[k] for r in rows]) for k in rows[0]})

    def save(self, path: Path, key: Mapping[str, Any]) -> None:
        """Write ``path`` (npz: arrays only, plus the settings ``key`` as a JSON string), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        arrays = {f.name: getattr(self, f.name) for f in fields(self)}
        np.savez_compressed(tmp, key=np.array(json.dumps(dict(key), sort_keys=True)), **arrays)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path, key: Mapping[str, Any] | None = None) -> Demos:
        """Read a file written by :meth:`save` (no pickle); ``ValueError`` if its settings differ from
        ``key`` or it lacks an array."""
        with np.load(Path(path), allow_pickle=False) as data:
            names = [f.name for f in fields(cls)]
            missing = [n for n in ("key", *names) if n not in data.files]
            if missing:
                raise ValueError(f"{path} is not a demonstrations file: it lacks {', '.join(missing)}")
            if key is not None and json.loads(str(data["key"])) != json.loads(json.dumps(dict(key))):
                raise ValueError(f"{path} holds demonstrations of other settings: {data['key']!s}")
            return cls(**{n: np.asarray(data[n]) for n in names})


# --------------------------------------------------------------------------- labels
class ExpertLabeler:
    """Projects a native expert action ``(g, u)`` on the allowed actions of a ``Discrete`` adapter."""

    def __init__(self, env: gym.Env) -> None:
        self.adapter = discrete_adapter(env)
        decoded = [self.adapter.action(i) for i in range(int(env.action_space.n))]
        self.group = np.array([int(g) for g, _ in decoded])
        self.u = np.array([float(np.asarray(u).reshape(())) for _, u in decoded])
        self.u_max = float(self.adapter.unwrapped.scenario.u_max)

    def label(self, group: int, u: float, mask: np.ndarray | None = None) -> int:
        """The nearest allowed action (see the module docstring); ties go to the lowest index."""
        cost = np.abs(self.u - float(u)) + (self.u_max + 1.0) * (self.group != int(group))
        if mask is not None and np.any(mask):
            cost = np.where(mask, cost, np.inf)
        return int(np.argmin(cost))


def _masks(env: gym.Env) -> np.ndarray | None:
    try:
        fn = env.get_wrapper_attr("action_masks")
    except AttributeError:
        return None
    return np.asarray(fn(), dtype=bool)


def _episode(
    env: gym.Env,
    labeler: ExpertLabeler,
    seed: int,
    execute: str,
    make_expert: ExpertFactory,
    learner: Callable[[np.ndarray, np.ndarray | None], int] | None,
) -> tuple[dict[str, list[Any]], bool]:
    obs, _ = env.reset(seed=seed)
    expert = make_expert(env, seed)
    limit = getattr(env.spec, "max_episode_steps", None)
    rows: dict[str, list[Any]] = {
        k: [] for k in ("obs", "actions", "masks", "rewards", "last", "term", "err")
    }
    n_actions = int(env.action_space.n)
    done, steps, info = False, 0, {}
    while not done:
        mask = _masks(env)
        (g, u_arr), _ = expert.predict(obs)
        u = float(np.asarray(u_arr).reshape(()))
        a = labeler.label(g, u, mask)
        if execute == "expert":
            # Past the adapter (and the mask, which only restricts the learner): the expert's own input.
            obs1, r, term, trunc, info = labeler.adapter.env.step((g, np.array([u])))
        else:
            act = a if execute == "label" else learner(obs, mask)  # type: ignore[misc]
            obs1, r, term, trunc, info = env.step(act)
        steps += 1
        trunc = bool(trunc) or (limit is not None and steps >= limit)
        rows["obs"].append(np.asarray(obs, dtype=np.float32))
        rows["actions"].append(a)
        rows["masks"].append(mask if mask is not None else np.ones(n_actions, dtype=bool))
        rows["rewards"].append(float(r))
        rows["term"].append(bool(term))
        rows["err"].append(abs(labeler.u[a] - u))
        done = bool(term) or trunc
        rows["last"].append(done)
        obs = obs1
    return rows, bool(info.get("is_success", False))


def collect_demos(
    env: gym.Env,
    n_episodes: int,
    expert: ExpertFactory,
    *,
    seed_base: int = DEMO_SEED_BASE,
    first_episode: int = 0,
    execute: str = "expert",
    learner: Callable[[np.ndarray, np.ndarray | None], int] | None = None,
    progress: bool = True,
    on_chunk: Callable[[Demos], None] | None = None,
) -> Demos:
    """Episodes ``first_episode .. n_episodes - 1`` of ``expert`` on ``env`` (seed ``seed_base + k``;
    the expert's own seed is the episode's).

    Args:
        env: the learner's single env (a ``Discrete`` adapter, optionally masked); its state is reset.
        execute: ``"expert"`` | ``"label"`` (:data:`EXECUTE_MODES`) or ``"learner"`` (then ``learner``
            ``(obs, mask) -> action index`` acts and the expert labels: DAgger).
        expert: the factory of the expert (:data:`ExpertFactory`).
        on_chunk: called with everything collected so far every few episodes and at the end.
    """
    if execute not in (*EXECUTE_MODES, "learner"):
        raise ValueError(f"execute must be one of {(*EXECUTE_MODES, 'learner')}, got {execute!r}")
    if execute == "learner" and learner is None:
        raise ValueError("execute='learner' needs a learner (obs, mask) -> action")
    from tqdm import tqdm

    labeler = ExpertLabeler(env)
    parts: list[dict[str, Any]] = []
    wins: list[bool] = []

    def gathered() -> Demos:
        def cat(k: str, dtype: Any) -> np.ndarray:
            return np.asarray([x for p in parts for x in p[k]], dtype=dtype)

        n_act = int(env.action_space.n)
        obs_shape = env.observation_space.shape or ()
        return Demos(
            obs=cat("obs", np.float32).reshape(-1, *obs_shape),
            actions=cat("actions", np.int64),
            masks=cat("masks", bool).reshape(-1, n_act),
            rewards=cat("rewards", np.float32),
            episode=np.asarray([p["k"] for p in parts for _ in p["actions"]], dtype=np.int64),
            last=cat("last", bool),
            terminated=cat("term", bool),
            u_error=cat("err", np.float64),
            success=np.asarray(wins, dtype=bool),
        )

    bar = tqdm(
        range(first_episode, n_episodes), desc=f"NC-CA demos ({execute})", unit="ep", disable=not progress
    )
    for k in bar:
        rows, ok = _episode(env, labeler, seed_base + k, execute, expert, learner)
        parts.append({**rows, "k": k - first_episode})
        wins.append(ok)
        bar.set_postfix(success=f"{np.mean(wins):.0%}", steps=sum(len(p["actions"]) for p in parts))
        if on_chunk is not None and (len(wins) % _SAVE_EVERY == 0 or k == n_episodes - 1):
            on_chunk(gathered())
    bar.close()
    return gathered()


def demos_file(cache_dir: Path, key: Mapping[str, Any]) -> Path:
    """The cache file of the settings ``key`` (a JSON-able dict): ``ncca_<env>_<hash>.npz``."""
    text = json.dumps(dict(key), sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    env = str(key.get("env", "env")).replace("/", "_")
    return Path(cache_dir) / f"ncca_{env}_{digest}.npz"


def cached_demos(
    env: gym.Env,
    env_key: Mapping[str, Any],
    n_episodes: int,
    cache_dir: Path,
    expert: ExpertFactory,
    *,
    expert_key: str = "ncca",
    expert_options: Mapping[str, Any] | None = None,
    execute: str = "expert",
    seed_base: int = DEMO_SEED_BASE,
    progress: bool = True,
) -> tuple[Demos, Path]:
    """The first ``n_episodes`` demonstrations of NC-CA on ``env``, from the cache where it has them.

    ``env_key`` describes ``env`` (id and options), ``expert_key`` and ``expert_options`` the expert that
    ``expert`` builds (its name and options), for the cache key; the key also holds ``execute``,
    ``seed_base``, the label rule and the spaces.  Episodes are deterministic per seed, so a file with
    more episodes serves a smaller request and a smaller one is extended
    (collection saves every few episodes: an interrupted one resumes).
    """
    if execute not in EXECUTE_MODES:
        raise ValueError(f"execute must be one of {EXECUTE_MODES}, got {execute!r}")
    if isinstance(n_episodes, bool) or int(n_episodes) != n_episodes or n_episodes < 1:
        raise ValueError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    key = {
        **dict(env_key),
        "execute": execute,
        "seed_base": int(seed_base),
        "expert": expert_key,
        "expert_options": dict(expert_options or {}),
        "label_rule": LABEL_RULE,
        "obs_shape": list(env.observation_space.shape or ()),
        "n_actions": int(env.action_space.n) if isinstance(env.action_space, spaces.Discrete) else None,
    }
    path = demos_file(cache_dir, key)
    have: Demos | None = Demos.load(path, key) if path.is_file() else None
    if have is not None and have.n_episodes >= n_episodes:
        return have.first(n_episodes), path

    def save(new: Demos) -> None:
        (Demos.concat([have, new]) if have is not None else new).save(path, key)

    new = collect_demos(
        env,
        n_episodes,
        expert,
        seed_base=seed_base,
        first_episode=have.n_episodes if have is not None else 0,
        execute=execute,
        progress=progress,
        on_chunk=save,
    )
    return (Demos.concat([have, new]) if have is not None else new), path


# --------------------------------------------------------------------------- behaviour cloning
def _is_maskable(policy: Any) -> bool:
    try:
        from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
    except ImportError:  # sb3-contrib is optional
        return False
    return isinstance(policy, MaskableActorCriticPolicy)


def pretrain_policy(
    model: Any,
    demos: Demos,
    *,
    epochs: int = 10,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    value_coef: float = 0.5,
    seed: int = 0,
    progress: bool = True,
) -> dict[str, float]:
    """Behaviour cloning of ``demos`` into ``model.policy`` (any SB3 on-policy actor-critic).

    Minimises ``-log pi(label | s)`` (the distribution masked by the demos' masks for a maskable
    policy) plus ``value_coef`` times the squared error of the critic against the demonstrations'
    returns discounted with ``model.gamma`` (0 skips the critic).  Adam with ``learning_rate`` and no
    gradient clipping (a joint clip would let the critic's large early errors shrink the actor's steps;
    Adam scales each parameter's step anyway); batches drawn from a generator seeded by ``seed``.
    Returns the final epoch's mean losses and the label accuracy of the greedy action.
    """
    import torch
    import torch.nn.functional as F

    if len(demos) == 0:
        raise ValueError("no demonstrations to clone (did every expert episode fail?)")
    policy = model.policy
    space = model.action_space
    if not isinstance(space, spaces.Discrete) or demos.masks.shape[1] != space.n:
        raise ValueError(f"the demonstrations' {demos.masks.shape[1]} actions do not fit the model's {space}")
    if tuple(demos.obs.shape[1:]) != tuple(model.observation_space.shape):
        raise ValueError(
            f"the demonstrations' observations {demos.obs.shape[1:]} do not fit the model's "
            f"{model.observation_space.shape}"
        )
    maskable = _is_maskable(policy)
    device = policy.device
    obs = torch.as_tensor(demos.obs, device=device)
    act = torch.as_tensor(demos.actions, device=device)
    masks = demos.masks
    ret = torch.as_tensor(demos.returns(float(model.gamma)), dtype=torch.float32, device=device)
    opt = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    rng = np.random.default_rng(seed)
    policy.set_training_mode(True)
    stats: dict[str, float] = {}
    from tqdm import tqdm

    bar = tqdm(range(epochs), desc="behaviour cloning", unit="epoch", disable=not progress)
    for _ in bar:
        order = rng.permutation(len(demos))
        sums = {"bc_loss": 0.0, "value_loss": 0.0, "accuracy": 0.0}
        for start in range(0, len(order), batch_size):
            idx = order[start : start + batch_size]
            if maskable:
                dist = policy.get_distribution(obs[idx], action_masks=masks[idx])
            else:
                dist = policy.get_distribution(obs[idx])
            loss_pi = -dist.log_prob(act[idx]).mean()
            loss_v = (
                F.mse_loss(policy.predict_values(obs[idx]).flatten(), ret[idx])
                if value_coef
                else torch.zeros((), device=device)
            )
            loss = loss_pi + value_coef * loss_v
            opt.zero_grad()
            loss.backward()
            opt.step()
            with torch.no_grad():
                greedy = dist.distribution.probs.argmax(dim=-1)
            w = len(idx) / len(order)
            sums["bc_loss"] += w * loss_pi.item()
            sums["value_loss"] += w * loss_v.item()
            sums["accuracy"] += w * float((greedy == act[idx]).float().mean())
        stats = sums
        bar.set_postfix(loss=f"{sums['bc_loss']:.3f}", acc=f"{sums['accuracy']:.2f}")
    bar.close()
    policy.set_training_mode(False)
    return stats


def dagger(
    model: Any,
    env: gym.Env,
    demos: Demos,
    expert: ExpertFactory,
    *,
    rounds: int,
    episodes: int,
    seed_base: int = DEMO_SEED_BASE + 50_000_000,
    deterministic: bool = True,
    progress: bool = True,
    **bc: Any,
) -> tuple[Demos, list[dict[str, float]]]:
    """DAgger: ``rounds`` times, the model plays ``episodes`` episodes on ``env`` (seeds
    ``seed_base + 10_000 r + k``), NC-CA labels every visited state, and the policy is cloned again
    on everything gathered (``bc``: :func:`pretrain_policy` options).  Returns the aggregate and each
    round's statistics (``learner_success``: the share of its episodes the model finished)."""
    history: list[dict[str, float]] = []

    def act(obs: np.ndarray, mask: np.ndarray | None) -> int:
        kw = {"action_masks": mask} if _is_maskable(model.policy) and mask is not None else {}
        a, _ = model.predict(obs, deterministic=deterministic, **kw)
        return int(np.asarray(a).reshape(()))

    for r in range(rounds):
        new = collect_demos(
            env,
            episodes,
            expert,
            seed_base=seed_base + 10_000 * r,
            execute="learner",
            learner=act,
            progress=progress,
        )
        demos = Demos.concat([demos, new])
        stats = pretrain_policy(model, demos, progress=progress, **bc)
        history.append({**stats, "round": r, "learner_success": float(new.success.mean())})
    return demos, history


DEMO_CACHE = Path("runs") / "demos"
"""Where ``train.py --pretrain`` caches demonstrations (beside ``runs/train``)."""


def pretrain_trainer(
    trainer: Any, expert: ExpertFactory, cache_dir: Path = DEMO_CACHE, progress: bool = True
) -> dict[str, Any]:
    """``trainer.config.pretrain`` applied to a freshly built run: demonstrations (cached in
    ``cache_dir``) of ``expert`` (the factory of ``pre["expert"]``), behaviour cloning (and DAgger rounds)
    into ``trainer.model``; writes
    ``pretrain.json`` into the run folder and a checkpoint at step 0, so a resume keeps the clone."""

    cfg = trainer.config
    pre = cfg.pretrain
    env = make_env(cfg)
    try:
        key = {"env": cfg.train_env_id, "env_kwargs": env_make_kwargs(cfg)}
        demos, path = cached_demos(
            env, key, pre["episodes"], cache_dir, expert, expert_key=pre["expert"], execute=pre["execute"],
            progress=progress,
        )  # fmt: skip
        good = demos.successful()
        bc = {"epochs": pre["epochs"], "seed": cfg.seed, "progress": progress}
        stats: dict[str, Any] = pretrain_policy(trainer.model, good, **bc)
        history: list[dict[str, float]] = []
        if pre["dagger_rounds"]:
            rounds = {"rounds": pre["dagger_rounds"], "episodes": pre["dagger_episodes"]}
            _, history = dagger(trainer.model, env, good, expert, **rounds, **bc)
    finally:
        env.close()
    report = {
        **pre,
        "demos_file": str(path),
        "demo_episodes": demos.n_episodes,
        "expert_success": float(demos.success.mean()),
        "cloned_steps": len(good),
        "expert_steps": len(demos),
        "mean_u_error": float(demos.u_error.mean()),
        "bc": stats,
        "dagger": history,
    }
    write_json_atomic(trainer.run_dir / "pretrain.json", report)
    trainer.save_checkpoint()
    return report
