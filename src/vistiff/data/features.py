"""The exported features: names, shapes, units and where each comes from in a demo file.

Shared by the LeRobot and robomimic exports and by ``vistiff data info``; the table
in ``docs/data.md`` is this module in prose.
"""

from __future__ import annotations

import numpy as np

from vistiff.data.demos import Demo
from vistiff.errors import InvalidArgumentError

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
    "action.gripper": (["width"], "m (commanded opening; where the demo holds no "
                       "cmd_gripper, the measured one)", ("gripper",)),
}
#: ``action``: the three action features concatenated, for policies that want one vector.
ACTION_PARTS = ("action.pose", "action.stiffness", "action.gripper")


#: Features of recorded policy episodes (``vistiff eval --record``): demos with a
#: ``calls/`` table. Feature → (units, dtype).
EPISODE_FEATURES: dict[str, tuple[str, str]] = {
    "observation.gripper": ("m (measured opening)", "float32"),
    "action.primitive": ("index into the primitive names", "int64"),
    "action.primitive_call": ("index of the running primitive call in the episode",
                              "int64"),
    "action.primitive_params": ("the running call's parameters in [-1, 1], zero past the "
                                "primitive's own", "float32"),
    "next.reward": ("reward of the atomic step (the rewards sum to the return)", "float32"),
    "next.done": ("true at the episode's last frame", "bool"),
}


def feature_arrays(demo: Demo) -> dict[str, np.ndarray]:
    """Every feature of ``demo`` as a (T, n) float64 array, plus ``action`` (T, 14).

    ``action.gripper`` is the commanded opening where the demo records one
    (``cmd_gripper``), else the measured opening (teleoperation records no separate
    gripper command).
    """
    out = {}
    for key, (_, _, fields) in FEATURES.items():
        if key == "action.gripper" and "cmd_gripper" in demo.fields:
            fields = ("cmd_gripper",)
        out[key] = np.column_stack([demo[f].reshape(len(demo), -1) for f in fields])
    out["action"] = np.column_stack([out[k] for k in ACTION_PARTS])
    return out


def episode_arrays(demo: Demo) -> dict[str, np.ndarray]:
    """The :data:`EPISODE_FEATURES` of a recorded policy episode, (T, n) each in its
    dtype; empty for a demo without a ``calls/`` table."""
    if demo.calls is None:
        return {}
    n, call = len(demo), demo["primitive_call"]
    done = np.zeros((n, 1), dtype=bool)
    done[-1] = True
    return {"observation.gripper": demo["gripper"].reshape(n, 1),
            "action.primitive": demo["primitive"].reshape(n, 1).astype(np.int64),
            "action.primitive_call": call.reshape(n, 1).astype(np.int64),
            "action.primitive_params": demo.calls["params"][call],
            "next.reward": demo["reward"].reshape(n, 1), "next.done": done}


def primitive_names(demos: list[Demo]) -> list[str] | None:
    """The primitive names shared by ``demos`` (recorded policy episodes), or None when
    none holds a ``calls/`` table.

    Raises
    ------
    InvalidArgumentError
        When only some demos are policy episodes, or their primitives differ.
    """
    with_calls = [d.calls is not None for d in demos]
    if not any(with_calls):
        return None
    names = {tuple(str(n) for n in d.attrs.get("primitive_names", ())) for d in demos}
    params = {d.calls["params"].shape[1] for d in demos if d.calls is not None}
    if not all(with_calls) or len(names) != 1 or len(params) != 1:
        raise InvalidArgumentError(
            "the demos mix policy episodes (with calls/) and others, or episodes of "
            f"different primitive libraries {sorted(names)}: export them separately")
    return list(names.pop())


def action_names() -> list[str]:
    """Names of the 14 values of ``action``."""
    return [n for k in ACTION_PARTS for n in FEATURES[k][0]]
