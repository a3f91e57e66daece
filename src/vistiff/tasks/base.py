"""The :class:`Task`: a MuJoCo scene around the Panda, its controller and its metrics."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff.control import CartesianImpedance
from vistiff.control import _kernel as kn
from vistiff.robot import Robot, add_panda, configure_options
from vistiff.robot import panda_params as P
from vistiff.tasks import _loop
from vistiff.tasks import metrics as M
from vistiff.tasks.scene import add_room


class Task:
    """A scene with a Panda under Cartesian impedance control.

    Subclasses set :attr:`tool`, add their objects in :meth:`build_scene`,
    randomise in :meth:`randomize` and judge in :meth:`success`.

    Parameters
    ----------
    seed : int, optional
        Seed for the task's random generator (:attr:`rng`).
    timestep : float
        Physics step in s (default 0.001: 1 kHz, the real Panda's control rate);
        the controller runs at every physics step.
    controller : dict, optional
        Keyword options of :class:`~vistiff.control.CartesianImpedance`.
    tool : str, optional
        Override the task's tool (see :data:`vistiff.robot.TOOLS`).
    """

    name: ClassVar[str] = "task"
    tool: ClassVar[str] = "gripper"
    #: Joint angles the arm starts from (rad).
    home: ClassVar[np.ndarray] = P.Q_READY

    def __init__(self, seed: int | None = None, timestep: float = 0.001,
                 controller: dict[str, Any] | None = None, tool: str | None = None) -> None:
        timestep = finite_scalar("timestep", timestep, 0.0, 0.01, low_open=True)
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        spec = mujoco.MjSpec()
        spec.modelname = self.name
        configure_options(spec, timestep)
        add_panda(spec, tool or self.tool)
        add_room(spec)
        self.build_scene(spec)
        self.spec = spec
        self.model: mujoco.MjModel = spec.compile()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.robot = Robot(self.model, self.data)
        self._place_robot()
        self.controller = CartesianImpedance(self.robot, **(controller or {}))
        self._acc = np.zeros(M.ACC_SIZE)
        self._hooks: list[Callable[[Task], None]] = []
        self._fast_args = self._compiled_loop_args() if _loop.AVAILABLE else None
        self.reset(seed)

    def _compiled_loop_args(self) -> tuple:
        c, d = self.controller, self.data
        return (
            self.model._address, d._address, self.robot.tcp_id, c._inertial, c._jac, c._jminv,
            c._p, c._r, c._d0, c._q, c._qd, c._bias, c._ctrl, c._s, c._prm, c._mats,
            c._tau_max, c._tmp, d.cfrc_ext, self.robot._load_bodies, self.timestep, self._acc,
        )

    # ----------------------------------------------------------- to override
    def build_scene(self, spec: mujoco.MjSpec) -> None:
        """Add the task's objects to ``spec`` (the robot and room are there already)."""

    def randomize(self, rng: np.random.Generator) -> None:
        """Randomise the scene in ``data`` after a reset (called before ``mj_forward``)."""

    def success(self) -> bool:
        """Whether the task is solved in the current state."""
        raise NotImplementedError

    # ----------------------------------------------------------- interface
    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s."""
        return float(self.data.time)

    def _place_robot(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.robot.qpos_slice] = self.home
        self.robot.open_gripper_now()
        mujoco.mj_forward(self.model, self.data)

    def reset(self, seed: int | None = None) -> None:
        """Restart the episode: robot at :attr:`home` holding its pose, scene randomised.

        Parameters
        ----------
        seed : int, optional
            Reseed the task's generator; the same seed gives the same episode.
        """
        if seed is not None:
            self.seed = seed
            self.rng = np.random.default_rng(seed)
        self._place_robot()
        self.randomize(self.rng)
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset()
        self._acc[:] = 0.0

    def add_step_hook(self, hook: Callable[[Task], None]) -> None:
        """Call ``hook(task)`` after every physics step (disturbances, recording)."""
        self._hooks.append(hook)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps; the controller computes torques at each one.

        Without step hooks the whole loop runs compiled (see ``tasks/_loop.py``);
        with hooks, or with ``VISTIFF_FAST_LOOP=0``, it runs through the Python
        bindings with identical results.
        """
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        if self._fast_args is not None and not self._hooks:
            _loop.run_steps(int(n), *self._fast_args)
            return
        m, d = self.model, self.data
        update = self.controller.update
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        acc, accumulate = self._acc, M.accumulate
        cfrc, bodies = d.cfrc_ext, self.robot._load_bodies
        err = self.controller._s[kn.ERR:kn.ERR + 3]
        tau, qdot = d.ctrl[self.robot.ctrl_slice], d.qvel[self.robot.dof_slice]
        dt = self.timestep
        hooks = self._hooks
        for _ in range(int(n)):
            step1(m, d)
            update()
            step2(m, d)
            accumulate(cfrc, bodies, err, tau, qdot, dt, acc)
            for hook in hooks:
                hook(self)

    def metrics(self) -> dict[str, float]:
        """Episode metrics since the last reset.

        Returns
        -------
        dict
            ``peak_force`` and ``mean_force`` (N, external force at the F/T
            sensor), ``peak_tracking_error`` and ``mean_tracking_error`` (m,
            TCP position vs. target), ``energy`` (J, ∫Σ|τ q̇| dt), ``sim_time`` (s),
            ``success`` (1.0 or 0.0).
        """
        acc = self._acc
        n = max(acc[M.STEPS], 1.0)
        return {
            "peak_force": float(acc[M.PEAK_F]),
            "mean_force": float(acc[M.SUM_F] / n),
            "peak_tracking_error": float(acc[M.PEAK_E]),
            "mean_tracking_error": float(acc[M.SUM_E] / n),
            "energy": float(acc[M.ENERGY]),
            "sim_time": self.time,
            "success": float(self.success()),
        }
