"""The :class:`Command`: the one message every producer sends to the controller.

A teleoperation device, a DMP, a GMR skill or an RL primitive all emit Commands
at up to 1 kHz; :meth:`vistiff.control.CartesianImpedance.command` consumes them.
The same Command drives the simulated Panda or a real one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from vistiff._checks import finite_array, finite_scalar, unit_quaternion
from vistiff.errors import InvalidArgumentError

GripperCommand = Literal["open", "close"] | float | None

#: Largest opening of the Franka Hand, m.
GRIPPER_MAX_WIDTH = 0.08


@dataclass(frozen=True, eq=False)
class Command:
    """Desired TCP pose, stiffness, feed-forward wrench and gripper state.

    Parameters
    ----------
    position : array_like, shape (3,)
        Target TCP position in the world frame, m.
    orientation : array_like, shape (4,)
        Target TCP orientation, unit quaternion w-x-y-z (normalised on creation).
    stiffness : array_like, shape (3,), (6,) or (6, 6)
        Cartesian stiffness: translational diagonal (N/m; rotation keeps the
        controller's current value), full diagonal (N/m, Nm/rad) or an SPD
        matrix in the world frame.
    damping_ratio : float, optional
        Damping ratio ζ > 0 used to design the damping from the stiffness;
        ``None`` keeps the controller's setting.
    wrench : array_like, shape (6,), optional
        Feed-forward wrench (force N, torque Nm) the robot applies on the
        environment, world frame.
    velocity : array_like, shape (6,), optional
        Target twist (m/s, rad/s, world frame) for velocity feed-forward.
    gripper : {"open", "close"} or float or None
        Gripper opening: the words, or a width in m in [0, 0.08]; ``None``
        leaves the gripper as it is.
    """

    position: np.ndarray
    orientation: np.ndarray
    stiffness: np.ndarray | None = None
    damping_ratio: float | None = None
    wrench: np.ndarray | None = None
    velocity: np.ndarray | None = None
    gripper: GripperCommand = field(default=None)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "position", finite_array("position", self.position, ((3,),)))
        set_(self, "orientation", unit_quaternion("orientation", self.orientation))
        if self.stiffness is not None:
            set_(self, "stiffness",
                 finite_array("stiffness", self.stiffness, ((3,), (6,), (6, 6))))
        if self.damping_ratio is not None:
            set_(self, "damping_ratio",
                 finite_scalar("damping_ratio", self.damping_ratio, 0.0, np.inf, low_open=True))
        if self.wrench is not None:
            set_(self, "wrench", finite_array("wrench", self.wrench, ((6,),)))
        if self.velocity is not None:
            set_(self, "velocity", finite_array("velocity", self.velocity, ((6,),)))
        set_(self, "gripper", gripper_width(self.gripper))
        for name in ("position", "orientation", "stiffness", "wrench", "velocity"):
            value = getattr(self, name)
            if value is not None:
                value.flags.writeable = False


def gripper_width(gripper: GripperCommand) -> float | None:
    """Translate a gripper command into a finger opening in m (``None`` = keep)."""
    if gripper is None:
        return None
    if isinstance(gripper, str):
        if gripper == "open":
            return GRIPPER_MAX_WIDTH
        if gripper == "close":
            return 0.0
        raise InvalidArgumentError(
            f"gripper must be 'open', 'close', a width in [0, {GRIPPER_MAX_WIDTH}] m or None, "
            f"got {gripper!r}"
        )
    return finite_scalar("gripper", gripper, 0.0, GRIPPER_MAX_WIDTH)
