"""The Panda model matches the published parameters; tools and sensor behave."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import make_empty, push_tcp

from vistiff.robot import TOOLS, Robot, panda_params, panda_spec


def _dh_flange(q: np.ndarray) -> np.ndarray:
    """Flange pose (4, 4) from the modified DH table, independent of MuJoCo."""
    t = np.eye(4)
    for i, (a, d, alpha) in enumerate(panda_params.DH):
        theta = q[i] if i < 7 else 0.0
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        t = t @ np.array([
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ])
    return t


@pytest.fixture(scope="module")
def bare():
    model = panda_spec("none").compile()
    return model, mujoco.MjData(model)


def test_forward_kinematics_matches_dh_table(bare) -> None:
    model, data = bare
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(panda_params.Q_MIN, panda_params.Q_MAX)
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        t = _dh_flange(q)
        np.testing.assert_allclose(data.site("tcp").xpos, t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(data.site("tcp").xmat.reshape(3, 3), t[:3, :3], atol=1e-9)


def test_ready_pose_tcp_is_frankas() -> None:
    task = make_empty()
    pos, quat = task.robot.tcp_pose()
    # libfranka's O_T_EE in the ready pose with the Franka Hand.
    np.testing.assert_allclose(pos, [0.3069, 0.0, 0.4869], atol=5e-4)
    np.testing.assert_allclose(np.abs(quat), [0, 1, 0, 0], atol=1e-9)  # pointing down


def test_dynamics_and_limits_are_the_published_ones(bare) -> None:
    model, _ = bare
    for i in range(7):
        body = model.body(f"link{i + 1}")
        assert body.mass[0] == pytest.approx(panda_params.MASS[i])
        jnt = model.joint(f"joint{i + 1}")
        np.testing.assert_allclose(jnt.range, [panda_params.Q_MIN[i], panda_params.Q_MAX[i]])
        act = model.actuator(f"motor{i + 1}")
        tau_max = panda_params.TAU_MAX[i]
        np.testing.assert_allclose(act.ctrlrange, [-tau_max, tau_max])
        assert act.gear[0] == 1.0
        assert model.dof_armature[i] > 0 and model.dof_damping[i] > 0
    np.testing.assert_array_equal(panda_params.TAU_MAX, [87, 87, 87, 87, 12, 12, 12])
    assert model.opt.timestep == 0.001


def test_robot_collides_with_the_table_but_not_with_itself() -> None:
    task = make_empty()
    robot_geoms = {g for g in range(task.model.ngeom)
                   if task.robot.owns_body(int(task.model.geom_bodyid[g]))}
    rng = np.random.default_rng(1)
    for _ in range(50):  # random postures overlap links often; none may count as contact
        task.data.qpos[:7] = rng.uniform(panda_params.Q_MIN, panda_params.Q_MAX)
        mujoco.mj_forward(task.model, task.data)
        for c in task.data.contact[: task.data.ncon]:
            assert not (c.geom1 in robot_geoms and c.geom2 in robot_geoms)
    task.reset()
    pos, quat = task.controller.target
    task.controller.set_target([pos[0], pos[1], -0.05], quat)  # 5 cm into the table
    task.step(1500)
    assert task.robot.tcp_pose()[0][2] > -0.005  # the table stopped it
    assert task.robot.wrench()[2] > 20.0  # and pushes back


@pytest.mark.parametrize("tool", sorted(TOOLS))
def test_every_tool_compiles_with_tcp_and_ft_sensor(tool: str) -> None:
    model = panda_spec(tool).compile()
    data = mujoco.MjData(model)
    robot = Robot(model, data)
    robot.set_joint_positions(panda_params.Q_READY)
    pos, _ = robot.tcp_pose()
    flange = data.site("ft").xpos
    assert pos[2] <= flange[2]  # the working point is below the flange when pointing down
    assert robot.has_gripper == (tool == "gripper")


def test_wrench_reads_the_external_force_in_world_frame() -> None:
    task = make_empty()
    force, torque = np.array([3.0, -2.0, 5.0]), np.array([0.1, 0.2, -0.3])
    push_tcp(task, force, torque)
    task.step()
    wrench = task.robot.wrench()
    np.testing.assert_allclose(wrench[:3], force, atol=1e-9)
    arm = task.data.site_xpos[task.robot.tcp_id] - task.data.site_xpos[task.robot.ft_site_id]
    np.testing.assert_allclose(wrench[3:], torque + np.cross(arm, force), atol=1e-9)


def test_gripper_opens_closes_and_limits_its_force() -> None:
    task = make_empty()
    robot = task.robot
    robot.set_gripper("close")
    task.step(500)
    assert robot.gripper_width() < 0.002
    robot.set_gripper(0.05)
    task.step(500)
    assert robot.gripper_width() == pytest.approx(0.05, abs=2e-3)
    with pytest.raises(ValueError, match="gripper"):
        robot.set_gripper(0.5)
    with pytest.raises(ValueError, match="gripper"):
        robot.open_gripper_now(np.nan)


def test_grasp_force_is_the_hands_70_newtons() -> None:
    import vistiff
    from vistiff.tasks.expert import run_policy

    task = vistiff.make("lift", seed=0)
    expert = task.expert()
    run_policy(task, expert, seconds=3.6, stop_on_success=False)  # grasped, not yet lifted
    # The cube's width, less the soft contacts' penetration.
    assert task.robot.gripper_width() == pytest.approx(0.05, abs=5e-3)
    squeeze = task.object_contact_force()  # both fingers, magnitudes
    assert squeeze == pytest.approx(2 * panda_params.HAND_FORCE, rel=0.1)


def test_set_joint_positions_rejects_out_of_limit_angles() -> None:
    task = make_empty()
    with pytest.raises(ValueError, match="limits"):
        task.robot.set_joint_positions(np.zeros(7))  # joint 4 must stay below -0.07 rad
