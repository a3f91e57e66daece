"""vistiff.rl.forces: each compliance metric against a hand-computed case, on synthetic
traces and on scripted physics with a known force."""

from __future__ import annotations

import numpy as np
import pytest

import vistiff
from vistiff.rl import forces as fx
from vistiff.rl.pamdp import make_env
from vistiff.rl.spec import make_task


def _trace(ft_peak=None, ft=None, tool_object=None, unintended=None, touching=None,
           held=None, dt=0.01) -> fx.ForceTrace:
    n = len(next(v for v in (ft_peak, ft, tool_object, unintended, touching, held)
                 if v is not None))
    z = np.zeros(n)
    return fx.ForceTrace(dt, np.arange(n) * dt,
                         z if ft_peak is None else np.asarray(ft_peak, float),
                         np.zeros((n, 3)) if ft is None else np.asarray(ft, float),
                         z if tool_object is None else np.asarray(tool_object, float),
                         z if unintended is None else np.asarray(unintended, float),
                         np.zeros(n, bool) if touching is None else np.asarray(touching),
                         np.zeros(n, bool) if held is None else np.asarray(held))


def test_contact_onsets_rearm_only_below_the_release_force():
    # 6 N starts a contact; 3 and 2 N keep it (above 1 N); 0.5 N ends it; 7 N is a new one.
    f = [0, 0, 6, 20, 8, 3, 2, 0.5, 7, 1]
    assert fx.contact_onsets(f).tolist() == [2, 8]


def test_impact_is_the_peak_within_50_ms_of_each_onset():
    f = [0, 0, 6, 20, 8, 3, 2, 30, 0.5, 7, 1]
    # Onset 2: samples 2..6 (50 ms at 10 ms) -> 20 N; the 30 N at sample 7 is 50 ms later.
    # Onset 9: samples 9..10 -> 7 N.
    assert fx.impact_forces(f, 0.01).tolist() == [20.0, 7.0]
    m = fx.episode_metrics(_trace(ft_peak=f), fx.ObjectNeed("none"))
    assert m["impact_force"] == 20.0 and m["impacts"] == 2


def test_no_onset_is_no_impact():
    m = fx.episode_metrics(_trace(ft_peak=[0.0, 4.9, 2.0]), fx.ObjectNeed("none"))
    assert m["impact_force"] == 0.0 and m["impacts"] == 0


def test_unintended_contact_summary():
    s = fx.unintended_summary(np.array([0.0, 2.0, 0.0, 4.0]), 0.01)
    assert s == {"peak_unintended_force": 4.0, "mean_unintended_force": 1.5,
                 "unintended_contact_time": pytest.approx(0.02)}


def test_lift_excess_removes_the_weight_only_while_held():
    w = 2.0
    ft = [[0, 0, -2.0], [3.0, 0, -2.0], [0, 0, -2.0], [9.0, 9.0, 9.0]]
    t = _trace(ft=ft, touching=[True, True, True, False], held=[True, True, False, False])
    # held: |(0,0,0)| = 0 and |(3,0,0)| = 3; touching, not held: |(0,0,-2)| = 2; the last
    # sample does not touch the cube and does not count.
    assert fx.excess_forces(t, fx.ObjectNeed("weight", w)).tolist() == [0.0, 3.0, 2.0]
    s = fx.excess_summary(t, fx.ObjectNeed("weight", w))
    assert s == {"peak_excess_force": 3.0, "mean_excess_force": pytest.approx(5 / 3)}


def test_push_and_wipe_excess_count_above_the_needed_force():
    t = _trace(tool_object=[1.0, 5.0, 9.0], ft=[[0, 0, 1.0], [0, 0, 12.0], [0, 0, 50.0]],
               touching=[True, True, False])
    push = fx.excess_forces(t, fx.ObjectNeed("above", 3.0, "tool_object"))
    wipe = fx.excess_forces(t, fx.ObjectNeed("above", 2.0, "ft_z"))
    assert push.tolist() == [0.0, 2.0] and wipe.tolist() == [0.0, 10.0]
    nothing = fx.excess_summary(t, fx.ObjectNeed("none"))
    assert all(np.isnan(v) for v in nothing.values())


def test_window_metrics_cover_the_second_after_the_onset():
    f = [0, 0, 0, 6, 10, 2, 0, 0, 40, 0]
    t = _trace(ft_peak=f, unintended=[0, 0, 0, 0, 3, 0, 0, 0, 0, 0], dt=0.1)
    w = fx.window_metrics(t, fx.ObjectNeed("none"), onset_time=0.3, length=0.3)
    # Samples 3, 4, 5: the 40 N at sample 8 is outside; the impact window there is 1
    # sample (50 ms rounds to 0 samples of 100 ms, at least 1).
    assert w["disturbed_peak_force"] == 10.0 and w["disturbed_impact_force"] == 6.0
    assert w["disturbed_peak_unintended_force"] == 3.0
    assert all(np.isnan(v) for v in fx.window_metrics(t, fx.ObjectNeed("none"), None)
               .values())


def test_a_contact_under_way_when_the_window_opens_is_no_impact():
    # Pressing at 8 N from sample 1 on; the window opens at sample 3, inside that contact,
    # and a new contact starts at sample 7 after a release at 5.
    f = [0, 8, 8, 8, 8, 0.5, 0, 9, 3, 0]
    t = _trace(ft_peak=f, dt=0.1)
    w = fx.window_metrics(t, fx.ObjectNeed("none"), onset_time=0.3, length=0.7)
    assert w["disturbed_impacts"] == 1.0 and w["disturbed_impact_force"] == 9.0
    assert fx.armed_after(np.array(f[:3])) is False and fx.armed_after(np.array(f[:6]))
    assert fx.armed_after(np.array([0.0, 0.0]))


def test_the_needed_forces_come_from_the_models():
    g = 9.81
    assert fx.object_need(make_task("lift")).force == pytest.approx(0.2 * g)
    # Block 0.4 against the table's 1.0: MuJoCo takes the larger.
    assert fx.object_need(make_task("push")).force == pytest.approx(1.0 * 0.3 * g)
    assert fx.object_need(make_task("wipe")) == fx.ObjectNeed("above", 2.0, "ft_z")
    assert fx.object_need(make_task("door")).kind == "none"


def test_the_probe_sees_a_known_push_at_every_physics_step_and_keeps_the_meter():
    task = vistiff.make("lift", seed=0)
    probe = fx.ForceProbe(task)
    hand = task.model.body(int(task.model.site_bodyid[task.robot.tcp_id])).name
    for _ in range(3):
        task.step(10)
        probe.sample()
    task.perturb(hand, force=np.array([12.0, 0.0, 0.0]), duration=0.05)
    for _ in range(8):
        task.step(10)
        probe.sample()
    tr = probe.trace()
    # The applied force reaches the F/T sensor exactly (cfrc_ext holds xfrc_applied).
    assert tr.ft_peak[:3].max() < 0.5
    assert tr.ft_peak[3:8] == pytest.approx(np.full(5, 12.0), rel=1e-6)
    assert tr.ft_peak[9:].max() < 0.5
    assert fx.impact_forces(tr.ft_peak, tr.dt).tolist() == pytest.approx([12.0])
    # Taking window peaks leaves the episode meter's peak as it was.
    assert task.metrics()["peak_force"] == pytest.approx(tr.ft_peak.max())


def test_an_obstacle_pressed_by_the_hand_is_unintended_contact_of_k_times_depth():
    from vistiff.rl.disturb import with_obstacle

    env = with_obstacle(make_env("lift"))
    env.reset(seed=0)
    task, half = env.task, 0.04
    task.robot.set_gripper("close")  # open, the fingers would straddle the box
    task.step(500)
    tcp, quat = task.robot.tcp_pose()
    top = tcp[2] - 0.1
    assert _place_obstacle(task, tcp + [0.0, 0.0, -0.1 - half], half)
    k, target = 300.0, top - 0.04
    probe = fx.ForceProbe(task)
    task.controller.set_stiffness(np.array([2000.0, 2000.0, k, 150.0, 150.0, 150.0]))
    task.controller.set_target(np.array([tcp[0], tcp[1], target]), quat)
    for _ in range(300):
        task.step(10)
        probe.sample()
    tr = probe.trace()
    # At rest on the box the impedance pushes K·(z − z_target) through a contact that is
    # not the tool on the cube.
    pushed = k * (task.robot.tcp_pose()[0][2] - target)
    assert pushed > 5.0
    assert tr.tool_object[-50:].max() == 0.0
    assert tr.unintended[-50:].mean() == pytest.approx(pushed, rel=0.1)
    assert fx.unintended_summary(tr.unintended, tr.dt)["unintended_contact_time"] > 1.0


def _place_obstacle(task, centre, half) -> bool:
    from vistiff.rl.disturb import _place

    return _place(task, np.asarray(centre, float), half)
