"""A hostile model file is one clear ``ValueError``: bounded zips and JSON, sane settings, finite weights.

Each file here is a small real model with members rewritten the way an attacker would; the loader must
refuse it before it costs memory, with one message that says what was wrong (and, through
``evaluate.py``, one error line and exit status 2), never a traceback of another kind.
"""

from __future__ import annotations

import io
import json
import struct
import tracemalloc
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3 import PPO
from tiny_model import ENV, META

import evaluate
from stressbot_gym import model_files
from stressbot_gym.agents.sb3_policy import SB3Policy
from stressbot_gym.limits import LimitError
from stressbot_gym.model_files import (
    ALGOS,
    BadModelError,
    algo_class,
    inspect_model,
    load_model,
    read_metadata,
    save_model,
)


@pytest.fixture
def no_torch_load(monkeypatch):
    """``torch.load`` raises: a refusal must come before any tensor is read."""
    import torch

    def boom(*args, **kwargs):
        raise AssertionError("a tensor member was read")

    monkeypatch.setattr(torch, "load", boom)


def _rewrite(src: Path, dst: Path, edit=None, add: dict[str, bytes] | None = None, compress=None) -> Path:
    """Copy a model zip, editing members (``edit(name, bytes) -> bytes``) and adding some."""
    kind = zipfile.ZIP_DEFLATED if compress is None else compress
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", compression=kind) as zout:
        for name in zin.namelist():
            data = zin.read(name)
            zout.writestr(name, edit(name, data) if edit else data)
        for name, data in (add or {}).items():
            zout.writestr(name, data)
    return dst


def _edit_json(member: str, change):
    def edit(name: str, data: bytes) -> bytes:
        if name != member:
            return data
        d = json.loads(data)
        change(d)
        return json.dumps(d).encode()

    return edit


def _edit_tensors(member: str, change):
    import torch

    def edit(name: str, data: bytes) -> bytes:
        if name != member:
            return data
        state = torch.load(io.BytesIO(data), weights_only=True)
        change(state)
        buf = io.BytesIO()
        torch.save(state, buf)
        return buf.getvalue()

    return edit


def _declare_size(path: Path, member: str, size: int) -> None:
    """Overwrite the unpacked size that ``member``'s local header and directory entry declare."""
    raw = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        offset = zf.getinfo(member).header_offset
    assert raw[offset : offset + 4] == b"PK\x03\x04"
    struct.pack_into("<I", raw, offset + 22, size)
    pos = raw.find(b"PK\x01\x02")
    while pos >= 0:
        (name_len,) = struct.unpack_from("<H", raw, pos + 28)
        if raw[pos + 46 : pos + 46 + name_len] == member.encode():
            struct.pack_into("<I", raw, pos + 24, size)
            break
        pos = raw.find(b"PK\x01\x02", pos + 4)
    else:
        raise AssertionError(f"no directory entry for {member}")
    path.write_bytes(bytes(raw))


def _evaluate_error(capsys, spec: Path, out: Path) -> str:
    rc = evaluate.main(["--env", ENV, "--episodes", "1", "--policies", str(spec), "--out", str(out),
                        "--no-plots", "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("evaluate.py: error:") and err.count("\n") == 1, err
    assert not out.exists()
    return err


# --------------------------------------------------------------------------- 1. size limits of the zip
def test_a_member_larger_than_the_limit_is_refused_before_it_is_read(
    tiny, tmp_path, monkeypatch, no_torch_load
):
    bomb = _rewrite(
        tiny, tmp_path / "bomb.zip", add={"filler": bytes(4 << 20)}
    )  # 4 MiB of zeros, 4 KiB zipped
    assert bomb.stat().st_size < 200_000
    monkeypatch.setattr(model_files, "MODEL_MEMBER_BYTES", 1 << 20)
    for call in (inspect_model, load_model, read_metadata):
        with pytest.raises(LimitError, match=r"member 'filler' .* is 4,194,304, above the limit of 1,048,576 "
                                             r"\(MODEL_MEMBER_BYTES\).*--trust-model"):  # fmt: skip
            call(bomb)


def test_a_header_claiming_gigabytes_is_refused_from_the_header(tiny, tmp_path, capsys, no_torch_load):
    crafted = _rewrite(tiny, tmp_path / "c.zip")
    _declare_size(crafted, "policy.pth", 0xFFFF_FFF0)
    with pytest.raises(LimitError, match=r"policy.pth.*4,294,967,280, above the limit of 268,435,456"):
        inspect_model(crafted)
    assert "MODEL_MEMBER_BYTES" in _evaluate_error(capsys, crafted, tmp_path / "out")


def test_a_header_that_understates_a_bomb_never_inflates_it(tiny, tmp_path):
    """The directory says 1 KB; the deflated data inflates to 128 MiB: reads stop at what it declared."""
    bomb = bytes(128 << 20)
    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=lambda n, d: bomb if n == "policy.pth" else d)
    assert crafted.stat().st_size < 1 << 20
    _declare_size(crafted, "policy.pth", 1000)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"policy.pth"):
            load_model(crafted)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 32 << 20, f"{peak:,} bytes allocated while refusing a 1 KB member"


def test_the_members_are_bounded_in_all(tiny, tmp_path, monkeypatch, no_torch_load):
    with zipfile.ZipFile(tiny) as zf:
        total = sum(i.file_size for i in zf.infolist())
    assert tiny.stat().st_size < total - 1  # else the file's own size is refused first
    monkeypatch.setattr(model_files, "MODEL_TOTAL_BYTES", total - 1)
    with pytest.raises(
        LimitError, match=rf"total size of the members .* is {total:,}, above .*MODEL_TOTAL_BYTES"
    ):
        inspect_model(tiny)
    assert inspect_model(tiny, trust_model=True).algo == "ppo"  # trust lifts the size limits, nothing else


def test_trust_lifts_the_size_limits(tiny, tmp_path, monkeypatch):
    monkeypatch.setattr(model_files, "MODEL_MEMBER_BYTES", 1000)
    with pytest.raises(LimitError):
        load_model(tiny)
    model, meta, _ = load_model(tiny, trust_model=True)
    assert meta["env_id"] == ENV and model.policy is not None


def test_too_many_members(tiny, tmp_path, capsys, no_torch_load):
    crafted = _rewrite(tiny, tmp_path / "c.zip", add={f"x{i}": b"" for i in range(64)})
    with pytest.raises(
        LimitError, match=r"number of members .* is 71, above the limit of 64 \(MODEL_MEMBERS\)"
    ):
        inspect_model(crafted)
    assert "MODEL_MEMBERS" in _evaluate_error(capsys, crafted, tmp_path / "out")


def test_a_huge_central_directory_is_refused_before_zipfile_parses_it(tiny, tmp_path, no_torch_load):
    raw = bytearray(_rewrite(tiny, tmp_path / "c.zip").read_bytes())
    end = raw.rfind(b"PK\x05\x06")
    struct.pack_into("<I", raw, end + 12, 0x7FFF_FFFF)  # the directory "size" the end record declares
    (tmp_path / "c.zip").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="central directory"):
        inspect_model(tmp_path / "c.zip")


def test_only_stored_or_deflated_members(tiny, tmp_path):
    crafted = _rewrite(tiny, tmp_path / "c.zip", compress=zipfile.ZIP_LZMA)
    with pytest.raises(ValueError, match="compression method 14; model files use stored or deflate"):
        inspect_model(crafted)


def test_a_tensor_archive_with_too_many_records(tiny, tmp_path, monkeypatch):
    monkeypatch.setattr(model_files, "TENSOR_RECORDS", 5)
    with pytest.raises(LimitError, match=r"number of records of .*pth .* \(TENSOR_RECORDS\)"):
        load_model(tiny)


def test_a_json_member_is_parsed_within_json_bytes(tiny, tmp_path, monkeypatch):
    monkeypatch.setattr(model_files, "JSON_BYTES", 500)
    with pytest.raises(LimitError, match=r"stressbot.json.*above the limit of 500 \(JSON_BYTES\)"):
        read_metadata(tiny)


# --------------------------------------------------------------------------- 2. one line, never a traceback
def test_stressbot_json_nested_200000_deep(tiny, tmp_path, capsys, no_torch_load):
    deep = b"[" * 200_000 + b"]" * 200_000
    for member in ("stressbot.json", "data"):
        crafted = _rewrite(
            tiny, tmp_path / f"{member}.zip", edit=lambda n, d, m=member: deep if n == m else d
        )
        with pytest.raises(LimitError, match=f"{member} is nested too deeply"):
            load_model(crafted)
    err = _evaluate_error(capsys, crafted, tmp_path / "out")
    assert "nested too deeply" in err


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1e400", "out of range"),
        ("NaN", "not a JSON number"),
        ("true", "format is True; expected an integer"),
        ('"2"', "format is '2'; expected an integer"),
        ("2.0", "format is 2.0; expected an integer"),
        ("[2]", "format is \\[2\\]; expected an integer"),
        ("3", "format is 3, newer than this loader's 2"),
    ],
)
def test_a_format_that_is_no_integer(tiny, tmp_path, capsys, text, match, no_torch_load):
    def edit(name: str, data: bytes) -> bytes:
        return (
            data.replace(b'"format": 2', f'"format": {text}'.encode(), 1)
            if name == "stressbot.json"
            else data
        )

    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=edit)
    with pytest.raises(ValueError, match=match):
        inspect_model(crafted)
    with pytest.raises(ValueError, match=match):
        read_metadata(crafted)
    _evaluate_error(capsys, crafted, tmp_path / "out")


def test_memory_errors_end_as_one_line(tiny, tmp_path, capsys, monkeypatch):
    """A bomb past every limit (or a small machine) is a MemoryError somewhere: still one message."""
    import torch

    def oom(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(torch, "load", oom)
    with pytest.raises(ValueError, match=r"could not be loaded as a PPO model .*MemoryError"):
        load_model(tiny)
    _evaluate_error(capsys, tiny, tmp_path / "out1")
    monkeypatch.setattr(json, "loads", oom)
    with pytest.raises(LimitError, match="does not fit in memory"):
        inspect_model(tiny)
    _evaluate_error(capsys, tiny, tmp_path / "out2")


@pytest.mark.parametrize(
    ("where", "value", "match"),
    [
        ("observation_space", {"type": "Box", "low": 0, "high": 1, "shape": [10**7], "dtype": "float32"},
         "SPACE_ELEMENTS"),
        ("observation_space", {"type": "Box", "low": 0, "high": 1, "shape": [2] * 40, "dtype": "float32"},
         "SPACE_DIMS"),
        ("observation_space", {"type": "Box", "low": [0], "high": [1], "shape": [1], "dtype": "object"},
         "dtype 'object'"),
        ("observation_space", {"type": "Box", "low": [0], "high": [1], "shape": [-1], "dtype": "float32"},
         "positive integers"),
        ("observation_space", {"type": "Box", "low": [1000], "high": [1], "shape": [1], "dtype": "int8"},
         "out of bounds"),
        ("action_space", {"type": "Discrete", "n": 10**30}, "SPACE_CHOICES"),
        ("action_space", {"type": "Discrete", "n": 1.5}, "expected 1 <= n"),
        ("action_space", {"type": "MultiDiscrete", "nvec": [10**6, 10**6]}, "SPACE_CHOICES"),
        ("action_space", {"type": "MultiDiscrete", "nvec": [2**70]}, "expected integers"),
        ("action_space", {"type": "MultiBinary", "n": [10**4, 10**4]}, "SPACE_ELEMENTS"),
        ("action_space", [1, 2], "expected a JSON object"),
        ("action_space", None, "expected a JSON object"),
    ],
)  # fmt: skip
def test_spaces_are_bounded_and_checked(tiny, tmp_path, where, value, match, no_torch_load):
    crafted = _rewrite(
        tiny, tmp_path / "c.zip", edit=_edit_json("stressbot.json", lambda d: d["sb3"].update({where: value}))
    )
    with pytest.raises(ValueError, match=match):
        inspect_model(crafted)


@pytest.mark.parametrize(
    ("section", "match"),
    [
        ({"policy_kwargs": {"net_arch": [100_000]}}, "NET_WIDTH"),
        ({"policy_kwargs": {"net_arch": {"pi": [64] * 17, "vf": [64]}}}, "NET_DEPTH"),
        ({"policy_kwargs": {"net_arch": [4096] * 5}}, "NET_PARAMS"),
        ({"policy_kwargs": {"net_arch": "big"}}, "expected a list of layer widths"),
        ({"policy_kwargs": {"net_arch": [64, True]}}, "expected positive layer widths"),
        ({"policy_kwargs": [1]}, "policy_kwargs is \\[1\\]; expected a JSON object"),
        ({"policy_kwargs": {"activation_fn": {":class:": ["os.system"]}}}, "not allowed"),
        ({"policy": ["MlpPolicy"]}, "unknown policy \\['MlpPolicy'\\]"),
        ({"schedules": {"learning_rate": {"linear": 5}}}, "bad schedule learning_rate"),
        ({"schedules": [1]}, "schedules is \\[1\\]"),
        ({"train_freq": "often"}, "train_freq is 'often'"),
        ({"ep_info_buffer": {"maxlen": -1, "items": []}}, "ep_info_buffer is"),
        ({"ep_info_buffer": [1]}, "ep_info_buffer is"),
        ({"action_noise": [1]}, "bad action noise"),
    ],
)
def test_bad_sb3_settings_are_one_value_error(tiny, tmp_path, section, match):
    edit = _edit_json("stressbot.json", lambda d: d["sb3"].update(section))
    with pytest.raises(ValueError, match=match) as info:
        load_model(_rewrite(tiny, tmp_path / "c.zip", edit=edit))
    assert len(str(info.value)) < 2000


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("algo", ["ppo"], "algo is \\['ppo'\\]; expected a text"),
        ("env_id", "x" * 1000, "env_id is .*; expected a text of at most 200 characters"),
        ("n_bins", 10**9, "n_bins is 1000000000; expected 1 to"),
        ("n_bins", "7", "n_bins is '7'; expected an integer"),
        ("seed", [0], "seed is \\[0\\]; expected an integer"),
        ("env_kwargs", [], "'env_kwargs' is \\[\\]; expected a JSON object"),
        ("sb3", "x", "'sb3' is 'x'; expected a JSON object"),
    ],
)
def test_metadata_fields_have_their_types(tiny, tmp_path, key, value, match):
    crafted = _rewrite(
        tiny, tmp_path / "c.zip", edit=_edit_json("stressbot.json", lambda d: d.update({key: value}))
    )
    with pytest.raises(ValueError, match=match):
        read_metadata(crafted)


def test_settings_asking_for_huge_buffers(tiny, tmp_path):
    for change, match in (({"n_envs": 10**6}, "N_ENVS"), ({"n_steps": 10**7}, "ROLLOUT_STEPS"),
                          ({"batch_size": 10**9}, "BATCH_SIZE")):  # fmt: skip
        crafted = _rewrite(tiny, tmp_path / "c.zip", edit=_edit_json("data", lambda d, c=change: d.update(c)))
        with pytest.raises(LimitError, match=match):
            load_model(crafted)


# --------------------------------------------------------------------------- 3. accepted, then failing
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_weights_that_are_not_finite_are_refused(tiny, tmp_path, capsys, bad):
    def spoil(state: dict[str, Any]) -> None:
        key = next(k for k in state if k.endswith("weight"))
        state[key][0, 0] = bad

    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=_edit_tensors("policy.pth", spoil))
    with pytest.raises(BadModelError, match=r"weights '.*weight' in policy.pth hold NaN or infinite values"):
        load_model(crafted)
    assert "must be finite numbers" in _evaluate_error(capsys, crafted, tmp_path / "out")


def test_a_data_key_never_shadows_a_method(tiny, tmp_path, capsys):
    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=_edit_json("data", lambda d: d.update(predict=1)))
    with pytest.raises(
        BadModelError, match="sets 'predict' \\(an attribute of PPO itself\\), which is not a setting"
    ):
        load_model(crafted)
    assert "'predict'" in _evaluate_error(capsys, crafted, tmp_path / "out")


@pytest.mark.parametrize("key", ["unknown_setting", "env", "device", "policy", "_logger", "learn", "logger",
                                 "__class__", "rollout_buffer"])  # fmt: skip
def test_only_settings_sb3_saves_are_set(tiny, tmp_path, key):
    crafted = _rewrite(tiny, tmp_path / "c.zip", edit=_edit_json("data", lambda d: d.update({key: None})))
    with pytest.raises(BadModelError, match=f"sets '{key}'.*the settings are .*n_steps"):
        load_model(crafted)


def test_tensor_members_are_the_algorithms_own(tiny, tmp_path, no_torch_load):
    extra = io.BytesIO()
    with zipfile.ZipFile(tiny) as zf:
        extra.write(zf.read("policy.pth"))
    crafted = _rewrite(tiny, tmp_path / "c.zip", add={"policy.__class__.pth": extra.getvalue()})
    with pytest.raises(BadModelError, match=r"tensor member 'policy.__class__.pth'; a PPO model has"):
        load_model(crafted)


def test_variables_are_the_algorithms_own(tiny, tmp_path):
    import torch

    buf = io.BytesIO()
    torch.save({"policy.__class__": torch.zeros(1)}, buf)
    crafted = _rewrite(
        tiny, tmp_path / "c.zip", edit=lambda n, d: buf.getvalue() if n == "pytorch_variables.pth" else d
    )
    with pytest.raises(
        BadModelError,
        match=r"pytorch_variables.pth holds \['policy.__class__'\]; a PPO model's variables are none",
    ):
        load_model(crafted)


def test_vecnormalize_statistics_must_fit_the_observations(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("StressBot-OneRobot-Box-v0")]), norm_reward=False)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, seed=0)
    path = tmp_path / "norm.zip"
    save_model(model, path, {**META, "adapter": "box"}, vecnormalize=venv)
    assert load_model(path)[2] is not None
    for change, match in (
        (lambda d: d["obs_rms"].update(mean=[0.0]), "obs_rms mean / var have shapes"),
        (lambda d: d["obs_rms"].update(var=[-1.0] * len(d["obs_rms"]["var"])), "variances >= 0"),
        (lambda d: d.update(clip_obs="x"), "clip_obs is 'x'; expected a number"),
        (lambda d: d.update(norm_obs=1), "norm_obs is 1; expected true or false"),
        (
            lambda d: d["observation_space"].update(dtype="float64"),
            "statistics of Box.*float64.*the model observes",
        ),
    ):
        crafted = _rewrite(path, tmp_path / "c.zip", edit=_edit_json("vecnormalize.json", change))
        with pytest.raises(ValueError, match=match):
            load_model(crafted)


def _tiny_model(algo: str):
    env_id = {"sac": "Box", "td3": "Box", "maskable_ppo": "EgoSafe"}.get(algo, "Discrete")
    kw = {"ppo": {"n_steps": 32, "batch_size": 32}, "maskable_ppo": {"n_steps": 32, "batch_size": 32},
          "a2c": {"n_steps": 8}}.get(algo, {"learning_starts": 10, "buffer_size": 200})  # fmt: skip
    if algo == "sac":
        kw["ent_coef"] = "auto"
    return algo_class(algo)("MlpPolicy", gym.make(f"StressBot-OneRobot-{env_id}-v0"), seed=0, **kw)


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.slow
def test_every_setting_sb3_saves_is_allowed(algo, tmp_path):
    """The allow-list of data keys is what SB3's own save writes, for every algorithm, trained or not."""
    if algo == "maskable_ppo":
        pytest.importorskip("sb3_contrib")
    model = _tiny_model(algo)
    allowed = model_files._allowed_data_keys(
        algo_class(algo)(policy="MlpPolicy", env=None, _init_setup_model=False)
    )
    for learned in (False, True):
        if learned:
            model.learn(64)
        buf = io.BytesIO()
        model.save(buf)
        with zipfile.ZipFile(buf) as zf:
            saved = set(json.loads(zf.read("data")))
        assert saved <= allowed, sorted(saved - allowed)
    path = tmp_path / "m.zip"
    save_model(model, path, {"algo": algo, "env_id": ENV})
    again, _, _ = load_model(path)
    save_model(again, tmp_path / "again.zip", {"algo": algo, "env_id": ENV})  # as train.py --resume does
    assert load_model(tmp_path / "again.zip")[0].num_timesteps == model.num_timesteps == 64
    if algo == "sac":  # a tensor SB3 saves apart is never a setting
        crafted = _rewrite(
            path, tmp_path / "c.zip", edit=_edit_json("data", lambda d: d.update(log_ent_coef=0))
        )
        with pytest.raises(BadModelError, match="'log_ent_coef'"):
            load_model(crafted)


# --------------------------------------------------------------------------- fuzz
_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=12) | st.just(10**400),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=10,
)
_EXTRA_PATHS = [
    ("stressbot.json", ("train_env_id",)), ("stressbot.json", ("format",)),
    ("stressbot.json", ("sb3", "train_freq")),
    ("stressbot.json", ("sb3", "action_noise")), ("data", ("predict",)), ("data", ("n_envs",)),
]  # fmt: skip


def _paths(value: Any, prefix: tuple[str, ...] = (), depth: int = 3) -> list[tuple[str, ...]]:
    if not isinstance(value, dict) or depth == 0:
        return []
    return [p for k, v in value.items() for p in [(*prefix, k), *_paths(v, (*prefix, k), depth - 1)]]


@pytest.fixture(scope="module")
def valid(tiny) -> tuple[dict[str, bytes], list[tuple[str, tuple[str, ...]]]]:
    with zipfile.ZipFile(tiny) as zf:
        members = {name: zf.read(name) for name in zf.namelist()}
    paths = [(m, p) for m in ("stressbot.json", "data") for p in _paths(json.loads(members[m]))]
    return members, paths + _EXTRA_PATHS


def _set(doc: Any, path: tuple[str, ...], value: Any) -> None:
    for key in path[:-1]:
        if not isinstance(doc, dict):
            return
        doc = doc.setdefault(key, {})
    if isinstance(doc, dict):
        doc[path[-1]] = value


_MUTATION = st.one_of(
    st.tuples(st.just("bytes"), st.integers(0, 6), st.binary(max_size=64)),
    st.tuples(st.just("json"), st.sampled_from(["stressbot.json", "data", "vecnormalize.json"]), _JSON),
    st.tuples(st.just("field"), st.integers(0, 10**6), _JSON),
    st.tuples(st.just("cut member"), st.integers(0, 6), st.floats(0, 1)),
    st.tuples(st.just("drop"), st.integers(0, 6), st.none()),
    st.tuples(st.just("cut zip"), st.floats(0, 1), st.none()),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 255)),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutations=st.lists(_MUTATION, min_size=1, max_size=3))
def test_fuzzed_model_files_only_ever_raise_value_errors(valid, tmp_path_factory, mutations):
    members, paths = valid
    members = dict(members)
    names = sorted(members)
    tail: list[tuple[str, Any, Any]] = []
    for kind, a, b in mutations:
        if kind in ("cut zip", "flip"):
            tail.append((kind, a, b))
        elif kind == "json":
            members[a] = json.dumps(b).encode()
        elif kind == "field":
            member, path = paths[a % len(paths)]
            try:
                doc = json.loads(members.get(member, b"{}"))
            except ValueError:
                continue
            _set(doc, path, b)
            members[member] = json.dumps(doc).encode()
        else:
            name = names[a % len(names)]
            if kind == "bytes":
                members[name] = b
            elif kind == "cut member":
                members[name] = members.get(name, b"")[: int(len(members.get(name, b"")) * b)]
            else:
                members.pop(name, None)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    raw = bytearray(buf.getvalue())
    for kind, a, b in tail:
        if kind == "cut zip":
            raw = raw[: int(len(raw) * a)]
        elif raw:
            raw[min(int(len(raw) * a), len(raw) - 1)] = b
    path = tmp_path_factory.mktemp("fuzz") / "model.zip"
    path.write_bytes(bytes(raw))
    try:
        read_metadata(path)
        inspect_model(path)
        env = gym.make(ENV)
        policy = SB3Policy(env, path)
        action, _ = policy.predict(env.reset(seed=0)[0])
        env.unwrapped.check_action(action)
    except (ValueError, FileNotFoundError):
        pass


@pytest.mark.parametrize("section", [None, [], "x"])
def test_a_metadata_sb3_section_that_is_no_object_is_a_value_error(valid, tmp_path, section):
    # Found by the fuzz test above: "sb3": null passed the field check and then broke the loader.
    members, _ = valid
    meta = json.loads(members["stressbot.json"])
    meta["sb3"] = section
    path = tmp_path / "model.zip"
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in {**members, "stressbot.json": json.dumps(meta).encode()}.items():
            zf.writestr(name, data)
    with pytest.raises(ValueError):
        inspect_model(path)
    with pytest.raises(ValueError):
        SB3Policy(gym.make(ENV), path)
