"""The planners' options dataclasses: frozen, checked once, presets as named instances, docs from fields."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.agents import registry
from stressbot_gym.agents.mpc import MPC_NOISY_NCCA, MPCOptions, MPCPolicy
from stressbot_gym.agents.ncca import NCCA_PAPER, NCCA_SCALE, NCCA_SUBGOAL, NCCAOptions, NCCAPolicy
from stressbot_gym.agents.open_loop import (
    REPLANNING_NC_SCALE,
    PurelyOpenLoopNCPolicy,
    ReplanningNCOptions,
    ReplanningNCPolicy,
)
from stressbot_gym.fields import options_table
from stressbot_gym.planning.nc import NC_SCALE_OPTIONS
from stressbot_gym.sim.uncertainty import Actuation
from stressbot_gym.usage import parse_policy_options

PLANNERS = Path(__file__).resolve().parents[2] / "docs" / "planners.md"


@pytest.mark.parametrize("options", [NCCAOptions(), NCCA_SCALE, MPCOptions(), ReplanningNCOptions()])
def test_options_are_frozen(options):
    first = dataclasses.fields(options)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError, match=f"cannot assign to field '{first}'"):
        setattr(options, first, 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError, match="new attribute 'not_a_field'"):
        options.not_a_field = 1  # type: ignore[attr-defined]
    with pytest.raises(dataclasses.FrozenInstanceError):
        delattr(options, first)


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (NCCAOptions, {"d": -1.0}, r"^d must be a finite number >= 0, got -1\.0$"),
        (NCCAOptions, {"walk_tries": 2.5}, r"^walk_tries must be an integer > 0, got 2\.5$"),
        (NCCAOptions, {"lookahead": 0}, r"^lookahead must be an integer > 0, got 0$"),
        (NCCAOptions, {"follow": "greedy"}, r"^follow must be one of 'collision', 'progress', got 'greedy'$"),
        (NCCAOptions, {"goal_slack": 1.0}, r"^goal_slack must be below 1"),
        (NCCAOptions, {"stop_in_tolerance": "yes"}, r"^stop_in_tolerance must be True or False, got 'yes'$"),
        (NCCAOptions, {"subgoal": 0.0}, r"^subgoal must be a finite number > 0, got 0\.0$"),
        (NCCAOptions, {"time_budget": 0.0}, r"^time_budget must be a finite number > 0"),
        (MPCOptions, {"plan_tolerance": 0.0}, r"^plan_tolerance must be"),
        (MPCOptions, {"estimate_radii": 1}, r"^estimate_radii must be True or False"),
        (
            MPCOptions,
            {"noise_model": {"turn_nois": 0.1}},
            r"^noise_model has unknown key\(s\) \['turn_nois'\]",
        ),
        (MPCOptions, {"ncca": {"d": -1.0}}, r"^d must be"),
        (ReplanningNCOptions, {"max_steps": 0}, r"^max_steps must be an integer > 0, got 0$"),
        (ReplanningNCOptions, {"replan_on_deviation": None}, r"^replan_on_deviation must be True or False"),
    ],
)
def test_bad_values_are_one_line_errors_naming_the_option(cls, kwargs, match):
    with pytest.raises(ValueError, match=match) as info:
        cls(**kwargs)
    assert "\n" not in str(info.value)


def test_unknown_options_name_the_nearest_one():
    with pytest.raises(
        ValueError, match=r"^NCCAOptions has no option 'walk_candidats' \(did you mean 'walk_candidates'\?\)"
    ):
        NCCAOptions(walk_candidats=4)
    with pytest.raises(ValueError, match=r"did you mean 'subgoal'\?"):
        NCCA_SCALE.replace(subgaol=2.0)
    env = gym.make("StressBot-Random5-v0")
    with pytest.raises(ValueError, match=r"did you mean 'lookahead'\?"):
        NCCAPolicy(env, lookahed=2)
    with pytest.raises(
        ValueError, match=r"^MPCPolicy has no option 'error_budgt' \(did you mean 'error_budget'\?\)"
    ):
        MPCPolicy(env, error_budgt=0.1)
    with pytest.raises(ValueError, match=r"did you mean 'replan_on_deviation'\?"):
        ReplanningNCPolicy(env, replan_on_deviaton=False)
    with pytest.raises(TypeError, match="options must be a NCCAOptions"):
        NCCAPolicy(env, 0, MPCOptions())


def test_values_are_normalised_and_copied():
    given = {"adjoint": True}
    o = NCCAOptions(walk_tries=6.0, d=1, nc_options=given)
    assert type(o.walk_tries) is int and type(o.d) is float
    given["adjoint"] = False
    assert o.nc_options == {"adjoint": True}  # the caller's dict is not shared
    assert NCCAOptions(**NCCA_SCALE.changes()) == NCCA_SCALE
    assert NCCA_SCALE.replace(d=0.5).changes() == {**NCCA_SCALE.changes(), "d": 0.5}
    assert MPCOptions(noise_model={"turn_noise": 0.01}).noise_model == Actuation(turn_noise=0.01)
    assert MPCOptions(ncca={"d": 0.5}).ncca == NCCAOptions(d=0.5)


def test_presets_are_named_instances_distinct_from_the_solvers():
    assert NCCAPolicy.PRESETS == {"scale": NCCA_SCALE, "subgoal": NCCA_SUBGOAL, "paper": NCCA_PAPER}
    assert all(isinstance(p, NCCAOptions) for p in NCCAPolicy.PRESETS.values())
    assert ReplanningNCPolicy.PRESETS == {"scale": REPLANNING_NC_SCALE}
    assert REPLANNING_NC_SCALE.nc_options == NC_SCALE_OPTIONS  # the solver's preset is a dict of its keywords
    assert isinstance(MPC_NOISY_NCCA, NCCAOptions) and MPC_NOISY_NCCA.walk_candidates == 4
    assert registry.presets("ncca")["scale"] == NCCA_SCALE.changes()
    assert registry.presets("mpc") == registry.presets("ncca")


def test_old_preset_names_still_give_the_keywords():
    import stressbot_gym.agents.mpc as mpc
    import stressbot_gym.agents.ncca as ncca
    import stressbot_gym.planning.nc as nc

    with pytest.warns(DeprecationWarning, match="use NCCA_SCALE"):
        assert ncca.SCALE_OPTIONS == NCCA_SCALE.changes()
    with pytest.warns(DeprecationWarning, match="use NCCA_PAPER"):
        assert ncca.PAPER_OPTIONS == NCCA_PAPER.changes()
    with pytest.warns(DeprecationWarning, match="use MPC_NOISY_NCCA"):
        assert mpc.MPC_NCCA_DEFAULTS == MPC_NOISY_NCCA.changes()
    with pytest.warns(DeprecationWarning, match="use NC_SCALE_OPTIONS"):
        assert nc.SCALE_OPTIONS is NC_SCALE_OPTIONS
    with pytest.raises(AttributeError):
        ncca.NOT_A_NAME  # noqa: B018


@pytest.mark.parametrize("name", ["scale", "subgoal", "paper"])
def test_presets_round_trip_through_the_command_line(name):
    preset = NCCAPolicy.PRESETS[name]
    # Every field of the preset, written as evaluate.py --policy-options items, parses back to it.
    items = [f"ncca:{k}={json.dumps(v)}" for k, v in preset.changes().items()]
    assert NCCAOptions(**parse_policy_options(items)["ncca"]) == preset
    # And the preset by name, with an option beside it, is what the policy runs with.
    given = parse_policy_options([f"ncca:preset={name}", "ncca:time_budget=600"])["ncca"]
    policy = registry.make_policy(
        "ncca", gym.make("StressBot-Random5-v0"), 0, **registry.policy_options("ncca", given)
    )
    assert policy.options == preset.replace(time_budget=600.0)


def test_an_options_object_and_its_keywords_make_the_same_policy():
    env = gym.make("StressBot-ObstaclesA-v0")
    a, b = NCCAPolicy(env, 0, NCCA_SCALE), NCCAPolicy(env, 0, **NCCA_SCALE.changes())
    assert a.options == b.options and a.nc_options == b.nc_options and a.subgoal == NCCA_SCALE.subgoal
    assert NCCAPolicy(env, 0, {"d": 0.5}).options == NCCAOptions(d=0.5)
    assert PurelyOpenLoopNCPolicy(env).replan_on_deviation is False
    assert PurelyOpenLoopNCPolicy(env, replan_on_deviation=True).replan_on_deviation is True
    # mpc: NC-CA's defaults for exact robots, MPC_NOISY_NCCA under noise, keywords over either.
    assert MPCPolicy(env, d=0.5).options == NCCAOptions(d=0.5)
    noisy = MPCPolicy(env, noise_model={"turn_noise": 0.01}, d=0.5)
    assert noisy.options == MPC_NOISY_NCCA.replace(d=0.5)
    assert noisy.mpc_options.noise_model == Actuation(turn_noise=0.01)


def test_option_names_are_the_dataclass_fields():
    assert registry.option_names("ncca") == NCCAOptions.keyword_names()
    assert "solver" in NCCAOptions.field_names() and "solver" not in NCCAOptions.keyword_names()
    assert registry.option_names("mpc") == MPCOptions.keyword_names()
    assert set(NCCAOptions.keyword_names()) < set(MPCOptions.keyword_names())
    assert "ncca" not in MPCOptions.keyword_names()
    assert registry.option_names("nc") == ReplanningNCOptions.keyword_names()


def test_every_field_is_documented_with_a_meaning():
    for cls in (NCCAOptions, MPCOptions, ReplanningNCOptions):
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no meaning for the docs"


def test_the_planners_page_shows_the_tables_the_fields_make():
    text = PLANNERS.read_text(encoding="utf-8")
    for cls in ("ncca.NCCAOptions", "mpc.MPCOptions", "open_loop.ReplanningNCOptions"):
        assert f"<!-- options-table stressbot_gym.agents.{cls} -->" in text
    # tests/test_docs.py checks that every generated table of the docs is current
    assert "| `walk_buffer` | `float` | `0.25` | length units |" in options_table(NCCAOptions)
