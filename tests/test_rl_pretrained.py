"""The policies shipped with vistiff: provenance, loading, and success on fresh seeds."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

pytest.importorskip("torch")

from vistiff.backends.policy import load_policy, policy_env  # noqa: E402
from vistiff.cli import app  # noqa: E402
from vistiff.rl.evaluate import evaluate  # noqa: E402
from vistiff.rl.pretrained import (  # noqa: E402
    UnknownPretrainedError,
    available,
    pretrained_policy,
    provenance,
)

runner = CliRunner()
#: Seeds no training run or shipped evaluation used.
FRESH_SEED = 60_000
SHIPPED = available()


@pytest.mark.parametrize("task, method", SHIPPED)
def test_a_shipped_policy_has_its_provenance_and_rebuilds_its_environment(task, method):
    record = provenance()[f"{task}-{method}"]
    assert {"command", "commit", "seed", "evaluation"} <= set(record)
    settings, _ = load_policy(pretrained_policy(task, method))
    assert (settings["task"], settings["method"]) == (task, method)


@pytest.mark.parametrize("task, method", [(t, m) for t, m in SHIPPED
                                          if t in ("lift", "door", "push")])
def test_a_shipped_policy_succeeds_on_most_fresh_episodes(task, method) -> None:
    settings, agent = load_policy(pretrained_policy(task, method))
    res = evaluate(policy_env(settings), lambda o: agent.act(o, deterministic=True),
                   episodes=4, seed=FRESH_SEED)
    assert res["success_rate"] >= 0.75


def test_an_unshipped_policy_is_refused_with_the_list_of_shipped_ones() -> None:
    with pytest.raises(UnknownPretrainedError, match="there are"):
        pretrained_policy("wipe", "nope")
    result = runner.invoke(app, ["eval", "--pretrained", "wipe", "--method", "nope"])
    assert result.exit_code == 2 and "there are" in result.output
    for task, method in SHIPPED:
        assert f"{task} ({method})" in " ".join(result.output.split())
    viewed = runner.invoke(app, ["view", "wipe", "--pretrained", "--method", "nope"])
    assert viewed.exit_code == 2 and "there are" in viewed.output
    both = runner.invoke(app, ["eval", "run", "--pretrained", "lift"])
    assert both.exit_code == 2 and "either RUN or --pretrained" in both.output


@pytest.mark.skipif(not SHIPPED, reason="no policy ships")
def test_cli_evaluates_a_shipped_policy_without_training() -> None:
    task, method = SHIPPED[0]
    result = runner.invoke(app, ["eval", "--pretrained", task, "--method", method,
                                 "--episodes", "1", "--seed", str(FRESH_SEED), "--json"])
    assert result.exit_code == 0, result.output
    res = json.loads(result.output)
    settings, agent = load_policy(pretrained_policy(task, method))
    direct = evaluate(policy_env(settings), lambda o: agent.act(o, deterministic=True),
                      episodes=1, seed=FRESH_SEED)
    assert res["mean_return"] == pytest.approx(direct["mean_return"], rel=1e-9)
