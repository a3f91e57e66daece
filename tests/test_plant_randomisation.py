"""Training on randomly drawn plants: every episode's plant is a fresh draw in range, the
physics it steps is that plant's, and evaluation stays on the model."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import InvalidArgumentError
from vistiff.rl.config import TrainConfig
from vistiff.rl.pamdp import make_env
from vistiff.rl.plants import PlantRanges, RandomPlantEnv
from vistiff.rl.recipes import load_recipe

RANGES = PlantRanges(mass_scale_low=0.8, mass_scale_high=1.25, payload_kg_max=0.5,
                     joint_friction_nm_max=1.5, latency_steps_max=2, ft_noise_n_max=1.0,
                     ft_bias_n_max=2.0)


def test_draws_cover_the_ranges_and_nothing_outside() -> None:
    rng = np.random.default_rng(0)
    plants = [RANGES.sample(rng) for _ in range(400)]
    scale = np.array([p.link_scale for p in plants])
    assert scale.min() >= 0.8 and scale.max() <= 1.25
    assert scale.min() < 0.81 and scale.max() > 1.24  # each link drawn on its own
    assert np.corrcoef(scale[:, 0], scale[:, 1])[0, 1] == pytest.approx(0.0, abs=0.15)
    friction = np.array([p.joint_friction_nm for p in plants])
    assert 0.0 <= friction.min() < 0.05 and 1.45 < friction.max() <= 1.5
    assert {p.latency_steps for p in plants} == {0, 1, 2}
    bias = np.array([p.force_bias for p in plants])
    assert np.abs(bias).max() <= 2.0 and bias.min() < -1.9 and bias.max() > 1.9
    assert all(0.0 <= p.payload_kg <= 0.5 and 0.0 <= p.ft_noise_n <= 1.0 for p in plants)


def test_each_episode_steps_its_own_plant() -> None:
    env = make_env("lift", method="impedance", plant_ranges=RANGES)
    assert isinstance(env, RandomPlantEnv)
    seen = []
    for seed in (1, 2, 1):
        env.reset(seed=seed)
        task, plant = env.task, env.plant
        nominal = task.physics.coupling.model  # the controller's model
        for i, factor in enumerate(plant.link_scale):
            name = f"link{i + 1}"
            assert task.model.body(name).mass == pytest.approx(
                factor * nominal.body(name).mass)
        assert task.model.dof_frictionloss[task.robot.dof_slice] == pytest.approx(
            nominal.dof_frictionloss[task.robot.dof_slice] + plant.joint_friction_nm)
        seen.append(plant)
    assert seen[0] == seen[2] and seen[0] != seen[1]  # the seed fixes the plant


def test_the_plant_changes_what_a_call_does() -> None:
    """Same seed, same call: heavier, stiffer-jointed arms end the call elsewhere."""
    ends = []
    for ranges in (PlantRanges(), PlantRanges(mass_scale_low=1.25, mass_scale_high=1.25,
                                              joint_friction_nm_max=1.5)):
        env = make_env("lift", method="impedance", plant_ranges=ranges)
        env.reset(seed=3)
        obs, *_ = env.step((env.names.index("reach"), np.full(env.max_params, 0.3)))
        ends.append(obs[:3])
    assert np.linalg.norm(ends[0] - ends[1]) > 1e-3


def test_the_recipe_draws_plants_and_survives_config_json() -> None:
    config = load_recipe("lift-oracle-bootstrapped-randomised-plant").config("lift", seed=0)
    assert config.plant == RANGES
    assert config.train_env_kwargs()["plant_ranges"]["joint_friction_nm_max"] == 1.5
    assert "plant_ranges" not in TrainConfig("lift").train_env_kwargs()
    again = TrainConfig.from_dict(config.to_dict())  # config.json round trip
    assert again.plant == config.plant


def test_a_run_trains_on_drawn_plants_and_evaluates_on_the_model(tmp_path, monkeypatch):
    """Every environment a short run builds: the training one draws plants, the
    evaluation one is the model's."""
    pytest.importorskip("torch")
    from vistiff.rl import train as train_module

    built = []

    def spy(**kwargs):
        env = make_env(**kwargs)
        built.append(type(env))
        return env

    monkeypatch.setattr(train_module, "make_env", spy)
    config = TrainConfig("lift", steps=400, random_steps=200, eval_episodes=1,
                         demo_episodes=1, plant=RANGES, sac={"batch_size": 16, "hidden": 16})
    train_module.train(tmp_path / "run", config, show_progress=False)
    assert built == [RandomPlantEnv, PrimitiveEnv]


def test_resets_without_a_seed_repeat_from_the_first_seed() -> None:
    runs = []
    for _ in range(2):
        env = make_env("lift", method="impedance", plant_ranges=RANGES, seed=7)
        runs.append([(env.reset()[0], env.plant) for _ in range(3)])
    for (obs_a, plant_a), (obs_b, plant_b) in zip(*runs, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert plant_a == plant_b
    assert runs[0][0][1] != runs[0][1][1]


def test_the_oracle_starts_each_episode_afresh() -> None:
    """The oracle's memory of an episode (lift: where to hold the cube once grasped) is
    cleared at the next reset, as its documentation says, though each episode has a task
    of its own."""
    from vistiff.rl.oracle import PrimitiveOracle

    env = make_env("lift", method="impedance", plant_ranges=RANGES)
    oracle = PrimitiveOracle(env)
    obs, _ = env.reset(seed=1)
    for _ in range(4):  # grasp, then reach up: the hold point is remembered
        obs, *_ = env.step(oracle(obs))
        if "top" in oracle.memory:
            break
    assert "top" in oracle.memory
    obs, _ = env.reset(seed=2)
    oracle(obs)
    assert "top" not in oracle.memory


def test_setting_an_episode_attribute_is_refused() -> None:
    env = make_env("lift", method="impedance", plant_ranges=RANGES)
    with pytest.raises(InvalidArgumentError, match="budget"):
        env.budget = 5


@pytest.mark.parametrize(("key", "value"), [
    ("mass_scale_low", 0.0), ("mass_scale_high", 0.5), ("payload_kg_max", -1.0),
    ("joint_friction_nm_max", float("nan")), ("latency_steps_max", 3),
    ("latency_steps_max", 1.5), ("ft_bias_n_max", float("inf")), ("payload_kg_max", 60.0),
    ("joint_friction_nm_max", 101.0), ("mass_scale_high", 11.0),
])
def test_bad_ranges_are_refused_by_name(key: str, value: object) -> None:
    with pytest.raises(InvalidArgumentError, match=key):
        PlantRanges(**{key: value})
    with pytest.raises(InvalidArgumentError, match=key):
        TrainConfig("lift", plant={key: value})


def test_unknown_range_and_plant_twice_are_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="unknown plant option"):
        TrainConfig("lift", plant={"mass_scale": 1.1})
    with pytest.raises(InvalidArgumentError, match="plant_ranges must be"):
        make_env("lift", plant_ranges="wide")
    from vistiff.tasks.mismatch import DEFAULT

    with pytest.raises(InvalidArgumentError, match="plant_ranges or a plant"):
        make_env("lift", plant_ranges=RANGES, plant=DEFAULT)


def test_eval_on_a_plant_that_is_not_the_model() -> None:
    """``vistiff eval --plant FIELD=VALUE``: the policy's environment steps that plant."""
    from vistiff.backends.policy import policy_env
    from vistiff.cli.train import _plant
    from vistiff.tasks.mismatch import PlantMismatch

    plant = _plant(["joint_friction_nm=1.14", "mass_scale=1.1", "latency_steps=1",
                    "ft_bias_n=1,0,-1"])
    assert plant == PlantMismatch(joint_friction_nm=1.14, mass_scale=1.1, latency_steps=1,
                                  ft_bias_n=(1.0, 0.0, -1.0))
    assert _plant([]) is None
    settings = {"task": "lift", "method": "impedance", "adaptive": True, "task_options": {}}
    task = policy_env(settings, plant=plant).task
    nominal = task.physics.coupling.model
    dofs = task.robot.dof_slice
    np.testing.assert_allclose(task.model.dof_frictionloss[dofs],
                               nominal.dof_frictionloss[dofs] + 1.14)
    assert task.model.body("link4").mass == pytest.approx(1.1 * nominal.body("link4").mass)


@pytest.mark.parametrize(("item", "needle"), [
    ("friction=1", "FIELD one of"), ("latency_steps=1.5", "whole number"),
    ("payload_kg=heavy", "numbers"), ("payload_kg=nan", "payload_kg must be finite"),
    ("payload_kg", "FIELD=VALUE")])
def test_eval_refuses_a_bad_plant_by_name(item: str, needle: str) -> None:
    from typer.testing import CliRunner

    from vistiff.cli import app

    result = CliRunner().invoke(app, ["eval", "--pretrained", "lift", "--plant", item])
    assert result.exit_code == 2 and needle in " ".join(result.output.split()), result.output
