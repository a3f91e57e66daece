"""The Gymnasium step's compiled action mapping and observation (``vistiff/envs/_kernel.py``)
against the same step through MuJoCo's Python bindings, which it replaces."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import vistiff
from vistiff import _mjlib
from vistiff.envs import TaskEnv
from vistiff.errors import InvalidArgumentError

pytestmark = pytest.mark.skipif(not _mjlib.AVAILABLE, reason="needs MuJoCo's C library")


class BindingsEnv(TaskEnv):
    """A TaskEnv that maps actions and observes through the bindings only."""

    def _bind(self) -> None:
        super()._bind()
        self._action_args = self._observe_args = None


def _flat(obs: dict | np.ndarray) -> np.ndarray:
    return np.concatenate(list(obs.values())) if isinstance(obs, dict) else obs


def _run_both(task: str, actions: np.ndarray, **options) -> list[tuple]:
    """Every step's (observation, reward, controller target, stiffness, controls) of both."""
    envs = [TaskEnv(task, seed=4, **options), BindingsEnv(task, seed=4, **options)]
    for env in envs:
        env.reset(seed=11)
    out = []
    for action in actions:
        row = []
        for env in envs:
            obs, reward, *_ = env.step(action)
            c = env.task.controller
            row.append((_flat(obs), reward, *c.target, c.stiffness,
                        env.task.data.ctrl.copy()))
        out.append(tuple(row))
    return out


@pytest.mark.parametrize("task", vistiff.tasks.names())
def test_compiled_step_matches_the_bindings_bit_for_bit(task: str) -> None:
    """Actions partly outside [−1, 1] (so the clip acts), over every task."""
    n = 12 + int(vistiff.make(task).robot.has_gripper)
    actions = np.random.default_rng(3).uniform(-1.4, 1.4, size=(12, n))
    for compiled, reference in _run_both(task, actions):
        for x, y in zip(compiled, reference, strict=True):
            np.testing.assert_array_equal(x, y)


def test_flat_observation_matches_and_each_step_returns_fresh_arrays() -> None:
    actions = np.random.default_rng(5).uniform(-1.0, 1.0, size=(4, 13))
    for compiled, reference in _run_both("lift", actions, obs_mode="flat"):
        np.testing.assert_array_equal(compiled[0], reference[0])
    env = TaskEnv("lift", seed=0)
    first, _ = env.reset(seed=0)
    kept = {k: v.copy() for k, v in first.items()}
    env.step(np.ones(13))
    for k in kept:  # a later step must not write into an observation already returned
        np.testing.assert_array_equal(first[k], kept[k])


@pytest.mark.parametrize("strict", [False, True])
def test_stiffness_above_the_controllers_limit_takes_its_own_path(strict: bool) -> None:
    """With max_stiffness below the action's range, both envs clip (with the controller's
    warning) or, strict, both reject, and stay equal."""
    action = np.full(13, 0.5)
    envs = [TaskEnv("lift", seed=1), BindingsEnv("lift", seed=1)]
    results = []
    for env in envs:
        env.reset(seed=2)
        env.task.controller.max_stiffness = np.full(6, 50.0)
        env.task.controller.strict = strict
        if strict:
            with pytest.raises(ValueError, match="max_stiffness"):
                env.step(action)
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            env.step(action)
        assert caught, "clipping stiffness must warn"
        results.append((env.task.controller.stiffness, *env.task.controller.target))
    if not strict:
        for x, y in zip(*results, strict=True):
            np.testing.assert_array_equal(x, y)
        assert np.all(np.diag(results[0][0]) <= 50.0 + 1e-9)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_is_rejected_and_changes_nothing(bad: float) -> None:
    env = TaskEnv("lift", seed=0)
    env.reset(seed=0)
    before = (*env.task.controller.target, env.task.controller.stiffness,
              env.task.data.ctrl.copy())
    action = np.zeros(13)
    action[7] = bad
    with pytest.raises(InvalidArgumentError, match="finite"):
        env.step(action)
    after = (*env.task.controller.target, env.task.controller.stiffness,
             env.task.data.ctrl.copy())
    for x, y in zip(before, after, strict=True):
        np.testing.assert_array_equal(x, y)


def test_wrench_into_a_buffer_equals_the_returned_reading() -> None:
    env = TaskEnv("push", seed=0)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.full(env.action_space.shape, -0.8))
    robot = env.task.robot
    buffer = np.full(8, 7.0)
    written = robot.wrench(out=buffer[1:7])
    np.testing.assert_array_equal(buffer[1:7], robot.wrench())
    assert written.base is buffer and buffer[0] == buffer[7] == 7.0
    with pytest.raises(InvalidArgumentError, match="out must be"):
        robot.wrench(out=np.zeros(5))
    with pytest.raises(InvalidArgumentError, match="out must be"):
        robot.wrench(out=np.zeros(12)[::2])
