"""The :class:`Task`: what a scene around the Panda is for, on top of its :class:`Physics`."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, ClassVar

import mujoco
import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.command import Command
from vistiff.control import CartesianImpedance
from vistiff.errors import InvalidArgumentError
from vistiff.robot import Robot, add_panda, configure_options, panda_params
from vistiff.tasks.mismatch import PlantMismatch, perturb_model
from vistiff.tasks.physics import Physics
from vistiff.tasks.scene import add_room


def _check_seed(seed: object) -> int | None:
    return None if seed is None else positive_int("seed", seed, zero=True)


def _plant_model(spec: mujoco.MjSpec, plant: PlantMismatch) -> mujoco.MjModel:
    model = spec.compile()
    perturb_model(model, plant)
    return model


class Task:
    """A scene with a Panda under Cartesian impedance control: what it is and when it is solved.

    Subclasses set :attr:`tool`, add their objects in :meth:`build_scene`,
    randomise in :meth:`randomize`, run their logic in :meth:`on_logic_tick` and
    judge in :meth:`success`. The simulation itself (model, data, controller,
    compiled loop, disturbances, contact sensing) is :attr:`physics`.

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
    plant : PlantMismatch, optional
        Step a perturbed plant (heavier links, payload, friction, latency, F/T
        noise and bias) while the controller keeps the nominal model; see
        :mod:`vistiff.tasks.mismatch`. :attr:`model`/:attr:`data` are then the
        plant's, :attr:`spec` stays nominal.
    """

    name: ClassVar[str] = "task"
    #: One line for ``vistiff tasks``.
    description: ClassVar[str] = ""
    tool: ClassVar[str] = "gripper"
    #: Joint angles the arm starts from (rad).
    home: ClassVar[np.ndarray] = panda_params.Q_READY
    #: Translational stiffness range (N/m) that learners map their actions into.
    stiffness_range: ClassVar[tuple[float, float]] = (0.0, 2000.0)
    #: Episode length, s.
    horizon: ClassVar[float] = 10.0
    #: Physics steps between two calls of :meth:`on_logic_tick` (task logic at 100 Hz).
    logic_every: ClassVar[int] = 10
    #: Bodies whose contact force with the robot is reported as ``peak_object_force``.
    object_bodies: ClassVar[tuple[str, ...]] = ()
    def __init__(self, seed: int | None = None, timestep: float = 0.001,
                 controller: dict[str, Any] | None = None, tool: str | None = None,
                 plant: PlantMismatch | None = None) -> None:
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
        if plant is None:
            self._physics = Physics(spec.compile(), controller,
                                    object_bodies=self.object_bodies,
                                    logic_every=self.logic_every, home=self.home,
                                    hook_argument=self)
        else:
            if not isinstance(plant, PlantMismatch):
                raise InvalidArgumentError(
                    f"plant must be a PlantMismatch or None, got {type(plant).__name__}")
            self._physics = Physics(_plant_model(spec, plant), controller,
                                    object_bodies=self.object_bodies,
                                    logic_every=self.logic_every, home=self.home,
                                    hook_argument=self, plant=plant, nominal=spec.compile())
        #: The plant mismatch this task runs with (None: plant = model).
        self.plant = plant
        #: Incremented by every reset: policies use it to notice a new episode.
        self.episode = 0
        self._time_to_success = float("nan")
        self.on_compiled()
        self.reset(seed)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # Task logic was once called ``update``; keep such subclasses working.
        if "update" in cls.__dict__ and "on_logic_tick" not in cls.__dict__:
            warnings.warn(f"{cls.__name__}.update is the former name of on_logic_tick; "
                          "rename it", DeprecationWarning, stacklevel=2)
            cls.on_logic_tick = cls.__dict__["update"]

    # ----------------------------------------------------------- to override
    def build_scene(self, spec: mujoco.MjSpec) -> None:
        """Add the task's objects to ``spec`` (the robot and room are there already)."""

    def on_compiled(self) -> None:
        """Called once the model and data exist, before the first reset (cache ids, views)."""

    def randomize(self, rng: np.random.Generator) -> None:
        """Randomise the scene in ``data`` after a reset (called before ``mj_forward``)."""

    def on_logic_tick(self) -> None:
        """Task logic, every :attr:`logic_every` physics steps (latches, markers, threads)."""

    def expert(self) -> Callable[[Task], Command]:
        """A scripted policy mapping the task state to a :class:`~vistiff.Command`."""
        raise NotImplementedError(f"task {self.name!r} has no scripted expert")

    def task_metrics(self) -> dict[str, float]:
        """Task-specific metrics added to :meth:`metrics`."""
        return {}

    #: Objects a tracker must deliver for :meth:`object_state_from`: name → body.
    tracked: dict[str, str] = {}

    def object_state(self) -> np.ndarray:
        """Task state a policy observes besides the robot, shape (n,) (n ≥ 1)."""
        return np.zeros(1)

    def object_state_from(self, poses: dict) -> np.ndarray:
        """:meth:`object_state` from tracked poses (name → ``ObjectPose`` of
        :mod:`vistiff.backends.objects`, the names of :attr:`tracked`) instead of the
        simulation's own state: what a policy observes on a robot."""
        raise NotImplementedError(f"{self.name} has no object state from tracked poses yet "
                                  "(lift, push and door have)")

    def place_tracked(self, poses: dict, velocities: dict | None = None) -> None:
        """Put the :attr:`tracked` objects where ``poses`` (name → ``ObjectPose``) say,
        moving at ``velocities`` (name → (3,) m/s; default at rest): how a mirror of a
        robot's scene (:mod:`vistiff.backends.mirror`) follows a tracker. Free bodies set
        their free joint; tasks whose objects hang on other joints override this. Call
        ``mj_forward`` afterwards."""
        m, d = self.model, self.data
        for name, body in self.tracked.items():
            b = m.body(body).id
            j = int(m.body_jntadr[b])
            if m.body_jntnum[b] != 1 or int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_FREE):
                raise NotImplementedError(f"{self.name}: {body!r} is not a free body; the task "
                                          "must place its tracked objects itself")
            q, v = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            d.qpos[q:q + 3] = poses[name].position
            d.qpos[q + 3:q + 7] = poses[name].quaternion
            d.qvel[v:v + 6] = 0.0
            if velocities is not None and name in velocities:
                d.qvel[v:v + 3] = velocities[name]

    def progress(self) -> float:
        """Progress towards success in [0, 1], for shaped rewards."""
        return float(self.success())

    def success(self) -> bool:
        """Whether the task is solved in the current state."""
        raise NotImplementedError

    # ----------------------------------------------------------- interface
    @property
    def physics(self) -> Physics:
        """The simulation: model, data, robot, controller, loop, disturbances, sensing."""
        return self._physics

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model."""
        return self._physics.model

    @property
    def data(self) -> mujoco.MjData:
        """The simulation state."""
        return self._physics.data

    @property
    def robot(self) -> Robot:
        """The Panda in this scene."""
        return self._physics.robot

    @property
    def controller(self) -> CartesianImpedance:
        """The Cartesian impedance controller driving :attr:`robot` at every physics step."""
        return self._physics.controller

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return self._physics.timestep

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s."""
        return self._physics.time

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
        self._physics.place_robot(self.home)
        self.randomize(self.rng)
        self._physics.restart()
        self._time_to_success = float("nan")

    def reset_metrics(self) -> None:
        """Restart the metric accumulators (e.g. to measure the window after a disturbance)."""
        self._physics.reset_meter()
        self._time_to_success = float("nan")

    def add_step_hook(self, hook: Callable[[Task], None]) -> None:
        """Call ``hook(task)`` after every physics step (disturbances, recording).

        Hooks persist across resets until :meth:`remove_step_hook`; while any is
        installed the loop runs through the Python bindings (slower).
        """
        self._physics.add_step_hook(hook)

    def remove_step_hook(self, hook: Callable[[Task], None]) -> None:
        """Remove a hook added with :meth:`add_step_hook`."""
        self._physics.remove_step_hook(hook)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps; the controller computes torques at each one.

        Task logic (:meth:`on_logic_tick`, timed pushes, success time, object force)
        runs every :attr:`logic_every` steps. Between logic ticks, without step
        hooks, the loop runs compiled (see ``tasks/_loop.py``); with hooks, or
        with ``VISTIFF_FAST_LOOP=0``, it runs through the Python bindings with
        identical results.
        """
        self._physics.step(n, self._logic_tick)

    def _logic_tick(self) -> None:
        self.on_logic_tick()
        if np.isnan(self._time_to_success) and self.success():
            self._time_to_success = self.time

    def object_contact_force(self) -> float:
        """Sum of the contact force magnitudes between the robot and :attr:`object_bodies`, N.

        Magnitudes, not vectors: a grasp squeezing from both sides reads twice
        its grip force, not zero.
        """
        return self._physics.object_contact_force()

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
        self._physics.perturb(body, displacement, force, duration)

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
        return {
            **self._physics.meter(),
            "sim_time": self.time,
            "time_to_success": self._time_to_success,
            "success": float(self.success()),
            **self.task_metrics(),
        }
