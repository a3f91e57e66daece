"""Scene pieces shared by every task: floor, table, lights, cameras.

World frame: z up, the robot base at the origin, standing on the table top (z = 0).
"""

from __future__ import annotations

import mujoco

#: Table top extent in the world (m): x from -0.35 to 1.05, y from -0.7 to 0.7, top at z = 0.
TABLE_HALF = (0.7, 0.7, 0.025)
TABLE_CENTER = (0.35, 0.0, -0.025)
TABLE_HEIGHT = 0.75

#: Environment geoms collide with the robot (robot: contype 1, conaffinity 0) and each other.
ENV_CONTYPE, ENV_CONAFFINITY = 1, 1


def add_room(spec: mujoco.MjSpec) -> mujoco.MjsGeom:
    """Add floor, table, light and cameras to ``spec``; return the table-top geom."""
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                     rgb1=[0.32, 0.34, 0.38], rgb2=[0.26, 0.28, 0.31])
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[8, 8], reflectance=0.1)
    world = spec.worldbody
    world.add_light(name="top", pos=[0.4, 0.0, 2.5], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7])
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05],
                   pos=[0, 0, -TABLE_HEIGHT], material="floor",
                   contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
    table = world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_HALF),
                           pos=list(TABLE_CENTER), rgba=[0.55, 0.42, 0.3, 1.0],
                           contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
    world.add_camera(name="front", pos=[1.6, 0.0, 0.7], xyaxes=[0, 1, 0, -0.35, 0, 0.94])
    world.add_camera(name="side", pos=[0.5, -1.5, 0.6], xyaxes=[1, 0, 0, 0, 0.35, 0.94])
    return table
