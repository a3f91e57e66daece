"""The plant is not the model: run the simulated Panda with perturbed parameters.

A :class:`PlantMismatch` describes how the simulated robot (the *plant*) differs
from the model the controller was designed with: heavier links, an unmodelled
payload, joint friction, command latency and an imperfect force/torque sensor.
:class:`~vistiff.tasks.Task` (``vistiff.make(name, plant=...)``) then steps the
perturbed plant while :class:`~vistiff.control.CartesianImpedance` keeps computing
its Jacobian, mass matrix and gravity/Coriolis compensation from the nominal model:
:class:`PlantCoupling` copies the plant's joint state into a nominal ``MjData``
before every controller tick and writes the resulting torques, optionally delayed,
into the plant's ``data.ctrl``. This runs through the Python bindings, not the
compiled loop (about 2-3x slower per physics step).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from vistiff.errors import InvalidArgumentError
from vistiff.robot import Robot
from vistiff.robot.panda import JOINTS

if TYPE_CHECKING:
    from vistiff.control import CartesianImpedance

#: Body that carries the unmodelled payload (the F/T sensor's body at the flange).
FLANGE_BODY = "ft_sensor"
#: Payload position in the flange frame (m): 5 cm out along the tool axis.
PAYLOAD_POS = (0.0, 0.0, 0.05)
_PAYLOAD_RADIUS = 0.03  # m, a solid sphere's inertia for the payload


def _nonneg(name: str, value: object, high: float = np.inf) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0.0 or v > high:
        raise InvalidArgumentError(f"{name} must be finite and in [0, {high}], got {value!r}")
    return v


def _vector(name: str, value: object, n: int) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"{name} must be a number or a sequence of {n} numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, got {value!r}")
    return arr


@dataclass(frozen=True)
class PlantMismatch:
    """How the simulated plant differs from the controller's nominal model.

    Parameters
    ----------
    mass_scale : float or sequence of 7 floats
        Factor (> 0) on the mass and inertia of links 1..7 (1.1 = 10 % heavier).
    payload_kg : float
        Unmodelled mass (kg, ≥ 0) at the flange, :data:`PAYLOAD_POS` out along the
        tool axis, merged into the F/T sensor's body: it loads the joints and the raw
        sensor (:meth:`Robot.ft_raw`), not the load-compensated :meth:`Robot.wrench`.
    joint_friction_nm : float
        Dry friction (Nm, ≥ 0) added to each arm joint (MuJoCo ``frictionloss``).
    ft_noise_n : float
        Standard deviation (N, ≥ 0) of white noise on each force axis of
        :meth:`Robot.wrench` (and what backends report); torques get
        ``ft_noise_n × 0.05 m`` Nm.
    ft_bias_n : float or sequence of 3 floats
        Constant offset (N) added to the reported force, world frame.
    latency_steps : int
        Command latency in physics steps (0, 1 or 2; 1 ms each at 1 kHz): the plant
        applies the torque the controller computed this many steps earlier.
    seed : int
        Seed of the F/T noise generator (reseeded at every episode start).
    """

    mass_scale: float | tuple[float, ...] = 1.0
    payload_kg: float = 0.0
    joint_friction_nm: float = 0.0
    ft_noise_n: float = 0.0
    ft_bias_n: float | tuple[float, float, float] = 0.0
    latency_steps: int = 0
    seed: int = 0
    _scale: np.ndarray = field(init=False, repr=False, compare=False)
    _bias: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        scale = _vector("mass_scale", self.mass_scale, 7)
        if np.any(scale <= 0.0):
            raise InvalidArgumentError(f"mass_scale must be positive, got {self.mass_scale!r}")
        _nonneg("payload_kg", self.payload_kg, 50.0)
        _nonneg("joint_friction_nm", self.joint_friction_nm, 100.0)
        _nonneg("ft_noise_n", self.ft_noise_n)
        bias = _vector("ft_bias_n", self.ft_bias_n, 3)
        k = self.latency_steps
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k <= 2:
            raise InvalidArgumentError(f"latency_steps must be 0, 1 or 2, got {k!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise InvalidArgumentError(f"seed must be a non-negative int, got {self.seed!r}")
        object.__setattr__(self, "_scale", scale)
        object.__setattr__(self, "_bias", bias)

    @property
    def link_scale(self) -> np.ndarray:
        """Mass/inertia factor per link 1..7, shape (7,)."""
        return self._scale.copy()

    @property
    def force_bias(self) -> np.ndarray:
        """F/T force bias, shape (3,), N."""
        return self._bias.copy()

    @property
    def changes_model(self) -> bool:
        """Whether the plant's compiled model differs from the nominal one."""
        return bool(np.any(self._scale != 1.0) or self.payload_kg > 0
                    or self.joint_friction_nm > 0)


#: The default mismatch set: what a sim-learned skill should survive on hardware.
#: Links 10 % heavier, 0.5 kg unmodelled payload, 0.3 Nm joint friction, 1 ms command
#: latency, 0.5 N F/T noise and a 1 N F/T bias on every force axis.
DEFAULT = PlantMismatch(mass_scale=1.1, payload_kg=0.5, joint_friction_nm=0.3,
                        ft_noise_n=0.5, ft_bias_n=1.0, latency_steps=1)


def perturb_model(model: mujoco.MjModel, plant: PlantMismatch) -> None:
    """Apply ``plant``'s changes to a compiled ``model`` of the nominal scene, in place.

    Links 1..7 get their mass and (principal) inertia scaled; the payload, a solid
    sphere of ``payload_kg`` and radius 3 cm at :data:`PAYLOAD_POS`, is merged into
    :data:`FLANGE_BODY`'s inertia (new centre of mass, parallel-axis theorem); the arm
    joints' ``frictionloss`` grows by ``joint_friction_nm``. Derived constants are
    recomputed with ``mj_setConst``. (Body ids stay those of the nominal model.)

    Parameters
    ----------
    model : mujoco.MjModel
        A compiled copy of the nominal scene; modified.
    plant : PlantMismatch
        The mismatch.
    """
    for i, factor in enumerate(plant.link_scale):
        b = model.body(f"link{i + 1}").id
        model.body_mass[b] *= factor
        model.body_inertia[b] *= factor
    if plant.payload_kg > 0:
        _merge_payload(model, model.body(FLANGE_BODY).id, plant.payload_kg)
    for name in JOINTS:
        model.dof_frictionloss[model.jnt_dofadr[model.joint(name).id]] += \
            plant.joint_friction_nm
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)


def _merge_payload(model: mujoco.MjModel, body: int, mass: float) -> None:
    """Add a sphere of ``mass`` kg at :data:`PAYLOAD_POS` to ``body``'s inertia."""
    m0, c0 = float(model.body_mass[body]), model.body_ipos[body].copy()
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[body])
    rot = rot.reshape(3, 3)
    i0 = rot @ np.diag(model.body_inertia[body]) @ rot.T  # about c0, body frame
    cp = np.asarray(PAYLOAD_POS)
    ip = np.eye(3) * 0.4 * mass * _PAYLOAD_RADIUS ** 2
    total = m0 + mass
    com = (m0 * c0 + mass * cp) / total

    def shifted(inertia: np.ndarray, m: float, c: np.ndarray) -> np.ndarray:
        r = c - com
        return inertia + m * (r @ r * np.eye(3) - np.outer(r, r))

    full = shifted(i0, m0, c0) + shifted(ip, mass, cp)
    values, vectors = np.linalg.eigh(full)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] *= -1.0
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, vectors.reshape(-1))
    model.body_mass[body] = total
    model.body_ipos[body] = com
    model.body_iquat[body] = quat
    model.body_inertia[body] = values


class SensedRobot(Robot):
    """The plant's :class:`Robot` whose :meth:`wrench` carries the F/T bias and noise."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData,
                 plant: PlantMismatch) -> None:
        super().__init__(model, data)
        self._plant = plant
        self._bias = plant.force_bias
        self.reseed()

    def reseed(self) -> None:
        """Restart the noise generator from ``plant.seed`` (same episode, same noise)."""
        self._rng = np.random.default_rng(self._plant.seed)

    def wrench(self) -> np.ndarray:
        """External wrench (6,) at the F/T sensor (N, Nm) as the imperfect sensor reads it."""
        out = super().wrench()
        out[:3] += self._bias
        sigma = self._plant.ft_noise_n
        if sigma > 0:
            out[:3] += self._rng.normal(0.0, sigma, 3)
            out[3:] += self._rng.normal(0.0, 0.05 * sigma, 3)
        return out


class _NominalRobot(Robot):
    """The controller's view of the Panda: the nominal model; gripper commands go to the plant."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, plant_robot: Robot) -> None:
        super().__init__(model, data)
        self._plant_robot = plant_robot

    def set_gripper(self, width: float | str) -> None:
        """Command the plant's gripper (see :meth:`Robot.set_gripper`)."""
        self._plant_robot.set_gripper(width)


class PlantCoupling:
    """Runs the controller on the nominal model and applies its torques to the plant.

    Parameters
    ----------
    nominal : mujoco.MjModel
        The controller's model (contacts and constraints are disabled in it: it only
        serves kinematics and rigid-body dynamics).
    plant_robot : Robot
        The Panda of the stepped plant.
    plant : PlantMismatch
        The mismatch (``latency_steps`` is used here).
    """

    def __init__(self, nominal: mujoco.MjModel, plant_robot: Robot,
                 plant: PlantMismatch) -> None:
        if nominal.nq != plant_robot.model.nq or nominal.nv != plant_robot.model.nv \
                or nominal.nu != plant_robot.model.nu:
            raise InvalidArgumentError("the nominal and plant models must have the same "
                                       "joints and actuators")
        nominal.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT
                                        | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self.model = nominal
        self.data = mujoco.MjData(nominal)
        self.plant_data = plant_robot.data
        self.robot = _NominalRobot(nominal, self.data, plant_robot)
        self.latency_steps = plant.latency_steps
        self._arm = plant_robot.ctrl_slice
        self._buffer = np.zeros((plant.latency_steps + 1, 7))
        self._slot = 0
        self._tick = None
        self._ctrl = self.data.ctrl[self._arm]
        self._plant_ctrl = self.plant_data.ctrl[self._arm]
        self.sync()

    def bind(self, controller: CartesianImpedance) -> None:
        """Use ``controller`` (built on :attr:`robot`) and start from its present torques."""
        self._tick = controller.tick
        self.start()

    def sync(self) -> None:
        """Copy the plant's joint state into the nominal data and run the position and
        velocity stages there (what ``mj_step1`` computes: J, M, c + g)."""
        nd, pd = self.data, self.plant_data
        nd.qpos[:] = pd.qpos
        nd.qvel[:] = pd.qvel
        nd.time = pd.time
        mujoco.mj_fwdPosition(self.model, nd)
        mujoco.mj_fwdVelocity(self.model, nd)

    def start(self) -> None:
        """Fill the latency line with the controller's present torques and apply them."""
        self._buffer[:] = self._ctrl
        self._slot = 0
        self._plant_ctrl[:] = self._ctrl

    def tick(self) -> None:
        """One controller tick: sync, compute on the nominal model, apply the torque
        computed ``latency_steps`` ticks ago to the plant's ``data.ctrl``."""
        self.sync()
        self._tick()  # type: ignore[misc]
        n = self._buffer.shape[0]
        self._buffer[self._slot] = self._ctrl
        self._slot = (self._slot + 1) % n
        self._plant_ctrl[:] = self._buffer[self._slot]
