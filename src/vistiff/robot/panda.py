"""The Franka Panda, built with :class:`mujoco.MjSpec` from published parameters.

The arm is seven revolute joints driven by torque motors (gear 1, the real
torque limits) with capsule collision geometry, so contacts stay cheap. A
6-axis force/torque sensor sits at the flange; everything mounted below it
(the tool) is what the sensor weighs. The TCP is the site ``tcp``.

With ``VISTIFF_PANDA_MESHES=1`` in the environment, each link also carries the Panda's
own mesh (``vistiff/robot/meshes``, see its NOTICE) as a visual-only geom: group 2, no
contact (contype and conaffinity 0), no mass (density 0; the links' inertias are
explicit anyway). The capsules then move to group 3, hidden by default in viewers,
videos and Rerun recordings, and still collide: the physics is unchanged.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from vistiff._quat import about
from vistiff.robot import panda_params
from vistiff.robot.tools import EDGE_CONTYPE, TOOLS, add_tool

#: Names shared with :class:`vistiff.robot.Robot` and the tasks.
JOINTS = tuple(f"joint{i}" for i in range(1, 8))
ACTUATORS = tuple(f"motor{i}" for i in range(1, 8))
FT_SITE = "ft"
TCP_SITE = "tcp"
FT_FORCE_SENSOR = "ft_force"
FT_TORQUE_SENSOR = "ft_torque"

#: Collision bits of the robot's own geoms: contype 1|2, conaffinity 0. The arm never
#: collides with itself, does with anything of conaffinity 1 (tables, objects), and also
#: with geoms of conaffinity 2, the tool-only proxies (e.g. the uncut stock in ``cut``)
#: that ignore the rest of the scene.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 3, 0
TOOL_ONLY_CONAFFINITY = 2
#: A geom of this conaffinity (the cutting front in ``cut``) is touched by the knife's
#: edge (contype ``EDGE_CONTYPE``) and by nothing else.
EDGE_CONAFFINITY = EDGE_CONTYPE

MESHES_ENV = "VISTIFF_PANDA_MESHES"
MESH_DIR = Path(__file__).parent / "meshes"
VISUAL_GROUP, HIDDEN_GROUP = 2, 3

_WHITE = [0.95, 0.95, 0.95, 1.0]
_DARK = [0.25, 0.25, 0.27, 1.0]

# Capsules (from, to, radius) in each link's DH frame, traced from the Panda's outline.
_LINK_CAPSULES: tuple[tuple[tuple[float, ...], tuple[float, ...], float], ...] = (
    ((0.0, 0.0, -0.19), (0.0, 0.0, 0.0), 0.065),           # link1: tower
    ((0.0, 0.0, -0.06), (0.0, -0.19, 0.0), 0.065),         # link2: shoulder to upper arm
    ((0.0, 0.0, -0.13), (0.0825, 0.0, 0.0), 0.06),         # link3: upper arm to elbow
    ((0.0, 0.0, -0.05), (-0.0825, 0.10, 0.0), 0.06),       # link4: elbow
    ((0.0, 0.0, -0.26), (0.0, 0.0, 0.0), 0.05),          # link5: forearm
    ((0.0, 0.0, -0.05), (0.088, 0.0, 0.0), 0.05),          # link6: wrist
    ((0.0, 0.0, -0.03), (0.0, 0.0, 0.09), 0.045),          # link7: flange stub
)


def meshes_on() -> bool:
    """Whether the Panda's visual meshes are attached (``VISTIFF_PANDA_MESHES=1``)."""
    return os.environ.get(MESHES_ENV, "0") not in ("", "0")


def _add_mesh(spec: mujoco.MjSpec, body: mujoco.MjsBody, link: int) -> None:
    """The Panda's own mesh on ``body`` (link ``link``), visual only."""
    name = f"panda_link{link}"
    spec.add_mesh(name=name, file=str(MESH_DIR / f"link{link}.stl"))
    body.add_geom(name=f"link{link}_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                  contype=0, conaffinity=0, group=VISUAL_GROUP, density=0.0,
                  rgba=_DARK if link == 7 else _WHITE)


def configure_options(spec: mujoco.MjSpec, timestep: float = 0.001) -> None:
    """Set the physics options vistiff uses everywhere.

    ``implicitfast`` integrates joint damping and actuator damping implicitly,
    which keeps stiff impedance (several kN/m) stable at a 1 ms step.
    """
    spec.compiler.degree = False  # every angle in vistiff is in radians
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON


def add_panda(
    spec: mujoco.MjSpec,
    tool: str = "gripper",
    base_pos: Sequence[float] = (0.0, 0.0, 0.0),
) -> mujoco.MjsBody:
    """Add a Panda with ``tool`` at the flange to ``spec``'s world body.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The scene being composed; modified in place.
    tool : str
        One of :data:`vistiff.robot.tools.TOOLS` ("gripper", "bolt",
        "screwdriver", "knife", "pad", "none").
    base_pos : sequence of float, shape (3,)
        Base position in the world, m.

    Returns
    -------
    mujoco.MjsBody
        The base body ``link0``.
    """
    if tool not in TOOLS:
        raise ValueError(f"tool must be one of {sorted(TOOLS)}, got {tool!r}")
    if spec.compiler.degree:
        raise ValueError("add_panda needs spec.compiler.degree = False (see configure_options)")
    meshes = meshes_on()
    group = HIDDEN_GROUP if meshes else 0
    base = spec.worldbody.add_body(name="link0", pos=list(map(float, base_pos)))
    base.add_geom(
        name="link0_collision", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.09, 0.07, 0],
        pos=[-0.03, 0, 0.07], group=group,
        rgba=_WHITE, contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY,
    )
    if meshes:
        _add_mesh(spec, base, 0)
    parent = base
    for i in range(7):
        a, d, alpha = panda_params.DH[i]
        body = parent.add_body(
            name=f"link{i + 1}",
            pos=[a, -np.sin(alpha) * d, np.cos(alpha) * d],
            quat=about("x", alpha),
        )
        body.explicitinertial = True
        body.mass = float(panda_params.MASS[i])
        body.ipos = panda_params.COM[i].tolist()
        body.fullinertia = panda_params.INERTIA[i].tolist()
        body.add_joint(
            name=JOINTS[i], type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
            range=[float(panda_params.Q_MIN[i]), float(panda_params.Q_MAX[i])],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=float(panda_params.ARMATURE[i]),
            damping=float(panda_params.JOINT_DAMPING[i]),
        )
        start, end, radius = _LINK_CAPSULES[i]
        body.add_geom(
            name=f"link{i + 1}_collision",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[*start, *end], size=[radius, 0, 0],
            rgba=_DARK if i == 6 else _WHITE, group=group,
            contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY,
        )
        if meshes:
            _add_mesh(spec, body, i + 1)
        spec.add_actuator(
            name=ACTUATORS[i], target=JOINTS[i], trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[1, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-float(panda_params.TAU_MAX[i]), float(panda_params.TAU_MAX[i])],
        )
        parent = body

    a, d, _ = panda_params.DH[7]
    flange = parent.add_body(name="ft_sensor", pos=[a, 0.0, d])
    flange.add_site(name=FT_SITE, size=[0.01, 0, 0], rgba=[1, 0.3, 0.1, 1])
    spec.add_sensor(name=FT_FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FT_SITE)
    spec.add_sensor(name=FT_TORQUE_SENSOR, type=mujoco.mjtSensor.mjSENS_TORQUE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FT_SITE)
    add_tool(spec, flange, tool, TCP_SITE, ROBOT_CONTYPE, ROBOT_CONAFFINITY)
    return base


def panda_spec(tool: str = "gripper", timestep: float = 0.001) -> mujoco.MjSpec:
    """A spec with only a Panda (and ``tool``) at the origin, options set."""
    spec = mujoco.MjSpec()
    spec.modelname = "panda"
    configure_options(spec, timestep)
    add_panda(spec, tool)
    return spec
