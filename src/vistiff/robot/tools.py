"""Tools that mount on the Panda's flange (below the force/torque sensor).

Each tool defines the ``tcp`` site at its working point (finger-tip centre,
bolt tip, screwdriver tip, knife edge, pad face), with z along the tool axis
pointing away from the flange.
"""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._quat import about
from vistiff.robot import panda_params

#: The knife edge's own collision bit: no other robot geom carries it.
EDGE_CONTYPE = 4

TOOLS = frozenset({"gripper", "bolt", "screwdriver", "knife", "pad", "none"})

#: Names of the gripper's joints, tendon and actuator.
FINGER_JOINTS = ("finger_left", "finger_right")
GRIPPER_ACTUATOR = "gripper"

_STEEL = [0.6, 0.62, 0.66, 1.0]
_BLACK = [0.1, 0.1, 0.1, 1.0]
_BLUE = [0.2, 0.35, 0.8, 1.0]


def add_tool(spec: mujoco.MjSpec, flange: mujoco.MjsBody, tool: str, tcp: str,
             contype: int, conaffinity: int) -> None:
    """Mount ``tool`` on ``flange`` and create the TCP site named ``tcp``."""
    col = {"contype": contype, "conaffinity": conaffinity}
    if tool == "none":
        flange.add_site(name=tcp, size=[0.005, 0, 0])
        return
    if tool == "gripper":
        _add_gripper(spec, flange, tcp, col)
        return
    body = flange.add_body(name="tool")
    cyl, box = mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_BOX
    if tool == "bolt":
        # Bolt fitting of the groove task: a flange plate and a bolt pin below it.
        body.add_geom(name="fitting", type=cyl, size=[0.03, 0.005, 0], pos=[0, 0, 0.005],
                      mass=0.08, rgba=_STEEL, **col)
        body.add_geom(name="bolt", type=cyl, size=[0.008, 0.025, 0], pos=[0, 0, 0.035],
                      mass=0.05, rgba=_STEEL, **col)
        tip = 0.06
    elif tool == "screwdriver":
        body.add_geom(name="handle", type=cyl, size=[0.016, 0.04, 0], pos=[0, 0, 0.04],
                      mass=0.12, rgba=_BLACK, **col)
        body.add_geom(name="shaft", type=cyl, size=[0.004, 0.04, 0], pos=[0, 0, 0.12],
                      mass=0.02, rgba=_STEEL, **col)
        # Cross tip: two crossed blades, 18 mm long, 2.8 mm thick, 6 mm tall, made to fit
        # the 4.4 mm cross slot of the ``screw`` task's head.
        for k, yaw in enumerate((0.0, np.pi / 2)):
            body.add_geom(name=f"tip{k}", type=box, size=[0.009, 0.0014, 0.003],
                          pos=[0, 0, 0.163], quat=about("z", yaw), mass=0.004, rgba=_STEEL,
                          friction=[0.1, 0.005, 0.0001], **col)
        tip = 0.166
    elif tool == "knife":
        body.add_geom(name="handle", type=box, size=[0.012, 0.012, 0.04], pos=[0, 0, 0.04],
                      mass=0.08, rgba=_BLACK, **col)
        # The flat of the blade ends 1 mm above the edge; the edge is a strip of its own
        # with a collision bit of its own (EDGE_CONTYPE), so a task can let the edge cut
        # and nothing else.
        body.add_geom(name="blade", type=box, size=[0.07, 0.001, 0.0295], pos=[0, 0, 0.1095],
                      mass=0.07, rgba=_STEEL, **col)
        body.add_geom(name="edge", type=box, size=[0.07, 0.0005, 0.0005], pos=[0, 0, 0.1395],
                      mass=0.001, rgba=_STEEL, contype=EDGE_CONTYPE, conaffinity=0)
        tip = 0.14
    else:  # pad
        body.add_geom(name="stem", type=cyl, size=[0.015, 0.02, 0], pos=[0, 0, 0.02],
                      mass=0.05, rgba=_BLACK, **col)
        body.add_geom(name="pad", type=box, size=[0.04, 0.04, 0.008], pos=[0, 0, 0.048],
                      mass=0.1, rgba=_BLUE, contype=0, conaffinity=0)
        # A sponge: 3x3 soft spherical bristles (20 ms contact time constant). Friction is
        # low, as in robosuite's Wipe (0.03): with MuJoCo's soft contacts a high sliding
        # friction makes the pressed pad hop (tested: 0.6 loses contact half the time).
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                body.add_geom(name=f"pad_{i + 1}{j + 1}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                              size=[0.008, 0, 0], pos=[0.03 * i, 0.03 * j, 0.052], mass=0.002,
                              rgba=_BLUE, solref=[0.02, 1.0], friction=[0.05, 0.005, 0.0001],
                              **col)
        tip = 0.06
    body.add_site(name=tcp, pos=[0, 0, tip], size=[0.005, 0, 0])


def _add_gripper(spec: mujoco.MjSpec, flange: mujoco.MjsBody, tcp: str, col: dict) -> None:
    """Franka Hand: two fingers on slide joints, coupled, one force-limited actuator."""
    hand = flange.add_body(name="hand", quat=about("z", -np.pi / 4))
    hand.explicitinertial = True
    hand.mass = panda_params.HAND_MASS
    hand.ipos = panda_params.HAND_COM.tolist()
    hand.fullinertia = [1.9e-3, 1.2e-3, 2.5e-3, 0.0, 0.0, 0.0]
    box = mujoco.mjtGeom.mjGEOM_BOX
    hand.add_geom(name="hand_body", type=box, size=[0.025, 0.1, 0.025], pos=[0, 0, 0.033],
                  rgba=[0.95, 0.95, 0.95, 1], **col)
    finger_base = panda_params.HAND_TCP_OFFSET - 0.045
    for name, side in zip(FINGER_JOINTS, (1.0, -1.0), strict=True):
        finger = hand.add_body(name=name + "_body",
                               pos=[0, 0, finger_base])
        finger.explicitinertial = True
        finger.mass = 0.015
        finger.fullinertia = [2.4e-6, 2.4e-6, 0.5e-6, 0.0, 0.0, 0.0]
        finger.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, side, 0],
                         range=[0.0, panda_params.FINGER_STROKE],
                         limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                         armature=0.01, damping=2.0)
        finger.add_geom(name=name + "_pad", type=box, size=[0.01, 0.005, 0.0225],
                        pos=[0, side * 0.005, 0.0225], friction=[1.5, 0.01, 0.001], condim=4,
                        solref=[0.005, 1.0],
                        rgba=_BLACK, **col)
    # Each finger gets half the tendon force; 2x the hand's rating gives 70 N per finger.
    tendon = spec.add_tendon(name="gripper_split")
    for name in FINGER_JOINTS:
        tendon.wrap_joint(name, 0.5)
    spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=FINGER_JOINTS[0],
                      name2=FINGER_JOINTS[1], objtype=mujoco.mjtObj.mjOBJ_JOINT,
                      data=[0, 1, 0, 0, 0] + [0] * 7)
    act = spec.add_actuator(name=GRIPPER_ACTUATOR, target="gripper_split",
                            trntype=mujoco.mjtTrn.mjTRN_TENDON,
                            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                            ctrlrange=[0.0, panda_params.FINGER_STROKE],
                            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                            forcerange=[-2 * panda_params.HAND_FORCE, 2 * panda_params.HAND_FORCE])
    # Stiff enough to reach the force limit after 1 cm of squeeze: grasps hold at 70 N.
    act.set_to_position(kp=14000.0, kv=100.0)
    hand.add_site(name=tcp, pos=[0, 0, panda_params.HAND_TCP_OFFSET], size=[0.005, 0, 0])
