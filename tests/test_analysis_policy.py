"""vistiff.analysis with a policy (shipped lift policy, a few episodes): failed episodes,
calls beside the oracle's, and shipping a run's actor with its provenance."""

from __future__ import annotations

import json
import shutil

import pytest
from typer.testing import CliRunner

pytest.importorskip("torch", reason="playing a policy needs PyTorch (vistiff[rl])")

from vistiff.analysis import calls, failures, ship  # noqa: E402
from vistiff.backends.policy import load_policy, policy_env  # noqa: E402
from vistiff.cli import app  # noqa: E402
from vistiff.rl.evaluate import FRESH_SEED, run_episode  # noqa: E402
from vistiff.rl.oracle import PrimitiveOracle  # noqa: E402
from vistiff.rl.pretrained import pretrained_policy  # noqa: E402

runner = CliRunner()


@pytest.fixture(scope="module")
def lift():
    """The shipped lift policy's file, environment and actor."""
    path = pretrained_policy("lift")
    settings, agent = load_policy(path)
    return path, policy_env(settings), agent


def _act(agent):
    return lambda obs: agent.act(obs, deterministic=True)


def test_played_episodes_are_the_evaluations_episodes(lift):
    _, env, agent = lift
    played = failures.play(env, _act(agent), 2, FRESH_SEED)
    for s, ep in zip(range(FRESH_SEED, FRESH_SEED + 2), played, strict=True):
        alone = run_episode(env, _act(agent), s)
        assert (ep["seed"], ep["success"], ep["sequence"]) == (s, alone["success"],
                                                               alone["sequence"])
        assert ep["end"] == failures.measures(env.task)
    with pytest.raises(ValueError, match="episodes must be a positive int, got 0"):
        failures.play(env, _act(agent), 0, FRESH_SEED)


def test_calls_print_policy_and_oracle_without_changing_the_episode(lift):
    _, env, agent = lift
    alone = run_episode(env, _act(agent), FRESH_SEED)
    success, lines = calls.episode(env, agent, PrimitiveOracle(env), FRESH_SEED, calls=1)
    assert success is alone["success"]
    assert lines[0].startswith(f"seed {FRESH_SEED}: object [")
    assert len(lines) == 3 and lines[1].startswith("  call 0: policy " + alone["sequence"][0])
    assert " | oracle " in lines[1]
    assert lines[2].startswith(f"  success {alone['success']}, calls {{")
    assert len(calls.episode(env, agent, PrimitiveOracle(env), FRESH_SEED, calls=0)[1]) == 2


def test_the_calls_command_counts_the_successes(lift):
    path = lift[0]
    result = runner.invoke(app, ["runs", "calls", str(path), "--episodes", "1", "--calls", "1"])
    assert result.exit_code == 0, result.output
    assert result.output.rstrip().splitlines()[-1] in ("1 of 1 episodes successful",
                                                       "0 of 1 episodes successful")


def test_shipping_copies_the_policy_and_records_where_it_came_from(lift, tmp_path):
    path, env, agent = lift
    run = tmp_path / "run"
    run.mkdir()
    shutil.copyfile(path, run / "policy.npz")
    (run / "config.json").write_text(json.dumps({"seed": 3, "task": "lift"}))
    (run / "metrics.json").write_text(json.dumps({"atomic_steps": 10, "updates": 5,
                                                  "wall_s": 1.5, "other": 0}))
    settings, res = ship.evaluate_run(run, episodes=1)
    entry = ship.record(run, settings, res, "vistiff train lift", "abc123", 1, FRESH_SEED)
    folder = tmp_path / "pretrained"
    folder.mkdir()
    (folder / "provenance.json").write_text(json.dumps({"door-maple": {"file": "x"}}))
    target = ship.ship(run, entry, folder)
    assert target == folder / "lift-impedance.npz"
    assert target.read_bytes() == path.read_bytes()
    records = json.loads((folder / "provenance.json").read_text())
    assert set(records) == {"door-maple", "lift-impedance"}
    got = records["lift-impedance"]
    assert (got["command"], got["commit"], got["seed"]) == ("vistiff train lift", "abc123", 3)
    assert got["training"] == {"atomic_steps": 10, "updates": 5, "wall_s": 1.5}
    success = run_episode(env, _act(agent), FRESH_SEED)["success"]
    assert got["evaluation"]["success_rate"] == float(success)
    assert (got["evaluation"]["episodes"], got["evaluation"]["seed"]) == (1, FRESH_SEED)
    with pytest.raises(ValueError, match="command must be the command that trained"):
        ship.record(run, settings, res, " ", "abc123", 1, FRESH_SEED)
