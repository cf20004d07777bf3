"""Which RL options matter: SB3 PPO / DQN trained with combinations of the RL options (options/wrappers.py).

    .venv/bin/python -m benchmarks.rl_ablation --quick                      # smoke: 2 configs, tiny runs
    .venv/bin/python -m benchmarks.rl_ablation --env StressBot-ThreeRobots-v0 --configs ego-ca --seeds 0 1 2
    .venv/bin/python -m benchmarks.rl_ablation --table                      # print the table, train nothing
    .venv/bin/python -m benchmarks.rl_ablation --demos --env StressBot-ThreeRobots-v0 --demo-episodes 10

Each (env, config, seed, steps) run trains one model with ``torch.set_num_threads(1)`` and 8 envs in
one process (``DummyVecEnv``), training env k seeded ``100000 + 10000 seed + k`` (as train.py does),
then evaluates it greedily on the held-out seeds ``0 .. 99`` (never used in training).  A finished
run is one row of the CSV (default ``results/rl_ablation.csv``), so an interrupted sweep resumes
where it stopped; ``--force`` re-runs.  The table gives, per (env, config), the mean over training
seeds and a 95 % t-interval: success, collision-free success (success with zero contacts in the
episode), collisions per episode, travel (summed distance driven), steps per episode, training wall
time.  The trained models go to ``runs/rl_ablation/<env>_<config>_s<seed>.pt``: the policy's tensors
only, read back with ``torch.load(weights_only=True)``, so a models folder someone sends runs no code.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks import harness

ROOT = harness.ROOT
TRAIN_SEED_BASE = 100_000  # train.py's: env k of seed s resets first with 100000 + 10000 s + k
EVAL_SEEDS = range(100)

PPO_KWARGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 4,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "ent_coef": 0.01,
    "clip_range": 0.2,
    "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}},
}
DQN_KWARGS: dict[str, Any] = {
    "learning_rate": 5e-4,
    "buffer_size": 200_000,
    "learning_starts": 5_000,
    "batch_size": 128,
    "train_freq": 4,
    "target_update_interval": 2_000,
    "exploration_fraction": 0.2,
    "exploration_final_eps": 0.02,
    "gamma": 0.99,
    "policy_kwargs": {"net_arch": [128, 128]},
}

# name -> (algo, make_rl_env options).  Names: obs (def | ego | egou = u_max scale), action (bin |
# struct), ca (collision-aware, clip) or turns (collision-aware keeping headings), shape (shaping),
# mask (CollisionFreeMask with sb3-contrib's MaskablePPO).
_MASK: dict[str, Any] = {
    "observation": "egocentric",
    "action": "discrete",
    "collision_aware": "clip",
    "mask": True,
}
CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "def-bin": ("ppo", {"observation": "default", "action": "discrete"}),
    "ego-bin": ("ppo", {"observation": "egocentric", "action": "discrete"}),
    "ego-bin-ca": ("ppo", {"observation": "egocentric", "action": "discrete", "collision_aware": "clip"}),
    "ego-struct-ca": (
        "ppo",
        {"observation": "egocentric", "action": "structured", "collision_aware": "clip"},
    ),
    "ego-struct-turns": (
        "ppo",
        {"observation": "egocentric", "action": "structured", "collision_aware": "turns"},
    ),
    "egou-bin-ca": (
        "ppo",
        {"observation": "egocentric", "scale": "u_max", "action": "discrete", "collision_aware": "clip"},
    ),
    "ego-bin-ca-shape": (
        "ppo",
        {
            "observation": "egocentric",
            "action": "discrete",
            "collision_aware": "clip",
            # potential-based shaping replaces the env's undiscounted progress term
            "reward": {"shaping": 1.0, "gamma": 0.99},
            "reward_weights": {"progress": 0.0},
        },
    ),
    "ego-bin-ca-mask": ("maskppo", _MASK),
    "dqn-ego-bin-ca": ("dqn", {"observation": "egocentric", "action": "discrete", "collision_aware": "clip"}),
    # Learning from NC-CA (stressbot_gym.training.imitation) and a curriculum (training.curriculum).
    "ego-bin-ca-bc": ("ppo", {"observation": "egocentric", "action": "discrete", "collision_aware": "clip"}),
    "ego-bin-ca-mask-bc": ("maskppo", _MASK),
    "ego-bin-ca-mask-dagger": ("maskppo", _MASK),
    "ego-bin-ca-mask-pad5": ("maskppo", {**_MASK, "pad_robots": 5}),
    "ego-bin-ca-mask-pad5-cur": ("maskppo", {**_MASK, "pad_robots": 5}),
}

# How a config trains beyond plain RL: "pretrain" = behaviour cloning from NC-CA demonstrations
# (``episodes`` expert episodes on demo seeds, executed with the expert's own input, labels projected on
# the allowed bins; only successful episodes cloned) before RL; "curriculum" = ``share`` of the env-step
# budget on the earlier ``rungs`` (split evenly), the rest on the config's env, each rung continuing
# from the last one's policy.  The budget (``--steps``) counts every RL env step on every rung; the
# demonstrations' expert steps are printed beside it.
METHODS: dict[str, dict[str, Any]] = {
    "ego-bin-ca-bc": {"pretrain": {"episodes": 100, "epochs": 20}},
    "ego-bin-ca-mask-bc": {"pretrain": {"episodes": 100, "epochs": 20}},
    # + 2 DAgger rounds of 10 learner episodes each, labelled by NC-CA, cloned again on the aggregate
    "ego-bin-ca-mask-dagger": {
        "pretrain": {"episodes": 100, "epochs": 20, "dagger_rounds": 2, "dagger_episodes": 10}
    },
    "ego-bin-ca-mask-pad5-cur": {"curriculum": {"rungs": ["StressBot-ThreeRobots-v0"], "share": 0.5}},
}

FIELDS = [
    "env",
    "config",
    "algo",
    "seed",
    "steps",
    "train_wall_s",
    "eval_episodes",
    "success",
    "cf_success",
    "collisions",
    "travel",
    "ep_steps",
    "finished_utc",
]


def ncca_expert(env: Any, seed: int) -> Any:
    """The expert of the ``-bc`` configs: NC-CA with its defaults, reading the exact state."""
    from stressbot_gym.agents.ncca import NCCAPolicy

    return NCCAPolicy(env, seed=seed, check_values=False)


def make_env(env_id: str, options: dict[str, Any]) -> Any:
    from stressbot_gym.options.wrappers import make_rl_env

    return make_rl_env(env_id, **options)


def evaluate(
    model: Any, env_id: str, options: dict[str, Any], seeds: range, deterministic: bool = True
) -> dict[str, float]:
    """Episodes on ``seeds`` (greedy unless ``deterministic=False``: then actions are sampled from the
    policy, seeded by ``model.set_random_seed(0)``): success, collision-free success, collisions,
    travel, steps (means)."""
    env = make_env(env_id, options)
    if not deterministic:
        model.set_random_seed(0)
    rows = []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        done, coll, steps, info = False, 0, 0, {}
        while not done:
            masks = {"action_masks": env.get_wrapper_attr("action_masks")()} if options.get("mask") else {}
            action, _ = model.predict(obs, deterministic=deterministic, **masks)
            obs, _, terminated, truncated, info = env.step(action)
            coll += int(info["collisions"])
            steps += 1
            done = terminated or truncated
        ok = bool(info["is_success"])
        rows.append((ok, ok and coll == 0, coll, float(info["travel"]), steps))
    env.close()
    k = len(rows)
    return {
        "success": sum(r[0] for r in rows) / k,
        "cf_success": sum(r[1] for r in rows) / k,
        "collisions": sum(r[2] for r in rows) / k,
        "travel": sum(r[3] for r in rows) / k,
        "ep_steps": sum(r[4] for r in rows) / k,
    }


def build_model(algo: str, env: Any, seed: int = 0) -> Any:
    """A fresh SB3 model of ``algo`` (``ppo``, ``maskppo``, ``dqn``) on ``env``, this script's settings."""
    from sb3_contrib import MaskablePPO
    from stable_baselines3 import DQN, PPO

    cls, kwargs = {"ppo": (PPO, PPO_KWARGS), "maskppo": (MaskablePPO, PPO_KWARGS), "dqn": (DQN, DQN_KWARGS)}[
        algo
    ]
    return cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kwargs)


def load_model(algo: str, options: dict[str, Any], env_id: str, file: Path) -> Any:
    """The model trained by :func:`train_one`, its weights read with ``torch.load(weights_only=True)``."""
    import torch

    model = build_model(algo, make_env(env_id, options))
    model.policy.load_state_dict(torch.load(file, map_location="cpu", weights_only=True))
    return model


def _row(env_id: str, name: str, algo: str, seed: int, steps: int, wall: float, n: int, result: dict) -> dict:
    return {
        "env": env_id,
        "config": name,
        "algo": algo,
        "seed": seed,
        "steps": steps,
        "train_wall_s": round(wall, 1),
        "eval_episodes": n,
        **{k: round(v, 4) for k, v in result.items()},
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _learn(model: Any, steps: int, desc: str) -> None:
    from stable_baselines3.common.callbacks import BaseCallback

    class Bar(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = harness.progress(total=steps, desc=desc, unit="step", mininterval=5)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    model.learn(total_timesteps=steps, callback=Bar())


def _venv(env_id: str, options: dict[str, Any], seed: int) -> Any:
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(lambda: make_env(env_id, options), n_envs=8, seed=TRAIN_SEED_BASE + 10_000 * seed)


def train_one(
    env_id: str,
    config: str,
    seed: int,
    steps: int,
    eval_seeds: range,
    save: Path | None,
    demo_cache: Path = ROOT / "runs" / "demos",
    demo_episodes: int | None = None,
    emit: Any = None,
) -> list[dict[str, Any]]:
    """Train one model and evaluate it; a model trained without the collision-aware option is also
    evaluated with it added (row ``<config>+shield``: the option as a safety shield at deployment).

    With a :data:`METHODS` entry: ``pretrain`` adds the row ``<config>@bc`` (the cloned policy before
    any RL, steps 0), ``curriculum`` the row ``<config>@transfer`` (the last earlier rung's policy on
    this env before fine-tuning, steps 0); ``emit(row)``, if given, gets each of those rows at once
    (so an interrupted run keeps them), the others are returned."""
    import torch

    from stressbot_gym.training.curriculum import transfer_policy
    from stressbot_gym.training.imitation import cached_demos, dagger, pretrain_policy

    torch.set_num_threads(1)
    algo, options = CONFIGS[config]
    method = METHODS.get(config, {})
    rows: list[dict[str, Any]] = []

    def early(row: dict[str, Any]) -> None:
        print(row["config"], {k: row[k] for k in FIELDS[5:12]}, flush=True)
        (emit or rows.append)(row)

    t0 = time.perf_counter()
    rl_steps = steps
    previous: Any = None
    if "curriculum" in method:
        cur = method["curriculum"]
        per_rung = int(steps * cur["share"]) // len(cur["rungs"])
        for k, rung in enumerate(cur["rungs"]):
            rung_venv = _venv(rung, options, seed + 1000 * (k + 1))  # other seeds than the target's
            rung_model = build_model(algo, rung_venv, seed)
            if previous is not None:
                transfer_policy(previous, rung_model, "the earlier rung", rung)
            _learn(rung_model, per_rung, f"{rung} (rung {k}) {config} s{seed}")
            rung_venv.close()
            previous = rung_model
            rl_steps -= per_rung
    venv = _venv(env_id, options, seed)
    model = build_model(algo, venv, seed)
    if previous is not None:
        transfer_policy(previous, model, method["curriculum"]["rungs"][-1], env_id)
        result = evaluate(model, env_id, options, eval_seeds)
        early(
            _row(
                env_id, f"{config}@transfer", algo, seed, 0, time.perf_counter() - t0, len(eval_seeds), result
            )
        )
    if "pretrain" in method:
        pre = method["pretrain"]
        env = make_env(env_id, options)
        n_demos = demo_episodes or pre["episodes"]
        demos, path = cached_demos(env, {"env": env_id, **options}, n_demos, demo_cache, ncca_expert)
        good = demos.successful()
        print(
            f"demos {path}: {demos.n_episodes} episodes, {demos.success.mean():.0%} successful, "
            f"{len(good):,} labelled steps cloned ({len(demos):,} expert steps in all)",
            flush=True,
        )
        stats = pretrain_policy(model, good, epochs=pre["epochs"], seed=seed)
        print("behaviour cloning", stats, flush=True)
        if pre.get("dagger_rounds"):
            _, history = dagger(
                model, env, good, ncca_expert, rounds=pre["dagger_rounds"], episodes=pre["dagger_episodes"],
                epochs=pre["epochs"], seed=seed,
            )  # fmt: skip
            print("DAgger", history, flush=True)
        env.close()
        result = evaluate(model, env_id, options, eval_seeds)
        early(_row(env_id, f"{config}@bc", algo, seed, 0, time.perf_counter() - t0, len(eval_seeds), result))
    _learn(model, rl_steps, f"{env_id} {config} s{seed}")
    wall = time.perf_counter() - t0
    if save is not None:  # the policy's tensors only: a models folder someone sends runs no code
        save.parent.mkdir(parents=True, exist_ok=True)
        torch.save(model.policy.state_dict(), save)
    variants = [(config, options)]
    if options.get("collision_aware") is None:
        variants.append((f"{config}+shield", {**options, "collision_aware": "clip"}))
    for name, opts in variants:
        result = evaluate(model, env_id, opts, eval_seeds)
        rows.append(_row(env_id, name, algo, seed, steps, wall, len(eval_seeds), result))
    venv.close()
    return rows


def run_key(row: dict[str, Any]) -> tuple[str, str, str, str]:
    """The identity of a run: ``(env, config, seed, steps)`` as the CSV holds them."""
    return (str(row["env"]), str(row["config"]), str(row["seed"]), str(row["steps"]))


def results(path: Path) -> harness.ResultRows:
    """The CSV of finished runs (resumable); a row without its finish time is not one, and is rerun."""
    return harness.ResultRows(path, run_key, FIELDS, keep=lambda r: bool(r.get("finished_utc")))


def read_rows(path: Path) -> list[dict[str, str]]:
    """Every finished run's row of the CSV at ``path`` (``[]`` when there is none)."""
    return [r for r in results(path).rows if r.get("finished_utc")]


def reevaluate_sampled(path: Path, models: Path, eval_seeds: range) -> None:
    """Add a ``<config>@sampled`` row (actions sampled from the policy) for every trained run in the CSV
    whose model file is still there and that has no such row yet."""
    log = results(path)
    for r in list(log.done.values()):
        config = r["config"]
        key = (r["env"], f"{config}@sampled", r["seed"], r["steps"])
        file = models / f"{r['env']}_{config}_s{r['seed']}.pt"
        if config not in CONFIGS or key in log or not file.exists():
            continue
        algo, options = CONFIGS[config]
        model = load_model(algo, options, r["env"], file)
        result = evaluate(model, r["env"], options, eval_seeds, deterministic=False)
        log.add({**r, "config": key[1], **{k: round(v, 4) for k, v in result.items()}})
        print(key[1], result, flush=True)


def table(rows: list[dict[str, str]]) -> str:
    groups: dict[tuple[str, str, str], list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault((r["env"], r["config"], r["steps"]), []).append(r)
    head = (
        "| env | config | steps | seeds | success % | coll.-free success % | collisions / ep "
        "| travel | steps / ep | train wall s |"
    )
    lines = [head, "|" + "---|" * 10]
    for (env, config, steps), rs in sorted(groups.items()):
        col = {k: [float(r[k]) for r in rs] for k in FIELDS[5:12]}
        lines.append(
            f"| {env} | {config} | {int(steps):,} | {','.join(r['seed'] for r in rs)} "
            f"| {harness.mean_pm(col['success'], True)} | {harness.mean_pm(col['cf_success'], True)} "
            f"| {harness.mean_pm(col['collisions'])} | {harness.mean_pm(col['travel'])} "
            f"| {harness.mean_pm(col['ep_steps'])} | {harness.mean_pm(col['train_wall_s'])} |"
        )
    return "\n".join(lines)


def demos_table(env_ids: list[str], episodes: int, cache: Path, config: str = "ego-bin-ca-mask") -> str:
    """Which states to label: for each env and execute mode of ``training/imitation.py``, NC-CA's
    success in that mode (``label``: its input projected on the allowed bins and executed), the labelled
    steps, the mean ``|u_label - u_expert|`` and the collection's wall time (0 when cached)."""
    from stressbot_gym.training.imitation import EXECUTE_MODES, cached_demos

    options = CONFIGS[config][1]
    lines = [
        "| env | execute | episodes | expert success % | labelled steps | mean abs u error | wall s |",
        "|---|---|---|---|---|---|---|",
    ]
    for env_id in env_ids:
        for mode in EXECUTE_MODES:
            env = make_env(env_id, options)
            t0 = time.perf_counter()
            d, _ = cached_demos(env, {"env": env_id, **options}, episodes, cache, ncca_expert, execute=mode)
            wall = time.perf_counter() - t0
            env.close()
            lines.append(
                f"| {env_id} | {mode} | {d.n_episodes} | {100 * d.success.mean():.0f} | {len(d):,} "
                f"| {d.u_error.mean():.3f} | {wall:.1f} |"
            )
            print(lines[-1], flush=True)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    p = harness.parser(__doc__, full_doc=True, quick="smoke run: 2,048 steps, 5 eval episodes, 3 demos")
    p.add_argument("--env", nargs="+", default=["StressBot-ThreeRobots-v0"], help="native ids")
    p.add_argument("--configs", nargs="+", default=["ego-bin", "ego-bin-ca"], choices=sorted(CONFIGS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0], help="training seeds")
    p.add_argument("--steps", type=int, default=1_500_000, help="env steps per training run")
    p.add_argument("--out", type=Path, default=ROOT / "results" / "rl_ablation.csv")
    p.add_argument("--models", type=Path, default=ROOT / "runs" / "rl_ablation", help="where models go")
    p.add_argument("--demo-episodes", type=int, help="NC-CA demonstrations of the -bc configs (default 100)")
    p.add_argument("--demo-cache", type=Path, default=ROOT / "runs" / "demos", help="demonstrations cache")
    p.add_argument("--force", action="store_true", help="re-run runs that are already in the CSV")
    p.add_argument("--table", action="store_true", help="only print the table of the CSV")
    p.add_argument("--sampled", action="store_true", help="re-evaluate saved models, actions sampled")
    p.add_argument(
        "--demos", action="store_true", help="only the NC-CA demonstrations table (--env, --demo-episodes)"
    )
    args = p.parse_args(argv)
    if args.quick:
        args.steps, eval_seeds = 2_048, range(5)
        args.demo_episodes = args.demo_episodes or 3
        if args.out == p.get_default("out"):
            args.out = ROOT / "results" / "rl_ablation_quick.csv"
        if args.models == p.get_default("models"):  # never overwrite a real run's model
            args.models = ROOT / "runs" / "rl_ablation_quick"
    else:
        eval_seeds = EVAL_SEEDS
    if args.demos:
        print(demos_table(args.env, args.demo_episodes or 10, args.demo_cache))
        return 0
    if args.sampled:
        reevaluate_sampled(args.out, args.models, eval_seeds)
    elif not args.table:
        log = results(args.out)
        todo = [
            (e, c, s)
            for e in args.env
            for c in args.configs
            for s in args.seeds
            if args.force or (e, c, str(s), str(args.steps)) not in log
        ]
        for i, (env_id, config, seed) in enumerate(todo, 1):
            print(f"[{i}/{len(todo)}] {env_id} {config} seed {seed}, {args.steps:,} steps", flush=True)
            save = args.models / f"{env_id}_{config}_s{seed}.pt"
            rows = train_one(
                env_id,
                config,
                seed,
                args.steps,
                eval_seeds,
                save,
                args.demo_cache,
                args.demo_episodes,
                emit=log.add,
            )
            for row in rows:
                log.add(row)
                print(row["config"], {k: row[k] for k in FIELDS[5:12]}, flush=True)
    print(table(read_rows(args.out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
