"""Model files are data: crafted payloads never run, legacy files need trust, conversion is exact."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shlex
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from tiny_model import ENV, META

import evaluate
from stressbot_gym import model_files
from stressbot_gym.agents.registry import DEFAULT_MODEL
from stressbot_gym.agents.sb3_policy import SB3Policy
from stressbot_gym.model_files import UnsafeModelError, inspect_model, load_model, save_model


class _Payload:
    """Unpickling this creates ``marker``: the harmless stand-in for an attacker's code."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(self.marker)}",))


def _rewrite(src: Path, dst: Path, edit=None, add: dict[str, bytes] | None = None, drop=()) -> Path:
    """Copy a model zip, editing members (``edit(name, bytes) -> bytes``), adding and dropping some."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            if name not in drop:
                data = zin.read(name)
                zout.writestr(name, edit(name, data) if edit else data)
        for name, data in (add or {}).items():
            zout.writestr(name, data)
    return dst


def _add_serialized(marker: Path):
    def edit(name: str, data: bytes) -> bytes:
        if name != "data":
            return data
        d = json.loads(data)
        d["evil"] = {
            ":type:": "<class 'x'>",
            ":serialized:": base64.b64encode(pickle.dumps(_Payload(marker))).decode(),
        }
        return json.dumps(d).encode()

    return edit


@pytest.fixture(scope="module")
def legacy(tmp_path_factory) -> Path:
    """A file as train.py wrote them before this format: SB3's pickled zip plus stressbot.json format 1."""
    model = PPO("MlpPolicy", gym.make("StressBot-OneRobot-Discrete-v0"), n_steps=32, batch_size=32, seed=1)
    model.learn(32)
    buf = io.BytesIO()
    model.save(buf)
    path = tmp_path_factory.mktemp("legacy") / "legacy.zip"
    with zipfile.ZipFile(buf, "a") as zf:
        zf.writestr("stressbot.json", json.dumps({"format": 1, **META}))
    path.write_bytes(buf.getvalue())
    return path


def _evaluate(capsys, spec: Path, out: Path, *extra: str, env: str = ENV) -> tuple[int, str]:
    rc = evaluate.main(["--env", env, "--episodes", "1", "--policies", str(spec), "--out", str(out),
                        "--no-plots", "--no-progress", *extra])  # fmt: skip
    return rc, capsys.readouterr().err


@pytest.fixture
def no_unpickling(monkeypatch):
    """Every unpickler raises: a refusal must come before any of them would run."""
    import cloudpickle
    import torch

    def boom(*args, **kwargs):
        raise AssertionError("something was unpickled")

    for mod, name in ((pickle, "loads"), (pickle, "load"), (cloudpickle, "loads"), (torch, "load")):
        monkeypatch.setattr(mod, name, boom)


def _check_refused(rc: int, err: str, out: Path, marker: Path, match: str) -> None:
    assert rc == 2, err
    assert err.startswith("evaluate.py: error:") and err.count("\n") == 1 and match in err, err
    assert not marker.exists(), "the payload ran"
    assert not out.exists()


def test_extra_serialized_field_never_runs(tiny, tmp_path, capsys, no_unpickling):
    marker = tmp_path / "marker"
    for src in (tiny, DEFAULT_MODEL):  # also the shipped model, as the issue crafted it
        crafted = _rewrite(src, tmp_path / f"crafted_{src.stem}.zip", edit=_add_serialized(marker))
        env = ENV if src == tiny else "StressBot-TwoRobots-v0"
        rc, err = _evaluate(capsys, crafted, tmp_path / "out", env=env)
        _check_refused(rc, err, tmp_path / "out", marker, "':serialized:'")


def test_pickled_vecnormalize_member_never_runs(tiny, tmp_path, capsys, no_unpickling):
    marker = tmp_path / "marker"
    crafted = _rewrite(tiny, tmp_path / "c.zip", add={"vecnormalize.pkl": pickle.dumps(_Payload(marker))})
    rc, err = _evaluate(capsys, crafted, tmp_path / "out")
    _check_refused(rc, err, tmp_path / "out", marker, "vecnormalize.pkl")


def test_sibling_vecnormalize_is_never_read(tiny, tmp_path, capsys):
    marker = tmp_path / "marker"
    run = tmp_path / "run"
    (run / "StressBot-OneRobot-v0").mkdir(parents=True)
    crafted = _rewrite(tiny, run / "best_model.zip", drop=("stressbot.json",))
    for sib in (run / "vecnormalize.pkl", run / "StressBot-OneRobot-v0" / "vecnormalize.pkl",
                run / "best_model" / "vecnormalize.pkl"):  # fmt: skip
        sib.parent.mkdir(exist_ok=True)
        sib.write_bytes(pickle.dumps(_Payload(marker)))
    rc, err = _evaluate(capsys, crafted, tmp_path / "out")
    _check_refused(rc, err, tmp_path / "out", marker, "stressbot.json")
    rc, err = _evaluate(capsys, crafted, tmp_path / "out", "--trust-model")  # trust never reaches siblings
    assert rc == 2 and not marker.exists(), err


def test_wrong_env_model_with_payload_is_refused_before_loading(
    legacy, tiny, tmp_path, capsys, no_unpickling
):
    marker = tmp_path / "marker"
    crafted = _rewrite(legacy, tmp_path / "c.zip", edit=_add_serialized(marker))
    rc, err = _evaluate(capsys, crafted, tmp_path / "out", env="StressBot-TwoRobots-v0")
    _check_refused(rc, err, tmp_path / "out", marker, "refusing to load")
    # A data-only file for another env is refused from its metadata, before torch reads a weight.
    rc, err = _evaluate(capsys, tiny, tmp_path / "out", env="StressBot-TwoRobots-v0")
    _check_refused(rc, err, tmp_path / "out", marker, "trained for another env")


def test_the_crafted_payloads_are_real(legacy, tiny, tmp_path):
    """With explicit trust SB3's loader runs them: the files above are dangerous, not just odd."""
    marker = tmp_path / "marker"
    load_model(_rewrite(legacy, tmp_path / "a.zip", edit=_add_serialized(marker)), trust_model=True)
    assert marker.exists()
    marker.unlink()
    crafted = _rewrite(tiny, tmp_path / "b.zip", add={"vecnormalize.pkl": pickle.dumps(_Payload(marker))})
    load_model(crafted, trust_model=True)
    assert marker.exists()


def test_tensor_members_are_read_weights_only(tiny, tmp_path, capsys):
    marker = tmp_path / "marker"

    def edit(name: str, data: bytes) -> bytes:
        if name != "policy.pth":
            return data
        import torch

        buf = io.BytesIO()
        torch.save({"x": _Payload(marker)}, buf)
        return buf.getvalue()

    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=edit)
    rc, err = _evaluate(capsys, crafted, tmp_path / "out")
    _check_refused(rc, err, tmp_path / "out", marker, "could not be loaded")


def test_metadata_that_is_not_an_object(tiny, tmp_path, capsys):
    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=lambda n, d: b"[1, 2]" if n == "stressbot.json" else d)
    rc, err = _evaluate(capsys, crafted, tmp_path / "out")
    assert rc == 2 and "holds a list, expected a JSON object" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_legacy_file_needs_trust_and_converts_exactly(legacy, tmp_path, capsys):
    with pytest.raises(UnsafeModelError, match="--trust-model"):
        inspect_model(legacy)
    rc, err = _evaluate(capsys, legacy, tmp_path / "refused")
    assert rc == 2 and "--trust-model" in err
    assert _evaluate(capsys, legacy, tmp_path / "trusted", "--trust-model")[0] == 0
    new = tmp_path / "new.zip"
    assert model_files.main(["convert", str(legacy), str(new)]) == 2 and not new.exists()  # no trust, no run
    assert model_files.main(["convert", str(legacy), str(new), "--trust-model"]) == 0
    old_model, _, _ = load_model(legacy, trust_model=True)
    new_model, meta, vn = load_model(new)
    assert meta["format"] == model_files.META_FORMAT and vn is None
    space = old_model.observation_space
    space.seed(3)
    obs = np.stack([space.sample() for _ in range(100)])
    a_old, _ = old_model.predict(obs, deterministic=True)
    a_new, _ = new_model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a_old, a_new)
    env = gym.make(ENV)
    action, _ = SB3Policy(env, new).predict(env.reset(seed=0)[0])
    env.unwrapped.check_action(action)  # a valid native (group, u) action


def test_save_load_keeps_training_state(tmp_path):
    """A data-only checkpoint restores schedules, policy keywords and optimizer: training goes on."""
    import torch
    from stable_baselines3.common.utils import LinearSchedule

    env = gym.make("StressBot-OneRobot-Discrete-v0")
    kw = {"activation_fn": torch.nn.ReLU, "net_arch": [16]}
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0, learning_rate=LinearSchedule(1e-3, 0, 1),
                clip_range=0.1, policy_kwargs=kw)  # fmt: skip
    model.learn(32)
    save_model(model, tmp_path / "m.zip", META)
    again, _, _ = load_model(tmp_path / "m.zip")
    assert again.policy_kwargs == kw and again.clip_range(1.0) == 0.1 and again.num_timesteps == 32
    assert again.lr_schedule(0.5) == model.lr_schedule(0.5)
    for k, v in model.policy.optimizer.state_dict()["state"].items():
        torch.testing.assert_close(again.policy.optimizer.state_dict()["state"][k]["exp_avg"], v["exp_avg"])
    again.set_env(env)
    again.learn(32, reset_num_timesteps=False)
    assert again.num_timesteps == 64


def test_unknown_classes_are_refused(tiny, tmp_path):
    def edit(name: str, data: bytes) -> bytes:
        if name != "stressbot.json":
            return data
        d = json.loads(data)
        d["sb3"]["policy_kwargs"] = {"activation_fn": {":class:": "os.system"}}
        return json.dumps(d).encode()

    with pytest.raises(ValueError, match="not allowed"):
        load_model(_rewrite(tiny, tmp_path / "c.zip", edit=edit))
