"""Every ``vistiff/<Task>-v0`` steps bit for bit as recorded in ``tests/data/env_step_trace.npz``.

The recording was taken before the Gymnasium step was made cheaper (issue 37, item 8),
so this pins observations, rewards, terminations and ``info`` of the faster step to the
former one. Regenerate only on a deliberate behaviour change:
``python tests/test_env_step_trace.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import vistiff
from vistiff.envs import env_id

TRACE = Path(__file__).parent / "data" / "env_step_trace.npz"
STEPS = 20
INFO_FLOATS = ("time", "reward_progress", "reward_success")
#: Besides every registered id as made: the other observation and reward modes, a
#: self-truncating env two steps long, and ``empty`` holding its pose, which succeeds
#: (so both flags flip inside the traces).
VARIANTS: dict[str, dict] = {
    **{task: {} for task in vistiff.tasks.names()},
    "push-flat-sparse": {"task": "push", "obs_mode": "flat", "reward": "sparse"},
    "lift-direct-short": {"task": "lift", "horizon": 0.1, "time_limit": True},
    "empty-hold": {"task": "empty", "hold": True},
}


def _make(name: str) -> gym.Env:
    options = dict(VARIANTS[name])
    task = options.pop("task", name)
    options.pop("hold", None)
    if options:
        return vistiff.envs.TaskEnv(task, **options)
    return gym.make(env_id(task))


def _parts(obs: dict | np.ndarray) -> list[np.ndarray]:
    return list(obs.values()) if isinstance(obs, dict) else [obs]


def _flat(obs: dict | np.ndarray) -> np.ndarray:
    return np.concatenate(_parts(obs))


def trace(name: str) -> dict[str, np.ndarray]:
    """Reset with a fixed seed and take :data:`STEPS` seeded random steps (actions a little
    beyond [−1, 1], so clipping is exercised; no pose change for a variant that holds),
    resetting when an episode ends."""
    env = _make(name)
    hold = VARIANTS[name].get("hold", False)
    rng = np.random.default_rng(7)
    obs, info = env.reset(seed=3)
    rows: dict[str, list] = {"obs": [_flat(obs)], "reward": [], "terminated": [],
                             "truncated": [], "success": [], **{k: [] for k in INFO_FLOATS}}
    for _ in range(STEPS):
        action = rng.uniform(-1.2, 1.2, size=env.action_space.shape)
        if hold:
            action[:6] = 0.0
        obs, reward, terminated, truncated, info = env.step(action)
        rows["obs"].append(_flat(obs))
        rows["reward"].append(reward)
        rows["terminated"].append(terminated)
        rows["truncated"].append(truncated)
        rows["success"].append(info["success"])
        for k in INFO_FLOATS:
            rows[k].append(info[k])
        if terminated or truncated:
            env.reset()
    env.close()
    return {k: np.asarray(v) for k, v in rows.items()}


@pytest.fixture(scope="module")
def recorded() -> np.lib.npyio.NpzFile:
    return np.load(TRACE)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_step_matches_the_recording_bit_for_bit(name: str, recorded: np.lib.npyio.NpzFile
                                                ) -> None:
    for key, value in trace(name).items():
        np.testing.assert_array_equal(value, recorded[f"{name}/{key}"], err_msg=key, strict=True)


@pytest.mark.parametrize("name", ["lift", "push-flat-sparse"])
def test_step_returns_python_scalars_and_the_documented_info(name: str) -> None:
    env = _make(name)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    assert list(info) == ["success", "time", "reward_progress", "reward_success"]
    assert type(info["success"]) is bool
    assert all(type(info[k]) is float for k in INFO_FLOATS)
    assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("name", ["lift", "push-flat-sparse"])
def test_each_observation_is_a_fresh_array(name: str) -> None:
    env = _make(name)
    first, _ = env.reset(seed=0)
    second = env.step(env.action_space.sample())[0]
    for a in _parts(first):
        assert a.flags.writeable
        assert not any(np.shares_memory(a, b) for b in _parts(second))
    env.close()


@pytest.mark.parametrize("bad", [np.full(13, np.nan), np.r_[np.zeros(12), np.inf],
                                 np.r_[-np.inf, np.zeros(12)], np.zeros(12), np.zeros((1, 13))])
def test_step_refuses_a_bad_action_before_it_commands_anything(bad: np.ndarray) -> None:
    env = vistiff.envs.TaskEnv("lift", seed=0)
    env.reset()
    target, stiffness = env.task.controller.target, env.task.controller.stiffness
    with pytest.raises(ValueError, match="action must"):
        env.step(bad)
    assert all(np.array_equal(x, y) for x, y in zip(env.task.controller.target, target,
                                                     strict=True))
    assert np.array_equal(env.task.controller.stiffness, stiffness)
    assert env.step([0.0] * 13)[1] >= 0.0  # a plain list is an action too


def _grasped_by_mask(task: vistiff.tasks.lift.Lift) -> bool:
    """``Lift.grasped`` as it was written before it became a loop: the reference."""
    g = task.data.contact.geom[:task.data.ncon]
    cube = task.model.geom("cube").id
    other = np.concatenate((g[g[:, 0] == cube, 1], g[g[:, 1] == cube, 0]))
    pads = {task.model.geom(f"{f}_pad").id for f in ("finger_left", "finger_right")}
    return pads <= set(other.tolist())


def _progress_by_names(task: vistiff.tasks.lift.Lift) -> float:
    """``Lift.progress`` as it was written before it read the cube by id: the reference."""
    cube = task.data.body("cube").xpos
    if cube[2] > vistiff.tasks.lift.CUBE_HALF + task.lift_height:
        return 1.0
    reach = 1.0 - np.tanh(10.0 * np.linalg.norm(task.robot.tcp_pose()[0] - cube))
    lift = np.clip((cube[2] - vistiff.tasks.lift.CUBE_HALF) / task.lift_height, 0.0, 1.0)
    return float((reach + 0.25 * _grasped_by_mask(task) + lift) / 2.25)


def test_lift_grasp_and_progress_follow_the_reference_through_a_grasp() -> None:
    task = vistiff.make("lift", seed=0)
    expert, seen = task.expert(), set()
    for _ in range(180):  # 3.6 s at 50 Hz: reach, close, lift
        task.controller.command(expert(task))
        task.step(20)
        assert task.grasped() is _grasped_by_mask(task)
        assert task.progress() == _progress_by_names(task)
        seen.add(task.grasped())
    assert seen == {False, True}


def _record() -> None:
    TRACE.parent.mkdir(exist_ok=True)
    np.savez_compressed(TRACE, **{f"{name}/{key}": value for name in VARIANTS
                                  for key, value in trace(name).items()})
    print(f"wrote {TRACE}")


if __name__ == "__main__":
    _record()
    sys.exit(0)
