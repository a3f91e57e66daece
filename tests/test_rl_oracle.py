"""The primitive oracle: scripted primitives from the true object state solve every task."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff._scaling import range_to_unit, unit_to_range
from vistiff.cli import app
from vistiff.errors import UnknownTaskError
from vistiff.rl.evaluate import evaluate
from vistiff.rl.oracle import PrimitiveOracle, evaluate_oracle
from vistiff.rl.pamdp import make_env


@pytest.mark.parametrize("task, method", [("lift", "impedance"), ("push", "maple"),
                                          ("door", "impedance"), ("wipe", "maple")])
def test_the_oracle_solves_the_task_and_the_success_holds_at_the_end(task, method) -> None:
    res = evaluate_oracle(task, method=method, episodes=2, seed=123)
    assert res["success_rate"] == 1.0 and res["success_rate_any_step"] == 1.0


def test_success_at_the_end_is_not_success_at_any_step() -> None:
    """Lift the cube, then open the gripper: it was lifted, but it is not held at the end."""
    env = make_env("lift", method="maple", budget=150)
    oracle = PrimitiveOracle(env)

    def drop_after_lifting(obs: np.ndarray) -> tuple[int, np.ndarray]:
        if env.ever_success:
            return env.names.index("open"), np.zeros(env.max_params)
        return oracle(obs)

    res = evaluate(env, drop_after_lifting, episodes=1, seed=5)
    cube_height = env.task.cube_pos()[2]
    assert res["success_rate_any_step"] == 1.0 and res["success_rate"] == 0.0
    assert cube_height < 0.03  # back on the table: an independent look at the scene


def test_encoded_parameters_land_on_the_physical_targets() -> None:
    env = make_env("push", method="impedance")
    lib = env.library
    target = np.array([0.5, 0.1, 0.02])
    u = range_to_unit(target, lib.low, lib.high)
    np.testing.assert_allclose(lib.position(u), target, atol=1e-12)
    np.testing.assert_allclose(unit_to_range(range_to_unit(250.0, 0.0, 400.0), 0.0, 400.0),
                               250.0)
    assert range_to_unit(5.0, 0.0, 1.0) == 1.0  # clipped into the action space


def test_a_task_without_an_oracle_is_refused_with_the_list() -> None:
    with pytest.raises(UnknownTaskError, match="lift"):
        evaluate_oracle("groove")
    result = CliRunner().invoke(app, ["expert", "cut", "--primitives", "--episodes", "1"])
    assert result.exit_code == 2 and "no primitive oracle" in result.output


def test_cli_prints_the_oracle_figures_as_json() -> None:
    result = CliRunner().invoke(app, ["expert", "door", "--primitives", "--method", "maple",
                                      "--episodes", "1", "--seed", "7", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["task"] == "door" and data["method"] == "maple" and data["episodes"] == 1
    assert 0.0 <= data["success_rate"] <= 1.0 and "peak_force" in data
    assert data["noise"] == 0.0
    for option in (["--noise", "0.1"], ["--stiffness", "300"], ["--method", "maple"]):
        result = CliRunner().invoke(app, ["expert", "door", *option])
        assert result.exit_code == 2 and "--primitives" in result.output, option
        assert option[0] in result.output, option


def _calls(oracle: PrimitiveOracle, obs: np.ndarray, n: int) -> tuple[set, np.ndarray]:
    """``n`` calls of ``oracle`` on one unchanged scene: the primitives and the params."""
    calls = [oracle(obs) for _ in range(n)]
    return {k for k, _ in calls}, np.array([p for _, p in calls])


def test_demonstration_noise_moves_the_motion_and_nothing_else() -> None:
    env = make_env("push", method="impedance")
    obs, _ = env.reset(seed=11)
    kinds, clean = _calls(PrimitiveOracle(env, 200.0), obs, 1)
    noisy_kinds, noisy = _calls(PrimitiveOracle(env, 200.0, noise=0.05, seed=3), obs, 400)
    assert kinds == noisy_kinds == {env.names.index("push")}
    diff = noisy - clean
    inside = np.abs(clean[0, :6]) < 0.8  # no clipping at the box for these
    assert inside.sum() >= 3
    assert abs(diff[:, :6][:, inside].std() - 0.05) < 0.005
    assert abs(diff[:, :6][:, inside].mean()) < 0.005
    np.testing.assert_array_equal(diff[:, 6:], 0.0)  # stiffness as planned
    # the same seed draws the same noise: a resumed run replays its demonstrations
    np.testing.assert_array_equal(
        _calls(PrimitiveOracle(env, 200.0, noise=0.05, seed=3), obs, 400)[1], noisy)


def test_demonstration_noise_leaves_the_gripper_command_alone() -> None:
    env = make_env("push", method="impedance")
    obs, _ = env.reset(seed=11)
    goal = env.task.model.body("goal").mocapid[0]
    env.task.data.mocap_pos[goal, :2] = env.task.block_pos()[:2]  # the block is home
    kinds, clean = _calls(PrimitiveOracle(env), obs, 1)
    _, noisy = _calls(PrimitiveOracle(env, noise=0.3, seed=0), obs, 50)
    assert kinds == {env.names.index("atomic")}
    np.testing.assert_array_equal(noisy[:, 4], clean[0, 4])  # open stays open
    assert np.all(noisy[:, :4].std(axis=0) > 0.1)


def test_demonstration_noise_must_be_a_finite_non_negative_number() -> None:
    env = make_env("push", method="impedance")
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="noise"):
            PrimitiveOracle(env, noise=bad)


@pytest.mark.slow
def test_a_run_stores_the_noisy_demonstration_calls(tmp_path) -> None:
    """Same seed with and without demo_noise: the first demonstration call (same scene,
    same stiffness draw) differs in its motion parameters only."""
    pytest.importorskip("torch")
    from vistiff.rl.train import TrainConfig, load_checkpoint, train

    params = {}
    for noise in (0.0, 0.05):
        config = TrainConfig(task="push", steps=200, seed=4, random_steps=200,
                             eval_every=10_000, eval_episodes=1, checkpoint_every=200,
                             sac={"batch_size": 16, "hidden": 16}, demo_episodes=1,
                             demo_noise=noise)
        train(tmp_path / f"n{noise}", config, show_progress=False)
        state = load_checkpoint(tmp_path / f"n{noise}" / "checkpoint.pt")
        params[noise] = state["buffer"]["params"].numpy()[0]
    moved = params[0.05] - params[0.0]
    assert np.all(moved[:6] != 0.0) and np.all(np.abs(moved[:6]) < 0.3)
    np.testing.assert_array_equal(moved[6:], 0.0)


def test_a_run_plays_its_demonstrations_at_demo_stiffness(tmp_path) -> None:
    """Every stored demonstration call that carries stiffness carries demo_stiffness:
    100 N/m in push's 0-400 N/m range is -0.5 in the [-1, 1] action units."""
    pytest.importorskip("torch")
    from vistiff.rl.primitives import MOTION_DIMS, STIFF
    from vistiff.rl.train import TrainConfig, load_checkpoint, train

    config = TrainConfig(task="push", steps=200, seed=4, random_steps=200,
                         eval_every=10_000, eval_episodes=1, checkpoint_every=200,
                         sac={"batch_size": 16, "hidden": 16}, demo_episodes=1,
                         demo_stiffness=100.0)
    train(tmp_path / "run", config, show_progress=False)
    buffer = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["buffer"]
    names = make_env("push", method="impedance").names
    demo = int(buffer["kept"])  # the demonstrations' transitions lead the buffer
    stiff = 0
    for k, params in zip(buffer["k"][:demo].tolist(), buffer["params"][:demo].numpy(),
                         strict=True):
        if names[k] in STIFF:
            dims = MOTION_DIMS[names[k]]
            np.testing.assert_allclose(params[dims:dims + 3], -0.5, atol=1e-6)
            stiff += 1
    assert stiff > 0


def test_the_maple_oracle_runs_at_the_static_stiffness_it_is_given() -> None:
    """--stiffness with --method maple sets the environment's static stiffness: on door
    the oracle opens at 200 N/m and its push stalls at the paper's 150 N/m."""
    def run(k: str) -> dict:
        result = CliRunner().invoke(app, ["expert", "door", "--primitives", "--method",
                                          "maple", "--stiffness", k, "--episodes", "1",
                                          "--seed", "20000", "--json"])
        assert result.exit_code == 0, result.output
        return json.loads(result.output)

    stiff, soft = run("200"), run("150")
    assert (stiff["stiffness"], soft["stiffness"]) == (200.0, 150.0)
    assert stiff["success_rate"] == 1.0 and soft["success_rate"] == 0.0
