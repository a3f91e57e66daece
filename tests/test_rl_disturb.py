"""vistiff.rl.disturb: the disturbance axis is seeded, checked, and does what it says."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff.cli import app
from vistiff.rl.disturb import (
    Disturbance,
    DisturbanceRangeError,
    Disturber,
    from_options,
    parse_range,
    with_obstacle,
)
from vistiff.rl.evaluate import DISTURBED_KEYS, FORCE_KEYS, evaluate, run_episode
from vistiff.rl.pamdp import make_env


def _reach_up(env):
    """Reach the workspace's top middle at the top stiffness, over and over: no contact."""
    params = np.ones(env.max_params)
    params[:2] = 0.0
    return lambda o: (env.names.index("reach"), params)


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"kind": "object-shift", "magnitude": (0.005, 0.02)}, ["magnitude (object-shift)",
                                                            "0.01", "0.03", "0.005"]),
    ({"kind": "arm-push", "magnitude": (10.0, 100.0)}, ["magnitude (arm-push)", "60",
                                                        "100.0", "(N)"]),
    ({"kind": "obstacle", "magnitude": (0.02, float("nan"))}, ["obstacle", "nan"]),
    ({"kind": "arm-push", "window": (0.5, 1.5)}, ["window", "1.5"]),
    ({"kind": "wobble"}, ["kind", "wobble", "object-shift"]),
])
def test_out_of_range_disturbances_name_the_argument_value_and_range(kwargs, words):
    with pytest.raises(DisturbanceRangeError) as err:
        Disturbance(**kwargs)
    assert isinstance(err.value, ValueError)
    for w in words:
        assert w in str(err.value)


def test_ranges_parse_from_the_command_line():
    assert parse_range("10:20") == (10.0, 20.0) and parse_range("0.02") == (0.02, 0.02)
    with pytest.raises(DisturbanceRangeError, match="LOW:HIGH"):
        parse_range("1:2:3")
    assert from_options(None) is None
    with pytest.raises(DisturbanceRangeError, match="--disturb KIND"):
        from_options(None, "1:2")
    assert from_options("arm-push", "5:6", 3).magnitude_range == (5.0, 6.0)


def _plan(kind: str, seed: int, episode: int, env) -> tuple:
    d = Disturber(Disturbance(kind, seed=seed))
    d.begin(env, episode)
    return d.plan.step, d.plan.magnitude, tuple(d.plan.direction)


def test_draws_depend_on_the_two_seeds_only():
    env = make_env("push")
    a = _plan("arm-push", 1, 50_000, env)
    assert _plan("arm-push", 1, 50_000, env) == a  # reproducible
    assert _plan("arm-push", 2, 50_000, env) != a  # another stream
    assert _plan("arm-push", 1, 50_001, env) != a  # another episode
    step, magnitude, direction = a
    assert 3 <= step <= 60 and 10.0 <= magnitude <= 30.0  # 2-40 % of 150 steps
    assert direction[2] == 0.0 and np.linalg.norm(direction) == pytest.approx(1.0)


def test_the_obstacle_twin_runs_as_the_plain_environment_until_placed():
    env = make_env("lift")
    twin = with_obstacle(env)
    rng = np.random.default_rng(0)
    actions = [(int(rng.integers(len(env.names))), rng.uniform(-1, 1, env.max_params))
               for _ in range(3)]

    def play(e):
        it = iter(actions)
        return run_episode(e, lambda o: next(it, actions[-1]), 7)

    a, b = play(env), play(twin)
    for key in ("return", "peak_force", "mean_force", "controller_energy", *FORCE_KEYS):
        assert a[key] == b[key] or (np.isnan(a[key]) and np.isnan(b[key])), key


def test_the_obstacle_needs_its_twin():
    env = make_env("lift")
    with pytest.raises(ValueError, match="with_obstacle"):
        Disturber(Disturbance("obstacle")).begin(env, 0)


def test_a_push_on_the_arm_reaches_the_sensor_while_it_acts():
    env = make_env("lift")
    # Reach far above the cube: the only force on the tool is the push.
    res = evaluate(env, _reach_up(env), 2, seed=3,
                   disturbance=Disturbance("arm-push", (20.0, 20.0), seed=5, window=(0.1, 0.1)))
    for e in res["episodes"]:
        assert e["disturbed"] and e["disturbance_magnitude"] == 20.0
        assert e["disturbance_time"] == pytest.approx(0.05 * 15)  # 10 % of 150 steps
        assert e["disturbed_peak_force"] == pytest.approx(20.0, rel=1e-6)
        assert e["peak_force"] == pytest.approx(20.0, rel=1e-6)
    assert res["disturbed_rate"] == 1.0 and set(DISTURBED_KEYS) <= set(res)


def test_an_object_shift_moves_the_object_by_its_magnitude():
    env = make_env("push")
    start = {}

    up = _reach_up(env)

    def policy(o):
        start.setdefault("block", env.task.block_pos())
        return up(o)

    e = run_episode(env, policy, 4, disturbance=Disturbance("object-shift", (0.02, 0.02),
                                                            window=(0.1, 0.1)))
    moved = env.task.block_pos() - start["block"]
    assert e["disturbed"] and e["shift_body"] == "block"
    assert np.linalg.norm(moved[:2]) == pytest.approx(0.02, abs=1e-3)


def test_the_door_frame_is_back_home_after_a_shifted_episode():
    env = make_env("door")
    env.reset(seed=1)
    m = env.task.model
    home = m.body_pos[m.body("door_frame").id].copy()
    e = run_episode(env, _reach_up(env), 1, disturbance=Disturbance("object-shift", (0.03, 0.03),
                                                            window=(0.05, 0.05)))
    assert e["disturbed"] and e["shift_body"] == "door_frame"
    assert np.array_equal(m.body_pos[m.body("door_frame").id], home)


def test_vistiff_eval_refuses_a_disturbance_out_of_range():
    runner = CliRunner()
    res = runner.invoke(app, ["eval", "--pretrained", "lift", "--episodes", "1", "--disturb",
                              "arm-push", "--disturb-range", "0:100"])
    assert res.exit_code == 2 and "60" in res.output and "arm-push" in res.output
    res = runner.invoke(app, ["eval", "--pretrained", "lift", "--disturb", "wobble"])
    assert res.exit_code == 2 and "wobble" in res.output
