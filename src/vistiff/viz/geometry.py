"""The MuJoCo model's geometry in a recording: each drawn geom once, static, in its body's
frame (``world/bodies/<body>/<geom>``), and each body's world pose over time.

Drawn are the geoms a MuJoCo viewer shows by default (groups 0-2, not fully transparent):
the arm's capsules (its collision model), the gripper, the tools, the table and the task's
objects. Planes are drawn as thin boxes, height fields not at all.
"""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff.viz.maps import wxyz_to_xyzw

ROOT = "world/bodies"
PLANE_HALF = (2.0, 2.0, 0.001)  # an infinite MuJoCo plane, drawn as a 4 × 4 m slab


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int, prefix: str) -> str:
    name = mujoco.mj_id2name(model, obj, i)
    return (name or f"{prefix}{i}").replace("/", "_")


def drawn_geoms(model: mujoco.MjModel) -> list[int]:
    """Indices of the geoms drawn: groups 0-2, visible, not a height field."""
    return [g for g in range(model.ngeom)
            if model.geom_group[g] <= 2 and _rgba(model, g)[3] > 0
            and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_HFIELD]


def body_entity(model: mujoco.MjModel, body: int) -> str:
    """The entity path of ``body``."""
    return f"{ROOT}/{_name(model, mujoco.mjtObj.mjOBJ_BODY, body, 'body')}"


def _rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    return model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]


def _shape(rr, model: mujoco.MjModel, g: int):
    """The Rerun archetype of geom ``g`` in its own frame."""
    t, size = model.geom_type[g], model.geom_size[g]
    color = [(255 * np.clip(_rgba(model, g), 0, 1)).astype(np.uint8)]
    geom = mujoco.mjtGeom
    if t == geom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=color, fill_mode="solid")
    if t == geom.mjGEOM_PLANE:
        return rr.Boxes3D(half_sizes=[PLANE_HALF], centers=[[0, 0, -PLANE_HALF[2]]],
                          colors=color, fill_mode="solid")
    if t == geom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=color, fill_mode="solid")
    if t == geom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=color, fill_mode="solid")
    if t == geom.mjGEOM_CAPSULE:  # MuJoCo's is centred, half-length size[1]; Rerun's starts at 0
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0, 0, -size[1]]], colors=color)
    if t == geom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=color)
    if t == geom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
        f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
        return rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv],
                         triangle_indices=model.mesh_face[f0:f0 + nf],
                         albedo_factor=color[0])
    return None


def log_geometry(rec, model: mujoco.MjModel) -> int:
    """Log every drawn geom, static, under its body's entity; returns how many."""
    rr = _rr()
    n = 0
    for g in drawn_geoms(model):
        shape = _shape(rr, model, g)
        if shape is None:
            continue
        path = f"{body_entity(model, model.geom_bodyid[g])}/" \
               f"{_name(model, mujoco.mjtObj.mjOBJ_GEOM, g, 'geom')}"
        rec.log(path, rr.Transform3D(translation=model.geom_pos[g],
                                     quaternion=wxyz_to_xyzw(model.geom_quat[g])), static=True)
        rec.log(path, shape, static=True)
        n += 1
    return n


def body_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, nbody, 3) and (x, y, z, w) quaternions (T, nbody, 4) of every body
    for each row of ``qpos`` (T, nq), by forward kinematics."""
    data = mujoco.MjData(model)
    pos = np.zeros((qpos.shape[0], model.nbody, 3))
    quat = np.zeros((qpos.shape[0], model.nbody, 4))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos[i], quat[i] = data.xpos, wxyz_to_xyzw(data.xquat)
    return pos, quat


def moving_bodies(model: mujoco.MjModel) -> list[int]:
    """Every body but the world (whose geoms never move): those without a drawn geom too,
    so that a site on them (the TCP) can be placed from the recording."""
    return list(range(1, model.nbody))


def log_body_poses(rec, model: mujoco.MjModel, times: np.ndarray, qpos: np.ndarray) -> None:
    """Each moving body's world pose at ``times`` (T,) s from ``qpos`` (T, nq), columnar."""
    rr = _rr()
    pos, quat = body_poses(model, qpos)
    index = [rr.TimeColumn("sim_time", duration=times)]
    for b in moving_bodies(model):
        rec.send_columns(body_entity(model, b), indexes=index,
                         columns=rr.Transform3D.columns(translation=pos[:, b],
                                                        quaternion=quat[:, b]))


def log_body_poses_now(rec, model: mujoco.MjModel, data: mujoco.MjData, bodies: list[int],
                       last: np.ndarray | None = None) -> np.ndarray:
    """The bodies' current world poses (the caller has set the time); with ``last`` (the
    poses this returned before, (nbody, 7)), only the bodies that moved since. Each log
    call costs about 0.1 ms: a still table or base is not worth repeating."""
    rr = _rr()
    now = np.hstack((data.xpos, wxyz_to_xyzw(data.xquat)))
    for b in bodies:
        if last is None or not np.array_equal(now[b], last[b]):
            rec.log(body_entity(model, b), rr.Transform3D(translation=now[b, :3],
                                                          quaternion=now[b, 3:]))
    return now


def _rr():
    from vistiff.viz import require_rerun

    return require_rerun()
