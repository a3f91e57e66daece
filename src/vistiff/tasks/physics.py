"""The simulation machinery under a task: model, data, controller, loop, disturbances, sensing.

In the spirit of dm_control's ``Physics``/``Task`` split, :class:`Physics` knows how to
advance a compiled scene with the Panda under impedance control, but nothing of what
the task is about: :class:`~vistiff.tasks.Task` builds the scene, randomises it, runs
its logic on the 100 Hz ticks that :meth:`Physics.step` reports, and judges success.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numba import typeof

from vistiff import _mjlib
from vistiff._checks import finite_array, finite_scalar, positive_int
from vistiff.control import CartesianImpedance
from vistiff.errors import InvalidArgumentError, SimulationError
from vistiff.robot import Robot, panda_params
from vistiff.tasks import _loop
from vistiff.tasks.metrics import METER, MeterArgs, accumulate, summary
from vistiff.tasks.mismatch import PlantCoupling, PlantMismatch, SensedRobot

_PEAK = METER.at.peak_force
_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)


@dataclass
class _Ramp:
    """A kinematic disturbance in progress: ``step`` (3,) m per logic tick, ``ticks`` left."""

    mocap: int
    qpos_adr: int
    step: np.ndarray
    ticks: int


@dataclass
class _Push:
    """A force on ``body`` (3,) N, removed at the first logic tick at or after ``until`` s."""

    body: int
    until: float
    force: np.ndarray


class Physics:
    """A compiled scene with the Panda, stepped with its controller at every physics step.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled scene (the Panda and its tool included).
    controller : dict, optional
        Keyword options of :class:`~vistiff.control.CartesianImpedance`.
    object_bodies : tuple of str
        Bodies whose contact force with the robot is reported as ``peak_object_force``.
    logic_every : int
        Physics steps between two logic ticks (disturbance ramps, pushes ending,
        object-force sampling, the task's own logic).
    home : array_like, shape (7,), optional
        Joint angles (rad) to place the arm at before the controller takes over.
    hook_argument : object, optional
        What step hooks are called with (the task); default this object.
    plant : PlantMismatch, optional
        Run ``model`` as a perturbed plant while the controller uses ``nominal``
        (see :mod:`vistiff.tasks.mismatch`); the loop then runs through the Python
        bindings. None (default): the controller drives ``model`` directly.
    nominal : mujoco.MjModel, optional
        The controller's model, with the same joints and actuators as ``model``;
        required with ``plant``.
    """

    def __init__(self, model: mujoco.MjModel, controller: dict[str, Any] | None = None,
                 object_bodies: tuple[str, ...] = (), logic_every: int = 10,
                 home: np.ndarray | None = None, hook_argument: object = None,
                 plant: PlantMismatch | None = None,
                 nominal: mujoco.MjModel | None = None) -> None:
        self._model = model
        self._data = mujoco.MjData(model)
        self._coupling: PlantCoupling | None = None
        self._robot = (Robot(model, self._data) if plant is None
                       else SensedRobot(model, self._data, plant))
        self.logic_every = positive_int("logic_every", logic_every)
        self.place_robot(panda_params.Q_READY if home is None else home)
        if plant is None:
            self._controller = CartesianImpedance(self._robot, **(controller or {}))
        else:
            if nominal is None:
                raise InvalidArgumentError("plant needs the nominal model (nominal=...)")
            self._coupling = PlantCoupling(nominal, self._robot, plant)
            self._controller = CartesianImpedance(self._coupling.robot, **(controller or {}))
            self._coupling.bind(self._controller)
        self._hooks: list[Callable[[Any], None]] = []
        self._hook_argument = self if hook_argument is None else hook_argument
        self._object_geoms = self._geoms(lambda b: model.body(b).name in object_bodies)
        self._robot_geoms = self._geoms(self._robot.owns_body)
        self._ramps: list[_Ramp] = []
        self._pushes: list[_Push] = []
        self._since_logic = 0
        self._peak_object_force = 0.0
        self._peak_taken = 0.0  # the meter's peak force before take_peak_force last cleared it
        self._force6 = np.zeros(6)
        self._acc = np.zeros(METER.size)
        d = self._data
        self._meter = MeterArgs(d.cfrc_ext, self._robot.load_bodies,
                                self._controller.pose_error_view, d.ctrl[self._robot.ctrl_slice],
                                d.qvel[self._robot.dof_slice], self.timestep, self._acc)
        # Compiled entry points for these argument types: skip numba's per-call dispatch.
        self._accumulate = accumulate.compile((typeof(self._meter),))
        self._run_compiled = (
            _loop.bind(_mjlib.address(model), _mjlib.address(d),
                       self._controller.kernel_args, self._meter)
            if _loop.AVAILABLE and self._coupling is None else None)

    def _geoms(self, body_test: Callable[[int], bool]) -> np.ndarray:
        m = self._model
        return np.array([g for g in range(m.ngeom) if body_test(int(m.geom_bodyid[g]))],
                        dtype=int)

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
    def coupling(self) -> PlantCoupling | None:
        """The nominal-model controller coupling of a mismatched plant (None without)."""
        return self._coupling

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self._model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self._data.time)

    # ------------------------------------------------------------ episode
    def place_robot(self, home: np.ndarray) -> None:
        """Reset the data and put the arm at ``home`` (7,) rad with the gripper open."""
        mujoco.mj_resetData(self._model, self._data)
        self._data.qpos[self._robot.qpos_slice] = home
        self._robot.open_gripper_now()
        mujoco.mj_forward(self._model, self._data)

    def restart(self) -> None:
        """Start an episode from the present state: the controller holds the pose, the
        disturbances end, the meter restarts. Call after placing and randomising."""
        mujoco.mj_forward(self._model, self._data)
        if self._coupling is not None:
            self._coupling.sync()
            self._robot.reseed()  # type: ignore[attr-defined]
        self._controller.reset(defaults=True)
        if self._coupling is not None:
            self._coupling.start()
        self._pushes.clear()
        self._ramps.clear()
        self._since_logic = 0
        self.reset_meter()

    def reset_meter(self) -> None:
        """Restart the per-step meter and the peak object force."""
        self._acc[:] = 0.0
        self._peak_object_force = 0.0
        self._peak_taken = 0.0

    def meter(self) -> dict[str, float]:
        """The metered quantities since :meth:`reset_meter` (see :func:`metrics.summary`),
        with ``peak_object_force`` (N, sampled at the logic rate)."""
        if self._peak_taken > self._acc[_PEAK]:
            acc = self._acc.copy()
            acc[_PEAK] = self._peak_taken
            return summary(acc, self.timestep, self._peak_object_force)
        return summary(self._acc, self.timestep, self._peak_object_force)

    def take_peak_force(self) -> float:
        """The peak external force at the F/T sensor (N) over the physics steps since the
        previous call (or :meth:`reset_meter`), at every step: what a sampler at the logic
        rate cannot see between its samples. :meth:`meter`'s peak is unaffected."""
        peak = float(self._acc[_PEAK])
        self._peak_taken = max(self._peak_taken, peak)
        # The compiled loop keeps a running maximum; clearing it makes it a window maximum.
        self._acc[_PEAK] = 0.0
        return peak

    # ------------------------------------------------------------ stepping
    def add_step_hook(self, hook: Callable[[Any], None]) -> None:
        """Call ``hook(hook_argument)`` after every physics step (see ``Task.add_step_hook``)."""
        self._hooks.append(hook)

    def remove_step_hook(self, hook: Callable[[Any], None]) -> None:
        """Remove a hook added with :meth:`add_step_hook`."""
        try:
            self._hooks.remove(hook)
        except ValueError:
            raise InvalidArgumentError(f"hook {hook!r} is not installed") from None

    def step(self, n: int, on_logic: Callable[[], None] | None = None) -> None:
        """Advance ``n`` physics steps; call ``on_logic()`` at every logic tick.

        Between logic ticks, without step hooks, the loop runs compiled (see
        ``tasks/_loop.py``); with hooks, or with ``VISTIFF_FAST_LOOP=0``, it runs through
        the Python bindings with identical results.

        Raises
        ------
        SimulationError
            When MuJoCo flags NaN/inf or diverging accelerations (it then resets the state).
        """
        remaining = positive_int("n", n, zero=True)
        warnings = self._data.warning
        before = sum(int(warnings[w].number) for w in _FATAL_WARNINGS)
        while remaining > 0:
            chunk = min(remaining, self.logic_every - self._since_logic)
            if self._run_compiled is not None and not self._hooks:
                self._run_compiled(chunk)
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
                self._logic_tick()
                if on_logic is not None:
                    on_logic()

    def _python_steps(self, n: int) -> None:
        m, d = self._model, self._data
        tick = self._controller.tick if self._coupling is None else self._coupling.tick
        meter, accumulate_step = self._meter, self._accumulate
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        hooks, argument = self._hooks, self._hook_argument
        for _ in range(n):
            step1(m, d)
            tick()
            step2(m, d)
            accumulate_step(meter)
            for hook in hooks:
                hook(argument)

    def _logic_tick(self) -> None:
        now = self.time
        for ramp in list(self._ramps):
            self._shift(ramp.mocap, ramp.qpos_adr, ramp.step)
            ramp.ticks -= 1
            if ramp.ticks <= 0:
                self._ramps.remove(ramp)
        for push in list(self._pushes):
            if now >= push.until - 1e-12:
                self._data.xfrc_applied[push.body, :3] -= push.force
                self._pushes.remove(push)
        if self._object_geoms.size:
            self._peak_object_force = max(self._peak_object_force, self.object_contact_force())

    # ------------------------------------------------------------ sensing
    def object_contact_force(self) -> float:
        """Sum of the contact force magnitudes between the robot and the object bodies, N.

        Magnitudes, not vectors: a grasp squeezing from both sides reads twice
        its grip force, not zero.
        """
        d, total = self._data, 0.0
        objects, robot = self._object_geoms, self._robot_geoms
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            if (g1 in objects and g2 in robot) or (g2 in objects and g1 in robot):
                mujoco.mj_contactForce(self._model, d, i, self._force6)
                total += float(np.linalg.norm(self._force6[:3]))
        return total

    # ------------------------------------------------------------ disturbances
    def perturb(self, body: str, displacement: np.ndarray | None = None,
                force: np.ndarray | None = None, duration: float = 0.1) -> None:
        """Disturb a named body mid-episode (see :meth:`vistiff.tasks.Task.perturb`)."""
        bid = self._body_id(body)
        if displacement is None and force is None:
            raise ValueError("perturb needs a displacement or a force")
        shift = None if displacement is None else finite_array(
            "displacement", displacement, ((3,),))
        push = None if force is None else finite_array("force", force, ((3,),))
        duration = finite_scalar("duration", duration, 0.0, np.inf,
                                 low_open=push is not None)
        if push is not None and (self._model.body_weldid[bid] == 0
                                 or self._model.body_mocapid[bid] >= 0):
            raise InvalidArgumentError(
                f"force needs a body with joints; {body!r} is fixed to the world or a mocap "
                "body (use displacement)")
        if shift is not None:
            self._start_ramp(body, bid, shift, duration)
        if push is not None:
            self._data.xfrc_applied[bid, :3] += push
            self._pushes.append(_Push(bid, self.time + duration, push))

    def _body_id(self, body: str) -> int:
        names = [self._model.body(i).name for i in range(1, self._model.nbody)]
        if body not in names:
            raise InvalidArgumentError(f"body must be one of {names}, got {body!r}")
        return int(self._model.body(body).id)

    def _start_ramp(self, body: str, bid: int, shift: np.ndarray, duration: float) -> None:
        m = self._model
        mocap = int(m.body_mocapid[bid])
        jnt = int(m.body_jntadr[bid])
        if mocap >= 0:
            adr = -1
        elif jnt >= 0 and m.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE:
            adr = int(m.jnt_qposadr[jnt])
        else:
            raise ValueError(f"displacement needs a mocap or free body; {body!r} is neither")
        ticks = round(duration / (self.logic_every * self.timestep))
        if ticks <= 0:
            self._shift(mocap, adr, shift)
        else:
            self._ramps.append(_Ramp(mocap, adr, shift / ticks, ticks))

    def _shift(self, mocap: int, qadr: int, delta: np.ndarray) -> None:
        if mocap >= 0:
            self._data.mocap_pos[mocap] += delta
        else:
            self._data.qpos[qadr:qadr + 3] += delta
        mujoco.mj_forward(self._model, self._data)
