"""State access for a Panda living in a compiled MuJoCo model."""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

from vistiff._checks import finite_array, finite_scalar
from vistiff.command import gripper_width
from vistiff.errors import InvalidArgumentError
from vistiff.robot import panda_params
from vistiff.robot.panda import (
    ACTUATORS,
    FT_FORCE_SENSOR,
    FT_SITE,
    FT_TORQUE_SENSOR,
    JOINTS,
    TCP_SITE,
)
from vistiff.robot.tools import FINGER_JOINTS, GRIPPER_ACTUATOR


@njit(cache=True)
def _external_wrench(cfrc_ext: np.ndarray, bodies: np.ndarray, com: np.ndarray,
                     site: np.ndarray, out: np.ndarray) -> None:
    """Sum the com-based external wrenches of ``bodies``; shift the torque to ``site``.

    ``out`` (6,) receives force then torque (N, Nm), world frame.
    """
    t = np.zeros(3)
    f = np.zeros(3)
    for b in bodies:
        for i in range(3):
            t[i] += cfrc_ext[b, i]
            f[i] += cfrc_ext[b, 3 + i]
    a0, a1, a2 = com[0] - site[0], com[1] - site[1], com[2] - site[2]
    out[0], out[1], out[2] = f[0], f[1], f[2]
    out[3] = t[0] + a1 * f[2] - a2 * f[1]
    out[4] = t[1] + a2 * f[0] - a0 * f[2]
    out[5] = t[2] + a0 * f[1] - a1 * f[0]


class Robot:
    """The Panda inside ``model``/``data``: poses, twists, wrenches and joint state.

    Readings reflect the state at the start of the last physics step (what the
    controller saw), as on a real robot where the state arrives with the tick.

    Parameters
    ----------
    model : mujoco.MjModel
        A model containing a Panda built by :func:`vistiff.robot.add_panda`.
    data : mujoco.MjData
        Its data.
    """

    n_joints = 7

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        jids = [model.joint(name).id for name in JOINTS]
        self.qpos_adr = np.array([model.jnt_qposadr[j] for j in jids])
        self.dof_adr = np.array([model.jnt_dofadr[j] for j in jids])
        start = int(self.dof_adr[0])
        if not np.array_equal(self.dof_adr, np.arange(start, start + 7)) or not np.array_equal(
            self.qpos_adr, np.arange(self.qpos_adr[0], self.qpos_adr[0] + 7)
        ):
            raise ValueError("the Panda's joints must be contiguous in qpos and qvel")
        #: Slices of the arm in qpos, qvel and ctrl.
        self.qpos_slice = slice(int(self.qpos_adr[0]), int(self.qpos_adr[0]) + 7)
        self.dof_slice = slice(start, start + 7)
        act = [model.actuator(name).id for name in ACTUATORS]
        if act != list(range(act[0], act[0] + 7)):
            raise ValueError("the Panda's motors must be contiguous in ctrl")
        self.ctrl_slice = slice(act[0], act[0] + 7)
        self.base_id = model.body("link0").id
        self.tcp_id = model.site(TCP_SITE).id
        self.ft_site_id = model.site(FT_SITE).id
        self.ft_body_id = int(model.site_bodyid[self.ft_site_id])
        self._ft_adr = (
            int(model.sensor_adr[model.sensor(FT_FORCE_SENSOR).id]),
            int(model.sensor_adr[model.sensor(FT_TORQUE_SENSOR).id]),
        )
        # Bodies mounted at and below the F/T sensor: their external forces are what it feels.
        subtree = [b for b in range(model.nbody) if self._is_descendant(b, self.ft_body_id)]
        self._load_bodies = np.array(subtree)
        try:
            self._gripper_act: int | None = model.actuator(GRIPPER_ACTUATOR).id
            self._finger_qadr = np.array(
                [model.jnt_qposadr[model.joint(n).id] for n in FINGER_JOINTS]
            )
        except KeyError:
            self._gripper_act, self._finger_qadr = None, np.zeros(0, dtype=int)
        self.tau_max = panda_params.TAU_MAX.copy()
        self.qd_max = panda_params.QD_MAX.copy()
        self.q_min, self.q_max = panda_params.Q_MIN.copy(), panda_params.Q_MAX.copy()
        self._vel = np.zeros(6)
        # Views for wrench(): com-based forces refer to the root body's subtree COM.
        self._com_ref = data.subtree_com[model.body_rootid[self.ft_body_id]]
        self._ft_pos = data.site_xpos[self.ft_site_id]

    def _is_descendant(self, body: int, ancestor: int) -> bool:
        while body > 0:
            if body == ancestor:
                return True
            body = int(self.model.body_parentid[body])
        return ancestor == 0

    @property
    def load_bodies(self) -> np.ndarray:
        """Ids (n,) of the bodies at and below the F/T sensor: what it carries and feels."""
        return self._load_bodies

    def owns_body(self, body: int) -> bool:
        """Whether ``body`` (id) is part of the robot (arm, sensor, tool, fingers)."""
        return self._is_descendant(body, self.base_id)

    @property
    def has_gripper(self) -> bool:
        """Whether the mounted tool is the parallel gripper."""
        return self._gripper_act is not None

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) in m and orientation quaternion (4,) w-x-y-z, world frame."""
        pos = self.data.site_xpos[self.tcp_id].copy()
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self.tcp_id])
        return pos, quat

    def tcp_twist(self) -> np.ndarray:
        """TCP twist (6,): linear m/s then angular rad/s, world frame."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.tcp_id,
                                 self._vel, 0)
        return np.concatenate((self._vel[3:], self._vel[:3]))

    def wrench(self, out: np.ndarray | None = None) -> np.ndarray:
        """External wrench (6,) on the robot at the F/T sensor, world frame (N, Nm).

        This is the reading of a calibrated sensor with load compensation: the
        tool's own weight and inertia are removed, what remains is what the
        environment (contacts, applied disturbances, a grasped object) exerts,
        with the torque taken about the sensor's origin. Written into ``out`` (a
        contiguous float64 (6,) array) when given, which is returned.
        """
        if out is None:
            out = np.empty(6)
        elif out.shape != (6,) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise InvalidArgumentError(f"out must be a contiguous float64 array of shape (6,), "
                                       f"got {out.dtype} {out.shape}")
        _external_wrench(self.data.cfrc_ext, self._load_bodies, self._com_ref,
                         self._ft_pos, out)
        return out

    def ft_raw(self) -> np.ndarray:
        """Raw F/T sensor reading (6,) in the sensor frame, tool load included (N, Nm)."""
        f, t = self._ft_adr
        return np.concatenate((self.data.sensordata[f:f + 3], self.data.sensordata[t:t + 3]))

    def joint_positions(self) -> np.ndarray:
        """Arm joint angles (7,), rad."""
        return self.data.qpos[self.qpos_slice].copy()

    def joint_velocities(self) -> np.ndarray:
        """Arm joint velocities (7,), rad/s."""
        return self.data.qvel[self.dof_slice].copy()

    def joint_torques(self) -> np.ndarray:
        """Commanded arm joint torques (7,), Nm."""
        return self.data.ctrl[self.ctrl_slice].copy()

    def jacobian(self) -> np.ndarray:
        """TCP Jacobian (6, 7): rows linear then angular, world frame."""
        jac = np.zeros((6, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jac[:3], jac[3:], self.tcp_id)
        return jac[:, self.dof_slice]

    def set_joint_positions(self, q: np.ndarray) -> None:
        """Place the arm at ``q`` (7,) rad at rest and recompute the kinematics."""
        q = finite_array("q", q, ((7,),))
        if np.any(q < self.q_min) or np.any(q > self.q_max):
            raise ValueError(f"q must lie within the Panda's joint limits, got {q}")
        self.data.qpos[self.qpos_slice] = q
        self.data.qvel[self.dof_slice] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def set_gripper(self, width: float | str) -> None:
        """Command the finger opening: a width in m in [0, 0.08] or "open"/"close"."""
        w = gripper_width(width)
        if self._gripper_act is None:
            raise ValueError("set_gripper needs the 'gripper' tool mounted")
        if w is not None:
            self.data.ctrl[self._gripper_act] = 0.5 * w

    def open_gripper_now(self, width: float = 0.08) -> None:
        """Place the fingers at ``width`` (m, in [0, 0.08]) instantly, e.g. on reset."""
        width = gripper_width(width)
        if self._gripper_act is not None:
            self.data.qpos[self._finger_qadr] = 0.5 * width
            self.data.ctrl[self._gripper_act] = 0.5 * width

    def place_fingers(self, width: float) -> None:
        """Put the fingers at a measured opening ``width`` (m, finite; may lie a little
        outside [0, 0.08], e.g. fingers pressed shut), leaving the command as it is."""
        if self._gripper_act is not None:
            self.data.qpos[self._finger_qadr] = 0.5 * finite_scalar("width", width)

    def gripper_command(self) -> float:
        """Commanded finger opening in m (0 without a gripper)."""
        if self._gripper_act is None:
            return 0.0
        return 2.0 * float(self.data.ctrl[self._gripper_act])

    def gripper_width(self) -> float:
        """Current finger opening in m (0 without a gripper)."""
        return float(self.data.qpos[self._finger_qadr].sum())

    @property
    def finger_qpos_addresses(self) -> np.ndarray:
        """``qpos`` addresses (2,) of the two finger joints ((0,) without a gripper): the
        opening :meth:`gripper_width` sums."""
        return self._finger_qadr.copy()
