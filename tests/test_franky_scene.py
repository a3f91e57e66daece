"""franky-sim's scene with a vistiff task's table and objects (vistiff.backends.franky_scene),
built and compiled here without serving: same bodies, sizes and masses as the task, placed
per seed, and the task's own logic (door's latch) run on it."""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

pytest.importorskip("franky_sim")

from franky_sim.mujoco_simulator import MujocoSimulator  # noqa: E402

from vistiff.backends.franky_scene import ROBOT_PREFIX, _Served, build_scene  # noqa: E402
from vistiff.backends.mirror import copy_objects  # noqa: E402
from vistiff.rl.spec import make_task  # noqa: E402
from vistiff.tasks.door import LATCH_ANGLE  # noqa: E402


class _Compiled:
    """franky-sim's scene for ``task`` compiled, as its server would (model, data)."""

    def __init__(self, task) -> None:
        sim = MujocoSimulator()
        sim.add_robot(initial_q=tuple(float(q) for q in task.home))
        build_scene(sim, task)
        self.model = mujoco.MjModel.from_xml_string(ET.tostring(sim.scene, encoding="unicode"))
        self.data = mujoco.MjData(self.model)


@pytest.mark.parametrize("name", ["lift", "push", "door"])
def test_the_scene_holds_the_tasks_objects_with_their_sizes_and_masses(name) -> None:
    task = make_task(name)
    served = _Compiled(task)
    m = served.model
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground") == -1
    for g in range(task.model.ngeom):
        body = int(task.model.geom_bodyid[g])
        name_g = task.model.geom(g).name
        if task.robot.owns_body(body) or not name_g or name_g == "floor":
            continue
        np.testing.assert_allclose(m.geom(name_g).size, task.model.geom(g).size)
        np.testing.assert_allclose(m.geom(name_g).friction, task.model.geom(g).friction)
    for b in range(1, task.model.nbody):
        if not task.robot.owns_body(b):
            assert m.body(task.model.body(b).name).mass[0] == pytest.approx(
                task.model.body_mass[b])
    # The table top is at the robot base's height, z = 0, as in vistiff.
    table = m.geom("table")
    assert table.pos[2] + table.size[2] == pytest.approx(0.0)
    assert m.body(f"{ROBOT_PREFIX}base").pos[2] == 0.0


@pytest.mark.parametrize("name", ["lift", "push", "door"])
def test_a_reset_places_the_objects_as_the_task_does_for_the_seed(name) -> None:
    task, scratch = make_task(name), make_task(name)
    served = _Compiled(task)
    scratch.reset(seed=123)
    copy_objects(scratch, served.model, served.data)
    for body in scratch.tracked.values():
        np.testing.assert_allclose(served.data.xpos[served.model.body(body).id],
                                   scratch.data.xpos[scratch.model.body(body).id], atol=1e-12)


def test_the_doors_latch_frees_on_the_served_scene_by_the_tasks_own_rule() -> None:
    task = make_task("door")
    compiled = _Compiled(task)
    sim = argparse.Namespace(model=compiled.model, data=compiled.data)
    args = argparse.Namespace(period=0.01, latency=0.0, noise=0.0, angle_noise=0.0,
                              tracker_seed=0, port=9)
    served = _Served(sim, task, args)
    task.reset(seed=5)
    copy_objects(task, compiled.model, compiled.data)
    latch = compiled.model.eq("latch").id
    handle = compiled.model.joint("handle_hinge").qposadr[0]
    assert compiled.data.eq_active[latch] == 1
    compiled.data.qpos[handle] = LATCH_ANGLE - 0.05
    served._logic()
    assert compiled.data.eq_active[latch] == 1  # not yet pressed far enough
    compiled.data.qpos[handle] = LATCH_ANGLE + 0.05
    served._logic()
    assert compiled.data.eq_active[latch] == 0  # freed, as in vistiff
