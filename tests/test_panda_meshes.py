"""The Panda's visual meshes (VISTIFF_PANDA_MESHES=1): drawn, never touching the physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import vistiff
from vistiff.robot import panda


def _rollout(monkeypatch, meshes: bool, task_name: str, ticks: int = 1500):
    monkeypatch.setenv(panda.MESHES_ENV, "1" if meshes else "0")
    task = vistiff.make(task_name, seed=0)
    expert = task.expert()
    rows = []
    for i in range(ticks):
        if i % task.logic_every == 0:
            task.controller.command(expert(task))
        task.step()
        rows.append(np.concatenate((task.data.qpos, task.data.qvel, task.robot.wrench())))
    return task.model, np.asarray(rows)


@pytest.mark.slow
@pytest.mark.parametrize("task_name", ["lift", "door"])
def test_the_meshes_leave_the_rollout_bit_for_bit(monkeypatch, task_name):
    plain_model, plain = _rollout(monkeypatch, False, task_name)
    mesh_model, meshed = _rollout(monkeypatch, True, task_name)
    assert mesh_model.nmesh == plain_model.nmesh + 8
    np.testing.assert_array_equal(meshed, plain)  # joints, velocities and the F/T wrench
    np.testing.assert_array_equal(mesh_model.body_mass, plain_model.body_mass)
    np.testing.assert_array_equal(mesh_model.body_inertia, plain_model.body_inertia)


def test_the_meshes_are_visual_and_the_capsules_hidden(monkeypatch):
    monkeypatch.setenv(panda.MESHES_ENV, "1")
    m = vistiff.make("lift", seed=0).model
    visual = [g for g in range(m.ngeom) if m.geom(g).name.endswith("_visual")]
    assert [m.geom(g).name for g in visual] == [f"link{i}_visual" for i in range(8)]
    for g in visual:
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        assert m.geom_contype[g] == m.geom_conaffinity[g] == 0
        assert m.geom_group[g] == panda.VISUAL_GROUP
    capsules = [g for g in range(m.ngeom) if m.geom(g).name.startswith("link")
                and m.geom(g).name.endswith("_collision")]
    assert len(capsules) == 8 and all(m.geom_group[g] == panda.HIDDEN_GROUP for g in capsules)
    assert all(m.geom_contype[g] == panda.ROBOT_CONTYPE for g in capsules)  # still collide


def test_rerun_draws_the_meshes_not_the_capsules(monkeypatch):
    pytest.importorskip("rerun", reason="rerun-sdk (the vistiff[viz] extra) is not installed")
    from vistiff.viz.geometry import drawn_geoms

    monkeypatch.setenv(panda.MESHES_ENV, "1")
    m = vistiff.make("lift", seed=0).model
    names = {m.geom(g).name for g in drawn_geoms(m)}
    assert {f"link{i}_visual" for i in range(8)} <= names
    assert not {f"link{i}_collision" for i in range(8)} & names
