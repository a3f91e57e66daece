"""Record primitive-policy episodes as demonstrations (``vistiff eval --record``).

Each episode becomes one ``demo_<i>`` of a vistiff demo file (:mod:`vistiff.data.demos`),
one sample per atomic step, taken after the step like a teleoperation sample: the
measured TCP state, the command in force during the step (target pose, diagonal
stiffness, gripper), the primitive running, its call index and the step's reward; and a
``calls/`` table with one row per primitive call. So ``vistiff data export`` and
``vistiff data info`` work on evaluation episodes as on demonstrations.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vistiff._staging import staged
from vistiff.data.demos import write_demo
from vistiff.envs.primitive_env import AtomicStep, PrimitiveEnv
from vistiff.rl.evaluate import Policy, evaluate

_STEP_KEYS = ("time", "cmd_pos", "cmd_quat", "cmd_stiffness", "tcp_pos", "tcp_quat",
              "tcp_twist", "wrench", "gripper", "cmd_gripper", "primitive", "primitive_call",
              "reward")
_CALL_KEYS = ("primitive", "params", "first_step", "atomic_steps", "affordance",
              "primitive_success", "reward")


class EpisodeRecorder:
    """An :class:`~vistiff.envs.primitive_env.EpisodeObserver` writing episodes to a file.

    An episode is written when its budget of atomic steps is spent, complete; one cut
    short (the next reset or :meth:`close` came first) is written marked incomplete.
    Recording starts at the first reset after the recorder is attached.

    Parameters
    ----------
    env : PrimitiveEnv
        The environment to watch; the recorder adds itself to ``env.observers``.
    path : str or Path
        Demo file to create or extend.
    device : str
        Stored as each demo's ``device`` attribute (e.g. ``"policy:impedance"``).
    attrs : dict, optional
        Further attributes of every demo (e.g. the run folder).
    """

    def __init__(self, env: PrimitiveEnv, path: str | Path, device: str = "policy",
                 attrs: dict[str, Any] | None = None) -> None:
        self.env, self.path, self.device = env, Path(path), device
        self.attrs = dict(attrs or {})
        self.written: list[str] = []
        self._steps: dict[str, list] | None = None
        self._calls: dict[str, list] = {}
        self._summary: dict[str, Any] = {}
        env.observers.append(self)

    def on_reset(self, env: PrimitiveEnv) -> None:
        self._write(complete=False)
        self._steps = {k: [] for k in (*_STEP_KEYS, "qpos")}
        self._calls = {k: [] for k in _CALL_KEYS}
        # Read now: the attributes are written after the episode, perhaps after a reset.
        self._summary = {"seed": -1 if env.task.seed is None else int(env.task.seed),
                         "return": 0.0, "success": False, "ever_success": False}

    def on_atomic_step(self, env: PrimitiveEnv, step: AtomicStep) -> None:
        if self._steps is None:  # attached mid-episode: recording starts at the next reset
            return
        task, robot = env.task, env.task.robot
        pos, quat = task.controller.target
        tcp_pos, tcp_quat = robot.tcp_pose()
        sample = {"time": task.time, "cmd_pos": pos, "cmd_quat": quat,
                  "cmd_stiffness": np.diag(task.controller.stiffness).copy(),
                  "tcp_pos": tcp_pos, "tcp_quat": tcp_quat, "tcp_twist": robot.tcp_twist(),
                  "wrench": robot.wrench(), "gripper": robot.gripper_width(),
                  "cmd_gripper": robot.gripper_command(),
                  "primitive": env.names.index(step.primitive), "primitive_call": step.call,
                  "reward": step.reward, "qpos": task.data.qpos.copy()}
        for key, value in sample.items():
            self._steps[key].append(value)

    def on_call(self, env: PrimitiveEnv, info: dict[str, Any]) -> None:
        steps, calls = self._steps, self._calls
        if steps is None:
            return
        n = int(info["atomic_steps"])
        reward = (info["reward_progress"] + info["reward_success"]
                  + info["reward_affordance_penalty"])
        if n:  # the penalty is paid with the call's last step: the step rewards sum to it
            steps["reward"][-1] += info["reward_affordance_penalty"]
        params = np.zeros(env.max_params)
        params[:len(info["params"])] = info["params"]
        row = {"primitive": env.names.index(info["primitive"]), "params": params,
               "first_step": len(steps["time"]) - n, "atomic_steps": n,
               "affordance": info["affordance"],
               "primitive_success": info["primitive_success"], "reward": reward}
        for key, value in row.items():
            calls[key].append(value)
        self._summary["return"] += reward
        self._summary.update(success=bool(info["success"]),
                             ever_success=bool(info["ever_success"]))
        if env.steps >= env.budget:
            self._write(complete=True)

    def close(self) -> None:
        """Write an episode still running (marked incomplete) and stop watching."""
        self._write(complete=False)
        if self in self.env.observers:
            self.env.observers.remove(self)

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write(self, complete: bool) -> None:
        steps, self._steps = self._steps, None
        if not steps or not steps["time"]:
            return
        env = self.env
        attrs = {"task": env.task.name, "device": self.device,
                 "control_hz": 1.0 / env.task.timestep,
                 "record_hz": 1.0 / (env.library.physics_steps * env.task.timestep),
                 "primitive_names": list(env.names), "param_dims": list(env.param_dims),
                 **self._summary, **self.attrs}
        qpos = np.asarray(steps.pop("qpos"))
        fields = {k: np.asarray(v) for k, v in steps.items()}
        calls = {k: np.asarray(v) for k, v in self._calls.items()}
        # The whole state per step, so that a viewer can redraw the scene (vistiff.viz).
        sim = {"sim": {"time": fields["time"], "qpos": qpos}}
        self.written.append(write_demo(self.path, attrs, fields, calls, complete=complete,
                                       streams=sim))


def record_evaluation(env: PrimitiveEnv, policy: Policy, episodes: int, seed: int,
                      out: str | Path, force: bool = False, device: str = "policy",
                      attrs: dict[str, Any] | None = None) -> dict:
    """:func:`~vistiff.rl.evaluate.evaluate` with every episode recorded to the demo file
    ``out``, which appears only once all are written.

    Returns
    -------
    dict
        ``evaluate``'s result.

    Raises
    ------
    InvalidArgumentError
        When ``out`` exists and ``force`` is False.
    """
    with staged(Path(out), force) as path, EpisodeRecorder(env, path, device, attrs):
        return evaluate(env, policy, episodes, seed=seed)
