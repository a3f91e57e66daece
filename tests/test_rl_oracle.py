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
