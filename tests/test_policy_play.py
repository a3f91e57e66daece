"""Primitive policies through the safety layer: the oracle and a trained run play in
simulation with every Command limited at 1 kHz; hardware backends refuse them."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import TINY
from typer.testing import CliRunner

from vistiff.backends import SafetyLayer, SafetyLimits, SimBackend
from vistiff.backends.policy import SafetyDrive, load_policy, play_run, through_backend
from vistiff.cli import app
from vistiff.errors import SkillFileError, UnsupportedCommandError
from vistiff.rl.evaluate import evaluate
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env

torch = pytest.importorskip("torch")

from vistiff.rl.train import TrainConfig, load_agent, train  # noqa: E402

runner = CliRunner()


def test_the_oracle_opens_the_door_through_the_safety_layer_within_its_speed_limit() -> None:
    env = make_env("door", method="impedance")
    backend = SimBackend(env.task).connect()
    layer = SafetyLayer(backend)
    env.library.drive = SafetyDrive(backend, layer)
    sent: list[np.ndarray] = []
    send = backend.send
    backend.send = lambda cmd: (sent.append(cmd.position.copy()), send(cmd))[1]
    result = evaluate(env, PrimitiveOracle(env), episodes=1, seed=20_000)
    assert result["success_rate"] == 1.0
    steps = np.linalg.norm(np.diff(np.array(sent), axis=0), axis=1)
    limit = SafetyLimits().max_speed * backend.control_period
    # One Command per physics step while moving; none jumps further than the speed limit
    # (the episode reset restarts the layer, so only within-episode steps count).
    assert len(sent) > 1000
    assert steps.max() <= limit + 1e-9
    assert layer.counts["speed"] > 0  # the primitives ask for jumps; the layer paced them


def test_a_grasp_that_is_not_above_the_cube_yet_does_not_descend_onto_it() -> None:
    """Through the layer the move above the cube is slower (0.5 m/s) than the grasp's
    first-stage budget: the grasp gives up instead of descending diagonally, which drove
    the fingers into the cube (peak wrist force 153 N against 29 N directly)."""
    env = make_env("lift", method="impedance")
    layer = through_backend(env)
    result = evaluate(env, PrimitiveOracle(env), episodes=1, seed=20_000)
    assert result["success_rate"] == 1.0
    assert result["peak_force"] < 60.0
    assert layer.counts["speed"] > 0


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    train(out, TrainConfig(task="lift", steps=300, seed=3, random_steps=300,
                           eval_every=10_000, eval_episodes=1, checkpoint_every=300, sac=TINY),
          show_progress=False)
    return out


def test_training_writes_a_policy_file_that_acts_like_the_run(run) -> None:
    settings, from_file = load_policy(run / "policy.npz")
    # The file records every environment option, so a later change of a default cannot
    # change the environment it rebuilds.
    assert settings == {"task": "lift", "method": "impedance", "adaptive": True,
                        "task_options": {}, "env_options": {
                            "budget": None, "aff_penalty": 15.0, "static_stiffness": None,
                            "coupled_affordance": True, "potential_shaping": None,
                            "terminate_on_success": False, "success_bonus": 0.0}}
    _, from_run = load_agent(run)
    obs = make_env("lift").reset(seed=5)[0]
    a_file, a_run = from_file.act(obs, deterministic=True), from_run.act(obs, deterministic=True)
    assert a_file[0] == a_run[0]
    np.testing.assert_allclose(a_file[1], a_run[1], atol=1e-6)


def test_a_run_plays_in_simulation_and_hardware_backends_refuse_it(run) -> None:
    result = play_run(run, "sim", episodes=2, seed=10_000)
    assert result["task"] == "lift"
    # This barely trained policy never asks for more than the limits allow, so the layer
    # passes its Commands unchanged and the 1 kHz path through it is the direct one.
    assert sum(result["limits"].values()) == 0
    _, agent = load_agent(run)
    env = make_env("lift")
    direct = evaluate(env, lambda o: agent.act(o, deterministic=True), episodes=2, seed=10_000)
    assert result["mean_return"] == pytest.approx(direct["mean_return"], abs=1e-6)
    assert result["peak_force"] == pytest.approx(direct["peak_force"], abs=1e-6)
    with pytest.raises(UnsupportedCommandError, match="--objects udp:PORT"):
        play_run(run, "franky")


def test_cli_plays_a_policy_file_and_dry_runs_its_first_command(run) -> None:
    res = runner.invoke(app, ["play", str(run / "policy.npz"), "--dry-run", "--json"])
    assert res.exit_code == 0, res.output
    first = json.loads(res.output)
    assert first["primitive"] in ("reach", "grasp", "push", "atomic", "open", "close")
    res = runner.invoke(app, ["play", str(run), "--episodes", "1", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["task"] == "lift"
    res = runner.invoke(app, ["play", str(run), "--backend", "panda-py", "--host", "1.2.3.4"])
    assert res.exit_code == 2 and "--objects udp:PORT" in res.output


def test_view_refuses_a_policy_of_another_task_or_a_skill_file(run, tmp_path) -> None:
    res = runner.invoke(app, ["view", "door", "--policy", str(run)])
    assert res.exit_code == 2
    assert "trained on 'lift', not 'door'" in res.output
    assert "vistiff view lift --policy" in res.output
    (tmp_path / "x.npz").write_bytes(b"not a skill")
    res = runner.invoke(app, ["view", "lift", "--policy", str(tmp_path / "x.npz")])
    assert res.exit_code == 2 and "error" in res.output


def test_a_skill_file_is_not_a_policy(tmp_path) -> None:
    from vistiff.skills import PeriodicDMP, save_skill

    t = np.linspace(0, 1, 200, endpoint=False)
    dmp = PeriodicDMP(1, 5).fit(t, np.sin(2 * np.pi * t), omega=2 * np.pi)
    path = save_skill(tmp_path / "dmp.npz", dmp)
    with pytest.raises(SkillFileError, match="not an hrl-policy"):
        load_policy(path)


def test_eval_of_a_missing_run_says_what_it_wanted(tmp_path) -> None:
    from typer.testing import CliRunner

    from vistiff.cli import app

    res = CliRunner().invoke(app, ["eval", str(tmp_path / "no-run")])
    assert res.exit_code == 2
    assert "no such run folder or policy file" in " ".join(res.output.split())
