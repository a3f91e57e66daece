"""Gymnasium environments: API conformance, action mapping, termination."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vistiff
from vistiff.envs import env_id
from vistiff.envs import task_env as te
from vistiff.envs.task_env import MAX_STEP_TRANSLATION_M, ROT_STIFFNESS_RANGE, TaskEnv


@pytest.mark.parametrize("task", vistiff.tasks.names())
def test_check_env_passes(task: str) -> None:
    env = gym.make(env_id(task))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_ids_follow_the_convention() -> None:
    assert env_id("lift") == "vistiff/Lift-v0"
    assert "vistiff/Door-v0" in gym.registry


def test_action_maps_to_pose_delta_and_stiffness_range() -> None:
    env = TaskEnv("lift", seed=0)
    env.reset()
    pos, _ = env.task.controller.target
    action = np.zeros(13)
    action[0] = 1.0
    action[6:9] = [-1.0, 0.0, 1.0]
    action[9:12] = [-1.0, -1.0, 1.0]
    cmd = env.action_to_command(action)
    np.testing.assert_allclose(cmd.position, pos + [MAX_STEP_TRANSLATION_M, 0, 0])
    lo, hi = env.task.stiffness_range
    r_lo, r_hi = ROT_STIFFNESS_RANGE
    np.testing.assert_allclose(cmd.stiffness, [lo, (lo + hi) / 2, hi, r_lo, r_lo, r_hi])
    assert cmd.gripper == pytest.approx(0.08)  # action[12] ≤ 0 opens, > 0 closes
    with pytest.raises(ValueError, match="action"):
        env.action_to_command(np.full(13, np.nan))
    with pytest.raises(ValueError, match="action"):
        env.action_to_command(np.zeros(12))


def test_flat_observations_and_sparse_reward() -> None:
    env = TaskEnv("push", seed=0, obs_mode="flat", reward="sparse")
    obs, _ = env.reset()
    assert env.observation_space.contains(obs)
    _, reward, terminated, truncated, info = env.step(np.zeros(13))
    assert reward == 0.0 and not terminated and not truncated and info["success"] is False


def test_old_constant_names_still_work() -> None:
    assert (te.MAX_DELTA_POS, te.MAX_DELTA_ROT) == (0.05, 0.3)
    assert te.ROT_STIFFNESS == (10.0, 300.0)


def test_direct_env_truncates_itself_at_the_horizon() -> None:
    env = TaskEnv("push", seed=0, horizon=0.5)  # 0.5 s at 20 Hz: 10 steps
    assert env.max_episode_steps == env.max_steps == 10
    env.reset()
    flags = [env.step(np.zeros(13))[3] for _ in range(10)]
    assert flags == [False] * 9 + [True]


@pytest.mark.parametrize("task", vistiff.tasks.names())
def test_registered_ids_carry_the_horizon_as_max_episode_steps(task: str) -> None:
    # Independent of the env: the task's horizon (s) at the 20 Hz policy rate.
    horizon = vistiff.tasks.registry.task_class(task).horizon
    assert gym.spec(env_id(task)).max_episode_steps == round(horizon * 20)


def test_timelimit_truncates_registered_envs_not_the_env() -> None:
    env = gym.make(env_id("push"), max_episode_steps=4)
    assert env.unwrapped.time_limit is False
    env.reset(seed=0)
    flags = [env.step(np.zeros(13))[3] for _ in range(4)]
    assert flags == [False] * 3 + [True]
    # The env alone never truncates: past its own horizon it runs on.
    inner = env.unwrapped
    inner.reset(seed=0)
    assert not any(inner.step(np.zeros(13))[3] for _ in range(inner.max_episode_steps + 2))
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make(env_id("push"), horizon=0.5)


@pytest.mark.parametrize("mode", ["shaped", "sparse"])
def test_reward_terms_in_info_sum_to_the_reward(mode: str) -> None:
    env = TaskEnv("lift", seed=0, reward=mode)
    env.reset()
    actions = np.random.default_rng(1).uniform(-1, 1, size=(5, 13))
    for a in actions:
        _, reward, _, _, info = env.step(a)
        # Recomputed from the task's own state after the step.
        task = env.task
        progress = float(np.clip(task.progress(), 0.0, 1.0)) if mode == "shaped" else 0.0
        assert info["reward_progress"] == progress
        assert info["reward_success"] == float(task.success())
        assert reward == info["reward_progress"] + info["reward_success"]


def test_success_terminates_with_the_bonus() -> None:
    env = TaskEnv("groove", seed=0, horizon=12.0)
    env.reset()
    task = env.task
    expert = task.expert()
    from vistiff.tasks.expert import run_policy

    run_policy(task, expert, seconds=6.0, stop_on_success=False)  # drive it home
    _, reward, terminated, _, info = env.step(np.concatenate((np.zeros(6), np.ones(6))))
    assert terminated and info["success"] and reward >= 1.0


def test_bad_env_options() -> None:
    for kwargs in ({"obs_mode": "pixels"}, {"reward": "dense"}, {"control_hz": 0.0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            TaskEnv("lift", **kwargs)


def test_env_reset_with_a_seed_repeats_the_episode() -> None:
    env = TaskEnv("lift", seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, 13))

    def episode(seed: int) -> np.ndarray:
        obs, _ = env.reset(seed=seed)
        trace = [obs["object"]]
        for a in actions:
            trace.append(env.step(a)[0]["object"])
        return np.concatenate(trace)

    first = episode(5)
    episode(9)
    np.testing.assert_array_equal(first, episode(5))


def test_blocked_tool_does_not_wind_up_its_target() -> None:
    env = TaskEnv("press", seed=0)
    env.reset()
    action = np.zeros(12)
    action[2] = -1.0
    action[6:] = 1.0  # stiffest
    for _ in range(60):  # far more than the distance to the plate
        env.step(action)
    task = env.task
    gap = np.linalg.norm(task.controller.target[0] - task.robot.tcp_pose()[0])
    assert gap <= 0.05 * np.sqrt(3) + 1e-9


@pytest.mark.parametrize(
    "kwargs",
    [{"horizon": -1.0}, {"horizon": float("nan")}, {"control_hz": 300.0},
     {"task_options": {"seed": 3}}],
)
def test_env_rejects_bad_settings(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        TaskEnv("lift", **kwargs)
    env = TaskEnv("lift")
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"fast": True})
