"""The exported features: names, shapes, units and where each comes from in a demo file.

Shared by the LeRobot and robomimic exports and by ``vistiff data info``; the table
in ``docs/data.md`` is this module in prose.
"""

from __future__ import annotations

import numpy as np

from vistiff.data.demos import Demo

POSE_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz"]
TWIST_NAMES = ["vx", "vy", "vz", "wx", "wy", "wz"]
WRENCH_NAMES = ["fx", "fy", "fz", "tx", "ty", "tz"]
STIFFNESS_NAMES = ["kx", "ky", "kz", "krx", "kry", "krz"]

#: Feature → (value names, units, the demo fields it concatenates).
FEATURES: dict[str, tuple[list[str], str, tuple[str, ...]]] = {
    "observation.state": (POSE_NAMES + TWIST_NAMES,
                          "m, quaternion w-x-y-z, m/s, rad/s (TCP, world frame)",
                          ("tcp_pos", "tcp_quat", "tcp_twist")),
    "observation.wrench": (WRENCH_NAMES, "N, Nm (external, at the F/T sensor, world frame)",
                           ("wrench",)),
    "action.pose": (POSE_NAMES, "m, quaternion w-x-y-z (commanded TCP target, world frame)",
                    ("cmd_pos", "cmd_quat")),
    "action.stiffness": (STIFFNESS_NAMES, "N/m (kx ky kz), Nm/rad (krx kry krz)",
                         ("cmd_stiffness",)),
    "action.gripper": (["width"], "m (commanded opening)", ("gripper",)),
}
#: ``action``: the three action features concatenated, for policies that want one vector.
ACTION_PARTS = ("action.pose", "action.stiffness", "action.gripper")


def feature_arrays(demo: Demo) -> dict[str, np.ndarray]:
    """Every feature of ``demo`` as a (T, n) float64 array, plus ``action`` (T, 14)."""
    out = {key: np.column_stack([demo[f].reshape(len(demo), -1) for f in fields])
           for key, (_, _, fields) in FEATURES.items()}
    out["action"] = np.column_stack([out[k] for k in ACTION_PARTS])
    return out


def action_names() -> list[str]:
    """Names of the 14 values of ``action``."""
    return [n for k in ACTION_PARTS for n in FEATURES[k][0]]
