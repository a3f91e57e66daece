"""Gymnasium environments over the tasks: VICES-style delta pose + stiffness actions.

Episodes follow Gymnasium's conventions: the registered ids (``vistiff/<Task>-v0``) carry
``max_episode_steps`` (the task's horizon at the default 20 Hz policy rate) and
:class:`gymnasium.wrappers.TimeLimit` truncates them; the environment itself only
terminates (on success). A :class:`TaskEnv` built directly has no TimeLimit around it,
so by default it truncates itself after the same number of steps (``time_limit=True``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

import vistiff
from vistiff import _mjlib
from vistiff._checks import finite_scalar
from vistiff.command import GRIPPER_MAX_WIDTH, Command
from vistiff.envs import _kernel
from vistiff.errors import InvalidArgumentError

#: Largest TCP translation one policy step may command, m (VICES; also the atomic
#: primitive's step in :mod:`vistiff.rl.primitives`).
MAX_STEP_TRANSLATION_M = 0.05
#: Largest TCP rotation one policy step may command, rad (per rotation-vector component;
#: the atomic primitive's yaw).
MAX_STEP_ROTATION_RAD = 0.3
#: Old names of the two step limits.
MAX_DELTA_POS, MAX_DELTA_ROT = MAX_STEP_TRANSLATION_M, MAX_STEP_ROTATION_RAD
#: Range (low, high) in Nm/rad that the rotational stiffness actions map into.
ROT_STIFFNESS_RANGE = (10.0, 300.0)
#: Old name of :data:`ROT_STIFFNESS_RANGE`.
ROT_STIFFNESS = ROT_STIFFNESS_RANGE
#: Workspace box (low, high) the target is kept inside, m, world frame.
WORKSPACE_LOW = np.array([0.25, -0.45, -0.02])
WORKSPACE_HIGH = np.array([0.80, 0.45, 0.70])
#: Policy rate of the environments unless ``control_hz`` says otherwise, Hz (robosuite's).
DEFAULT_CONTROL_HZ = 20.0


def episode_steps(horizon: float, control_hz: float = DEFAULT_CONTROL_HZ) -> int:
    """Policy steps in an episode of ``horizon`` s at ``control_hz`` Hz (at least 1).

    The registered ``max_episode_steps`` of ``vistiff/<Task>-v0`` is
    ``episode_steps(task.horizon)``.
    """
    return max(1, round(horizon * control_hz))


def _rotated(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """``mul(from_rotvec(rotvec), quat)`` (:mod:`vistiff._quat`), bit for bit, in two
    MuJoCo calls: those helpers' conversions and checks cost more than the rotation."""
    angle = math.sqrt(rotvec.dot(rotvec))  # np.linalg.norm's own formula for a vector
    turn = np.array([1.0, 0.0, 0.0, 0.0])
    if angle > 1e-12:
        mujoco.mju_axisAngle2Quat(turn, rotvec / angle, angle)
    out = np.empty(4)
    mujoco.mju_mulQuat(out, turn, quat)
    return out


def _check_modes(obs_mode: str, reward: str, render_mode: str | None,
                 task_options: dict[str, Any] | None, horizon: float | None,
                 time_limit: bool) -> None:
    """Reject :class:`TaskEnv` options that need no task to be judged."""
    if obs_mode not in ("dict", "flat"):
        raise InvalidArgumentError(f"obs_mode must be 'dict' or 'flat', got {obs_mode!r}")
    if reward not in ("shaped", "sparse"):
        raise InvalidArgumentError(f"reward must be 'shaped' or 'sparse', got {reward!r}")
    if render_mode not in (None, "rgb_array"):
        raise InvalidArgumentError(f"render_mode must be None or 'rgb_array', got "
                                   f"{render_mode!r}")
    if task_options and "seed" in task_options:
        raise InvalidArgumentError("task_options must not hold 'seed'; pass seed= instead")
    if not isinstance(time_limit, (bool, np.bool_)):
        raise InvalidArgumentError(f"time_limit must be True or False, got {time_limit!r}")
    if horizon is not None and not time_limit:
        raise InvalidArgumentError(
            f"horizon={horizon!r} needs time_limit=True; through gymnasium.make (which passes "
            "time_limit=False and wraps TimeLimit) pass max_episode_steps instead")


class TaskEnv(gym.Env):
    """A vistiff task as a Gymnasium environment.

    Actions (Box in [−1, 1]): Δposition (3, ×5 cm) and Δrotation vector (3, ×0.3 rad,
    world frame) from the measured TCP pose to the new impedance target, then per-axis
    stiffness (3 translational mapped linearly into the task's ``stiffness_range`` in
    N/m, 3 rotational into [10, 300] Nm/rad), plus one gripper value (> 0 closes) for
    tasks with the gripper. The policy acts at ``control_hz`` over the 1 kHz controller.

    Parameters
    ----------
    task : str
        Registered task name.
    seed : int, optional
        Seed of the first reset.
    obs_mode : {"dict", "flat"}
        Dict observation or one flat Box.
    reward : {"shaped", "sparse"}
        "sparse": 1 on success, else 0. "shaped": the task's progress in
        [0, 1] every step plus 1 on success.
    control_hz : float
        Policy rate, Hz (default 20).
    horizon : float, optional
        Episode length in s (default: the task's); sets :attr:`max_episode_steps`.
        Only with ``time_limit=True``: through ``gymnasium.make`` pass
        ``max_episode_steps`` instead.
    task_options : dict, optional
        Options passed to :func:`vistiff.make`.
    render_mode : {None, "rgb_array"}
    time_limit : bool
        Truncate after :attr:`max_episode_steps` steps. The registered ids pass False:
        there :class:`gymnasium.wrappers.TimeLimit` truncates, as in Gymnasium's own
        environments.

    Notes
    -----
    ``info`` after a step holds ``success``, ``time`` (s) and the reward terms
    ``reward_progress`` (the clipped progress; 0 for "sparse") and ``reward_success``
    (1 on success), whose sum is the reward.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(DEFAULT_CONTROL_HZ)}

    def __init__(self, task: str, seed: int | None = None,
                 obs_mode: Literal["dict", "flat"] = "dict",
                 reward: Literal["shaped", "sparse"] = "shaped",
                 control_hz: float = DEFAULT_CONTROL_HZ, horizon: float | None = None,
                 task_options: dict[str, Any] | None = None, render_mode: str | None = None,
                 time_limit: bool = True) -> None:
        _check_modes(obs_mode, reward, render_mode, task_options, horizon, time_limit)
        self.task = vistiff.make(task, seed=seed, **(task_options or {}))
        rate = 1.0 / self.task.timestep
        control_hz = finite_scalar("control_hz", control_hz, 0.0, rate, low_open=True)
        if abs(rate / control_hz - round(rate / control_hz)) > 1e-6:
            raise InvalidArgumentError(
                f"control_hz must divide the physics rate {rate:.0f} Hz, got {control_hz}")
        self.obs_mode, self.reward_mode, self.render_mode = obs_mode, reward, render_mode
        self.steps_per_action = max(1, round(1.0 / (control_hz * self.task.timestep)))
        self.horizon = (self.task.horizon if horizon is None
                        else finite_scalar("horizon", horizon, 0.0, np.inf, low_open=True))
        #: Steps after which the episode is truncated (by this env with ``time_limit``,
        #: else by TimeLimit).
        self.max_episode_steps = episode_steps(self.horizon, control_hz)
        self.time_limit = bool(time_limit)
        self._steps = 0
        self.has_gripper = self.task.robot.has_gripper
        n_act = 12 + int(self.has_gripper)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        n_obj = self.task.object_state().shape[0]
        parts = {
            "joint_pos": 7, "joint_vel": 7, "tcp_pos": 3, "tcp_quat": 4, "tcp_twist": 6,
            "wrench": 6, "stiffness": 6, "gripper": 1, "object": n_obj,
        }
        self._parts = parts
        box = {k: spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
               for k, n in parts.items()}
        self.observation_space = (spaces.Dict(box) if obs_mode == "dict" else
                                  spaces.Box(-np.inf, np.inf, shape=(sum(parts.values()),),
                                             dtype=np.float64))
        self._seed_next = seed
        self._renderer = None
        # Per-axis stiffness ranges as arrays: one affine map per step instead of two.
        k_lo, k_hi = self.task.stiffness_range
        r_lo, r_hi = ROT_STIFFNESS_RANGE
        self._k_low = np.array([k_lo] * 3 + [r_lo] * 3, dtype=np.float64)
        self._k_span = np.array([k_hi] * 3 + [r_hi] * 3, dtype=np.float64) - self._k_low
        self._n_obs = sum(parts.values())
        self._slices = {}
        start = 0
        for name, n in parts.items():
            self._slices[name] = slice(start, start + n)
            start += n
        self._bind()

    def _bind(self) -> None:
        """Arguments of the compiled action mapping and observation
        (:mod:`vistiff.envs._kernel`): views into this task's MjData and controller,
        rebuilt on every reset. Without MuJoCo's C library (or with
        ``VISTIFF_FAST_LOOP=0``) the step runs through the bindings instead."""
        self._action_args: tuple | None = None
        self._observe_args: tuple | None = None
        if not _mjlib.AVAILABLE:
            return
        t = self.task
        robot, ctrl, d = t.robot, t.controller, t.data
        self._scratch = np.zeros(_kernel.SCRATCH_SIZE)
        grip = robot._gripper_act if robot.has_gripper else -1
        st = ctrl._st
        self._action_args = (
            d.site_xpos, d.site_xmat, robot.tcp_id, WORKSPACE_LOW, WORKSPACE_HIGH,
            MAX_STEP_TRANSLATION_M, MAX_STEP_ROTATION_RAD, self._k_low, self._k_span,
            self._scratch, ctrl._kcmd, st.x_cmd, st.q_cmd, st.v_d, st.a_d, st.w_ff, d.ctrl,
            int(grip), GRIPPER_MAX_WIDTH)
        self._addresses = (_mjlib.address(t.model), _mjlib.address(d))
        self._observe_args = (
            d.qpos, d.qvel,
            robot.qpos_slice.start, robot.dof_slice.start, d.site_xpos, d.site_xmat,
            robot.tcp_id, int(mujoco.mjtObj.mjOBJ_SITE), np.zeros(6), ctrl._k,
            robot.finger_qpos_addresses)

    @property
    def max_steps(self) -> int:
        """Old name of :attr:`max_episode_steps`."""
        return self.max_episode_steps

    # ------------------------------------------------------------------ helpers
    def _observe(self) -> dict[str, np.ndarray] | np.ndarray:
        if self._observe_args is None:
            return self._observe_bindings()
        t = self.task
        out = np.empty(self._n_obs)
        _kernel.observe_robot(_mjlib.ENV_ENTRIES, *self._addresses, out, *self._observe_args)
        t.robot.wrench(out=out[self._slices["wrench"]])
        out[self._slices["object"]] = t.object_state()
        if self.obs_mode == "dict":
            return {name: out[sl] for name, sl in self._slices.items()}
        return out

    def _observe_bindings(self) -> dict[str, np.ndarray] | np.ndarray:
        """:meth:`_observe` through the Python bindings (the reference it matches)."""
        t = self.task
        robot = t.robot
        pos, quat = robot.tcp_pose()
        values = (
            robot.joint_positions(),
            robot.joint_velocities(),
            pos,
            quat,
            robot.tcp_twist(),
            robot.wrench(),
            t.controller.active_stiffness.diagonal().copy(),
            np.array([robot.gripper_width()]),
            np.asarray(t.object_state(), dtype=np.float64),
        )
        if self.obs_mode == "dict":
            return dict(zip(self._parts, values, strict=True))
        return np.concatenate(values)

    def _checked_action(self, action: np.ndarray) -> np.ndarray:
        """``action`` as float64 of the action space's shape, finite, clipped to [−1, 1]."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise InvalidArgumentError(
                f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise InvalidArgumentError(f"action must be finite, got {a}")
        # np.clip's Python wrapper costs more than the two ufuncs; same values when finite.
        return np.minimum(np.maximum(a, -1.0), 1.0)

    def _targets(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                str | None]:
        """Target position, orientation, diagonal stiffness (6,) and gripper word of a
        checked action ``a`` (see :meth:`action_to_command`)."""
        # Deltas apply to the measured TCP pose (as in VICES/robosuite), so a blocked tool
        # cannot wind its target up: the force stays bounded by K times one delta.
        pos, quat = self.task.robot.tcp_pose()
        pos = np.minimum(np.maximum(pos + MAX_STEP_TRANSLATION_M * a[:3], WORKSPACE_LOW),
                         WORKSPACE_HIGH)
        quat = _rotated(quat, MAX_STEP_ROTATION_RAD * a[3:6])
        # unit_to_range's formula, on both stiffness triples at once.
        stiffness = self._k_low + (a[6:12] + 1.0) / 2.0 * self._k_span
        gripper = None
        if self.has_gripper:
            gripper = "close" if a[12] > 0.0 else "open"
        return pos, quat, stiffness, gripper

    def action_to_command(self, action: np.ndarray) -> Command:
        """Map an action in [−1, 1] to the :class:`~vistiff.Command` it stands for."""
        pos, quat, stiffness, gripper = self._targets(self._checked_action(action))
        return Command(position=pos, orientation=quat, stiffness=stiffness, gripper=gripper)

    def _apply(self, action: np.ndarray) -> None:
        """Send ``action`` to the controller: what ``controller.command`` does with
        :meth:`action_to_command`'s Command, each value checked once, here, rather than
        by the Command and again by the controller; compiled where it can be."""
        if self._action_args is None:
            self._apply_bindings(action)
            return
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise InvalidArgumentError(
                f"action must have shape {self.action_space.shape}, got {a.shape}")
        code = _kernel.apply_action(_mjlib.ENV_ENTRIES, a, self.task.controller.max_stiffness,
                                    *self._action_args)
        if code == _kernel.NOT_FINITE:
            raise InvalidArgumentError(f"action must be finite, got {a}")
        if code == _kernel.ABOVE_MAX:  # nothing written: the bindings' path clips or rejects
            self._apply_bindings(a)

    def _apply_bindings(self, action: np.ndarray) -> None:
        """:meth:`_apply` through the Python bindings (the reference it matches)."""
        pos, quat, stiffness, gripper = self._targets(self._checked_action(action))
        # Valid by construction (clipped, unit, in the task's range): checked once here.
        # The quaternion is normalised as set_target's unit_quaternion does, bit for bit.
        self.task.controller._set_checked(pos, quat / math.sqrt(quat.dot(quat)), stiffness)
        if gripper is not None:
            self.task.robot.set_gripper(gripper)

    def reward_terms(self) -> dict[str, float]:
        """The terms of the reward in the current state; the reward is their sum.

        Returns
        -------
        dict
            ``reward_progress``: the task's progress clipped to [0, 1] ("shaped"; 0 for
            "sparse"); ``reward_success``: 1 on success, else 0.
        """
        return self._reward_terms(bool(self.task.success()))

    def _reward_terms(self, success: bool) -> dict[str, float]:
        """:meth:`reward_terms`, given ``task.success()`` of the current state."""
        progress = 0.0
        if self.reward_mode == "shaped":
            # min/max: np.clip's cost on one float, same value (NaN included).
            progress = min(max(float(self.task.progress()), 0.0), 1.0)
        return {"reward_progress": progress, "reward_success": float(success)}

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        if options:
            raise InvalidArgumentError(f"reset takes no options, got {options!r}")
        super().reset(seed=seed)
        if seed is None and self._seed_next is not None:
            seed = self._seed_next
        self._seed_next = None
        self.task.reset(seed=seed)
        self._bind()
        self._steps = 0
        return self._observe(), {"success": False}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        task = self.task
        self._apply(action)
        task.step(self.steps_per_action)
        self._steps += 1
        terminated = bool(task.success())
        truncated = bool(self.time_limit and not terminated
                         and self._steps >= self.max_episode_steps)
        terms = self._reward_terms(terminated)
        reward = terms["reward_progress"] + terms["reward_success"]
        info = {"success": terminated, "time": task.time, **terms}
        return self._observe(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.task.model, 240, 320)
        self._renderer.update_scene(self.task.data, camera="front")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
