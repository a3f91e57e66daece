"""The :class:`Task`: a MuJoCo scene around the Panda, its controller and its metrics."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import mujoco
import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.command import Command
from vistiff.control import CartesianImpedance
from vistiff.control import _kernel as kn
from vistiff.errors import InvalidArgumentError, SimulationError
from vistiff.robot import Robot, add_panda, configure_options
from vistiff.robot import panda_params as P
from vistiff.tasks import _loop
from vistiff.tasks import metrics as M
from vistiff.tasks.scene import add_room

_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)


def _check_seed(seed: object) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidArgumentError(f"seed must be a non-negative integer or None, got {seed!r}")
    return int(seed)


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
    #: One line for ``vistiff tasks``.
    description: ClassVar[str] = ""
    tool: ClassVar[str] = "gripper"
    #: Joint angles the arm starts from (rad).
    home: ClassVar[np.ndarray] = P.Q_READY
    #: Translational stiffness range (N/m) that learners map their actions into.
    stiffness_range: ClassVar[tuple[float, float]] = (0.0, 2000.0)
    #: Episode length, s.
    horizon: ClassVar[float] = 10.0
    #: Physics steps between two calls of :meth:`update` (task logic at 100 Hz).
    logic_every: ClassVar[int] = 10
    #: Bodies whose contact force with the robot is reported as ``peak_object_force``.
    object_bodies: ClassVar[tuple[str, ...]] = ()
    #: Box (low (3,), high (3,)) in m, world frame, that primitive position parameters
    #: map into; ``None`` for tasks without impedance primitives.
    primitive_workspace: ClassVar[tuple[tuple[float, float, float],
                                        tuple[float, float, float]] | None] = None
    #: Per-axis tolerance τ (m) of the position affordance around the keypoints.
    affordance_threshold: ClassVar[float] = 0.02

    def __init__(self, seed: int | None = None, timestep: float = 0.001,
                 controller: dict[str, Any] | None = None, tool: str | None = None) -> None:
        timestep = finite_scalar("timestep", timestep, 0.0, 0.01, low_open=True)
        self.rng = np.random.default_rng(_check_seed(seed))
        self.seed = seed
        spec = mujoco.MjSpec()
        spec.modelname = self.name
        configure_options(spec, timestep)
        add_panda(spec, tool or self.tool)
        add_room(spec)
        self.build_scene(spec)
        self.spec = spec
        self._model: mujoco.MjModel = spec.compile()
        self._data: mujoco.MjData = mujoco.MjData(self._model)
        self._robot = Robot(self._model, self._data)
        self._place_robot()
        self._controller = CartesianImpedance(self._robot, **(controller or {}))
        self._acc = np.zeros(M.ACC_SIZE)
        self._hooks: list[Callable[[Task], None]] = []
        self._object_geoms = np.array(
            [g for g in range(self.model.ngeom)
             if self.model.body(int(self.model.geom_bodyid[g])).name in self.object_bodies],
            dtype=int,
        )
        self._robot_geoms = np.array(
            [g for g in range(self.model.ngeom) if self.robot.owns_body(
                int(self.model.geom_bodyid[g]))], dtype=int,
        )
        self._pushes: list[tuple[int, float, np.ndarray]] = []  # (body, release time, force)
        #: Incremented by every reset: policies use it to notice a new episode.
        self.episode = 0
        self._moves: list[list] = []  # [mocap id, qpos address or -1, step (3,), ticks left]
        self._since_logic = 0
        self._peak_object_force = 0.0
        self._time_to_success = float("nan")
        self._force6 = np.zeros(6)
        self._fast_args = self._compiled_loop_args() if _loop.AVAILABLE else None
        self.on_compiled()
        self.reset(seed)

    def _compiled_loop_args(self) -> tuple:
        c, d = self.controller, self.data
        return (self.model._address, d._address, self.robot.tcp_id, c._inertial,
                *c._tick_args, d.cfrc_ext, self.robot._load_bodies, self.timestep, self._acc)

    # ----------------------------------------------------------- to override
    def build_scene(self, spec: mujoco.MjSpec) -> None:
        """Add the task's objects to ``spec`` (the robot and room are there already)."""

    def on_compiled(self) -> None:
        """Called once the model and data exist, before the first reset (cache ids, views)."""

    def randomize(self, rng: np.random.Generator) -> None:
        """Randomise the scene in ``data`` after a reset (called before ``mj_forward``)."""

    def update(self) -> None:
        """Task logic, every :attr:`logic_every` physics steps (latches, markers, threads)."""

    def expert(self) -> Callable[[Task], Command]:
        """A scripted policy mapping the task state to a :class:`~vistiff.Command`."""
        raise NotImplementedError(f"task {self.name!r} has no scripted expert")

    def task_metrics(self) -> dict[str, float]:
        """Task-specific metrics added to :meth:`metrics`."""
        return {}

    def object_state(self) -> np.ndarray:
        """Task state a policy observes besides the robot, shape (n,) (n ≥ 1)."""
        return np.zeros(1)

    def keypoints(self) -> dict[str, np.ndarray]:
        """Keypoints (K, 3) in m per primitive name, for the position affordance.

        A primitive without an entry is afforded nowhere (position affordance 0); atomic,
        open and close need no keypoints (always 1).
        """
        return {}

    def progress(self) -> float:
        """Progress towards success in [0, 1], for shaped rewards."""
        return float(self.success())

    def success(self) -> bool:
        """Whether the task is solved in the current state."""
        raise NotImplementedError

    # ----------------------------------------------------------- interface
    # Read-only: the compiled loop holds views into these objects.
    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The simulation state."""
        return self._data

    @property
    def robot(self) -> Robot:
        """The Panda in this scene."""
        return self._robot

    @property
    def controller(self) -> CartesianImpedance:
        """The Cartesian impedance controller driving :attr:`robot` at every physics step."""
        return self._controller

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
            self.rng = np.random.default_rng(_check_seed(seed))
            self.seed = seed
        self.episode += 1
        self._place_robot()
        self.randomize(self.rng)
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset(defaults=True)
        self._pushes.clear()
        self._moves.clear()
        self._since_logic = 0
        self.reset_metrics()

    def reset_metrics(self) -> None:
        """Restart the metric accumulators (e.g. to measure the window after a disturbance)."""
        self._acc[:] = 0.0
        self._peak_object_force = 0.0
        self._time_to_success = float("nan")

    def add_step_hook(self, hook: Callable[[Task], None]) -> None:
        """Call ``hook(task)`` after every physics step (disturbances, recording).

        Hooks persist across resets until :meth:`remove_step_hook`; while any is
        installed the loop runs through the Python bindings (slower).
        """
        self._hooks.append(hook)

    def remove_step_hook(self, hook: Callable[[Task], None]) -> None:
        """Remove a hook added with :meth:`add_step_hook`."""
        try:
            self._hooks.remove(hook)
        except ValueError:
            raise InvalidArgumentError(f"hook {hook!r} is not installed") from None

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps; the controller computes torques at each one.

        Task logic (:meth:`update`, timed pushes, success time, object force)
        runs every :attr:`logic_every` steps. Between logic ticks, without step
        hooks, the loop runs compiled (see ``tasks/_loop.py``); with hooks, or
        with ``VISTIFF_FAST_LOOP=0``, it runs through the Python bindings with
        identical results.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InvalidArgumentError(f"n must be a non-negative integer, got {n!r}")
        remaining = int(n)
        warnings = self.data.warning
        before = sum(int(warnings[w].number) for w in _FATAL_WARNINGS)
        while remaining > 0:
            chunk = min(remaining, self.logic_every - self._since_logic)
            if self._fast_args is not None and not self._hooks:
                _loop.run_steps(chunk, *self._fast_args)
            else:
                self._python_steps(chunk)
            if sum(int(warnings[w].number) for w in _FATAL_WARNINGS) != before:
                raise SimulationError(
                    f"the simulation became invalid at t = {self.time:.3f} s (NaN/inf or "
                    "diverging accelerations; MuJoCo reset the state). Check applied forces "
                    "and stiffness; call reset() to continue."
                )
            remaining -= chunk
            self._since_logic += chunk
            if self._since_logic >= self.logic_every:
                self._since_logic = 0
                self._logic()

    def _python_steps(self, n: int) -> None:
        m, d = self.model, self.data
        update = self.controller.update
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        acc, accumulate = self._acc, M.accumulate
        cfrc, bodies = d.cfrc_ext, self.robot._load_bodies
        err = self.controller._s[kn.ERR:kn.ERR + 3]
        tau, qdot = d.ctrl[self.robot.ctrl_slice], d.qvel[self.robot.dof_slice]
        dt = self.timestep
        hooks = self._hooks
        for _ in range(n):
            step1(m, d)
            update()
            step2(m, d)
            accumulate(cfrc, bodies, err, tau, qdot, dt, acc)
            for hook in hooks:
                hook(self)

    def _logic(self) -> None:
        now = self.time
        for move in list(self._moves):
            self._shift(move[0], move[1], move[2])
            move[3] -= 1
            if move[3] <= 0:
                self._moves.remove(move)
        for push in list(self._pushes):
            body, until, force = push
            if now >= until - 1e-12:
                self.data.xfrc_applied[body, :3] -= force
                self._pushes.remove(push)
        if self._object_geoms.size:
            self._peak_object_force = max(self._peak_object_force, self.object_contact_force())
        self.update()
        if np.isnan(self._time_to_success) and self.success():
            self._time_to_success = now

    def object_contact_force(self) -> float:
        """Sum of the contact force magnitudes between the robot and :attr:`object_bodies`, N.

        Magnitudes, not vectors: a grasp squeezing from both sides reads twice
        its grip force, not zero.
        """
        d, total = self.data, 0.0
        objects, robot = self._object_geoms, self._robot_geoms
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            if (g1 in objects and g2 in robot) or (g2 in objects and g1 in robot):
                mujoco.mj_contactForce(self.model, d, i, self._force6)
                total += float(np.linalg.norm(self._force6[:3]))
        return total

    # ----------------------------------------------------------- perturbations
    def perturb(self, body: str, displacement: np.ndarray | None = None,
                force: np.ndarray | None = None, duration: float = 0.1) -> None:
        """Disturb a named body mid-episode.

        Parameters
        ----------
        body : str
            A body of the scene (see ``model.body(name)``).
        displacement : array_like, shape (3,), optional
            Shift (m, world frame) of a mocap body or of a free body's free
            joint, applied as a linear ramp over ``duration`` (at the logic rate,
            100 Hz), or at once if ``duration`` is 0: a kinematic disturbance.
        force : array_like, shape (3,), optional
            Push (N, world frame) at the body's centre of mass for ``duration`` s,
            added to any other push on the body. Pushes end at a logic tick, so
            durations are rounded up to multiples of 10 ms.
        duration : float
            Length of the ramp or of the push, s (≥ 0; > 0 for a push).
        """
        names = [self.model.body(i).name for i in range(1, self.model.nbody)]
        if body not in names:
            raise InvalidArgumentError(f"body must be one of {names}, got {body!r}")
        bid = self.model.body(body).id
        if displacement is None and force is None:
            raise ValueError("perturb needs a displacement or a force")
        shift = None if displacement is None else finite_array(
            "displacement", displacement, ((3,),))
        push = None if force is None else finite_array("force", force, ((3,),))
        duration = finite_scalar("duration", duration, 0.0, np.inf,
                                 low_open=push is not None)
        if push is not None and (self.model.body_weldid[bid] == 0
                                 or self.model.body_mocapid[bid] >= 0):
            raise InvalidArgumentError(
                f"force needs a body with joints; {body!r} is fixed to the world or a mocap "
                "body (use displacement)")
        if shift is not None:
            mocap = int(self.model.body_mocapid[bid])
            jnt = int(self.model.body_jntadr[bid])
            if mocap >= 0:
                adr = -1
            elif jnt >= 0 and self.model.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE:
                adr = int(self.model.jnt_qposadr[jnt])
            else:
                raise ValueError(f"displacement needs a mocap or free body; {body!r} is neither")
            ticks = round(duration / (self.logic_every * self.timestep))
            if ticks <= 0:
                self._shift(mocap, adr, shift)
            else:
                self._moves.append([mocap, adr, shift / ticks, ticks])
        if push is not None:
            self.data.xfrc_applied[bid, :3] += push
            self._pushes.append((bid, self.time + duration, push))

    def _shift(self, mocap: int, qadr: int, delta: np.ndarray) -> None:
        if mocap >= 0:
            self.data.mocap_pos[mocap] += delta
        else:
            self.data.qpos[qadr:qadr + 3] += delta
        mujoco.mj_forward(self.model, self.data)

    def metrics(self) -> dict[str, float]:
        """Episode metrics since the last reset.

        Returns
        -------
        dict
            ``peak_force``, ``mean_force`` (N) and ``impulse`` (N s) of the
            external force at the F/T sensor; ``peak_object_force`` (N, robot
            contact on :attr:`object_bodies`, sampled at the logic rate);
            ``peak_tracking_error`` and ``mean_tracking_error`` (m, TCP position
            vs. target); ``controller_energy`` (J, ∫Σ|τ q̇| dt); ``sim_time`` (s);
            ``time_to_success`` (s, NaN if not yet); ``success`` (1.0 or 0.0);
            plus :meth:`task_metrics`.
        """
        acc = self._acc
        n = max(acc[M.STEPS], 1.0)
        return {
            "peak_force": float(acc[M.PEAK_F]),
            "mean_force": float(acc[M.SUM_F] / n),
            "impulse": float(acc[M.SUM_F] * self.timestep),
            "peak_object_force": self._peak_object_force,
            "peak_tracking_error": float(acc[M.PEAK_E]),
            "mean_tracking_error": float(acc[M.SUM_E] / n),
            "controller_energy": float(acc[M.ENERGY]),
            "sim_time": self.time,
            "time_to_success": self._time_to_success,
            "success": float(self.success()),
            **self.task_metrics(),
        }
