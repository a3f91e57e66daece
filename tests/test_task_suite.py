"""The task suite: experts solve every task, stiffness matters physically, runs repeat."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import vistiff
from vistiff._quat import about, mul
from vistiff.frames import TOOL_DOWN
from vistiff.tasks.cut import BOARD_TOP
from vistiff.tasks.expert import move_to, run_policy

SUITE = ["press", "lift", "push", "wipe", "cut", "groove", "door", "screw"]
CI_SEEDS = [0, 1, 2]


@pytest.mark.parametrize("name", SUITE)
@pytest.mark.parametrize("seed", CI_SEEDS)
def test_expert_solves_the_task(name: str, seed: int) -> None:
    task = vistiff.make(name, seed=seed)
    metrics = run_policy(task, task.expert())
    assert metrics["success"] == 1.0, metrics
    assert metrics["time_to_success"] <= task.horizon


@pytest.mark.parametrize("name", SUITE)
def test_same_seed_same_metrics(name: str) -> None:
    def run() -> dict:
        task = vistiff.make(name, seed=11)
        return run_policy(task, task.expert(), seconds=2.0, stop_on_success=False)

    a, b = run(), run()
    for key in a:
        assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-9, nan_ok=True), key


def _scene_fingerprint(task) -> np.ndarray:
    m, d = task.model, task.data
    return np.concatenate([d.qpos, d.mocap_pos.ravel(), m.body_pos.ravel(),
                           m.dof_frictionloss, m.dof_damping, m.jnt_range.ravel()])


@pytest.mark.parametrize("name", SUITE)
def test_seeds_randomise_the_scene(name: str) -> None:
    a, b = (_scene_fingerprint(vistiff.make(name, seed=s)) for s in (0, 1))
    assert not np.array_equal(a, b)


def test_press_force_error_scales_with_stiffness() -> None:
    """A 5 mm surface-height error changes the pressing force by K·5 mm."""
    change = {}
    for k in (100.0, 1000.0):
        task = vistiff.make("press", seed=0, force=10.0)
        metrics = run_policy(task, task.expert(k_z=k), stop_on_success=False)
        assert metrics["success"] == 1.0
        before = task.window_mean_force()
        task.perturb("plate", displacement=[0.0, 0.0, 0.005])
        task.step(2500)
        change[k] = task.window_mean_force() - before
    for k, df in change.items():
        assert df == pytest.approx(k * 0.005, rel=0.15), (k, df)
    assert change[1000.0] > 5 * change[100.0]


def test_lift_sags_out_of_success_when_too_compliant() -> None:
    """The cube's weight on a 30 N/m spring sags ~6.5 cm: the same lift fails."""
    heights = {}
    for k in (30.0, 1000.0):
        task = vistiff.make("lift", seed=0)
        metrics = run_policy(task, task.expert(k_lift=k, lift=0.07), stop_on_success=False)
        heights[k] = (metrics["success"], metrics["cube_height"])
    assert heights[1000.0][0] == 1.0 and heights[30.0][0] == 0.0
    assert heights[1000.0][1] - heights[30.0][1] > 0.03


def test_groove_displacement_force_grows_with_lateral_stiffness() -> None:
    """Shifting the base part 1 cm sideways with the bolt in the groove (teleop §3.1)."""
    peak = {}
    for k in (200.0, 2000.0):
        task = vistiff.make("groove", seed=0)
        expert = task.expert(k_groove=k)
        run_policy(task, expert, seconds=6.5, stop_on_success=False)
        assert task.success()
        task.reset_metrics()
        task.perturb("base", displacement=[0.0, 0.01, 0.0], duration=0.5)
        run_policy(task, expert, seconds=1.5, stop_on_success=False)
        peak[k] = task.metrics()["peak_force"]
        assert task.in_groove()
    assert peak[2000.0] >= 3.0 * peak[200.0], peak


def test_push_lags_behind_its_target_in_proportion_to_compliance() -> None:
    """Friction on the block deflects the TCP by F/K: 10x the stiffness, ~5x less lag."""
    lag = {}
    for k in (200.0, 2000.0):
        task = vistiff.make("push", seed=0)
        expert = task.expert(k_push=k)
        errors = []
        for _ in range(700):
            task.controller.command(expert(task))
            task.step(10)
            if expert.segment == 2:  # pushing
                errors.append(np.linalg.norm(task.controller.pose_error[:2]))
        assert task.success()
        lag[k] = float(np.mean(errors))
    assert lag[200.0] > 3.0 * lag[2000.0], lag


def test_wipe_surface_rising_overloads_a_stiff_pad_only() -> None:
    """The plate rises 3 cm mid-wipe: at 2000 N/m the pad presses > 60 N and stops wiping."""
    result = {}
    for k in (300.0, 2000.0):
        task = vistiff.make("wipe", seed=0)
        expert = task.expert(k_z=k)
        for tick in range(1600):
            task.controller.command(expert(task))
            task.step(10)
            if tick == 500:
                task.perturb("surface", displacement=[0.0, 0.0, 0.03], duration=0.3)
        result[k] = task.metrics()
    assert result[300.0]["success"] == 1.0 and result[300.0]["excessive_force_time"] == 0.0
    assert result[2000.0]["excessive_force_time"] > 1.0
    assert result[2000.0]["peak_force"] > task.excessive_force
    assert result[2000.0]["wiped_fraction"] < result[300.0]["wiped_fraction"]


def test_wipe_has_enough_markers_and_a_strict_variant() -> None:
    task = vistiff.make("wipe", seed=1, strict=True)
    assert task.n_markers >= 50
    metrics = run_policy(task, task.expert())
    assert metrics["success"] == float(metrics["wiped_fraction"] == 1.0)
    with pytest.raises(ValueError, match="force_band"):
        vistiff.make("wipe", force_band=(10.0, 5.0))


def test_door_compliance_along_the_arc_lowers_the_hinge_reaction() -> None:
    """Pushing the door with a stiff sideways axis fights its arc: ~7x more lateral force."""
    lateral = {}
    for k in (100.0, 2000.0):
        task = vistiff.make("door", seed=0)
        expert = task.expert(k_follow=k)
        forces = []
        for _ in range(800):
            task.controller.command(expert(task))
            task.step(10)
            if expert.segment >= 3:  # unlatched, pushing
                forces.append(abs(task.robot.wrench()[1]))
        assert task.success()
        lateral[k] = float(np.mean(forces))
    assert lateral[2000.0] > 3.0 * lateral[100.0], lateral


def test_door_stays_shut_until_the_lever_is_pressed() -> None:
    task = vistiff.make("door", seed=0)
    task.perturb("door", force=[40.0, 0.0, 0.0], duration=0.5)  # shove it while latched
    task.step(600)
    assert task.latched and task.hinge_angle() < 0.01


def test_screw_thread_couples_turn_and_depth() -> None:
    task = vistiff.make("screw", seed=0, pitch=0.002)
    run_policy(task, task.expert(), seconds=8.0, stop_on_success=False)
    # A fully formed thread advances pitch/2π per rad, a partly formed one less, so depth ≤
    # that bound (plus the few µm the pressed thread constraint gives).
    assert 0.0 < task.depth <= 0.002 / (2 * np.pi) * task.turned + 5e-5


def test_cut_needs_stiffness_above_the_material_threshold() -> None:
    """300 N/m stalls on a 30 mm bar of threshold G_c·w = 20 N; 2000 N/m cuts through it."""
    result = {}
    for k in (300.0, 2000.0):
        task = vistiff.make("cut", seed=0, thickness=0.03, toughness=20.0 / 0.03)
        assert task.threshold == pytest.approx(20.0)
        result[k] = run_policy(task, task.expert(k_press=k))
    assert result[300.0]["success"] == 0.0 and result[300.0]["cut_fraction"] < 0.05
    assert result[2000.0]["success"] == 1.0


def test_cut_material_holds_below_threshold_and_yields_viscously_above() -> None:
    task = vistiff.make("cut", seed=0, thickness=0.03, toughness=20.0 / 0.03, viscosity=300.0)
    body = task.model.body("material").id
    for force, expected in ((19.0, 0.0), (21.0, 1.0 / 300.0 * 3.0)):
        task.reset()
        task.data.xfrc_applied[body, 2] = -force
        task.step(3000)
        assert task.depth == pytest.approx(expected, abs=2e-4)


def test_the_board_is_solid_the_severed_bar_leaves_the_blade_pressed_on_it() -> None:
    """The expert presses towards 1.5 cm under the board at 2000 N/m: once through, the
    blade rests on the board (its edge within 2 mm of the surface) and the F/T sensor
    reads K times the gap between the edge and the target."""
    task = vistiff.make("cut", seed=0, thickness=0.02, toughness=5.0 / 0.02)
    run_policy(task, task.expert(k_press=2000.0), seconds=8.0, stop_on_success=False)
    z = task.data.site_xpos[task.robot.tcp_id][2]
    assert np.isfinite(task.severed_at)
    assert abs(z - BOARD_TOP) < 0.002
    assert task.robot.wrench()[2] == pytest.approx(2000.0 * (z - (BOARD_TOP - 0.015)), rel=0.05)


def test_the_default_bars_cut_at_thresholds_in_the_papers_force_range() -> None:
    from vistiff.tasks.cut import THRESHOLD, VISCOSITY

    bars = [vistiff.make("cut", seed=s) for s in range(20)]
    thr = np.array([b.threshold for b in bars])
    assert np.all((thr >= THRESHOLD[0]) & (thr <= THRESHOLD[1])) and np.ptp(thr) > 3.0
    np.testing.assert_allclose(thr, [b.toughness * b.thickness for b in bars])
    assert all(VISCOSITY[0] <= b.viscosity <= VISCOSITY[1] for b in bars)


def test_the_obstacle_force_is_what_the_tool_feels_and_it_parks_on_reset() -> None:
    """Pressed 2 cm into the box at 1000 N/m, the net contact force on the obstacle equals
    the F/T sensor's force and K times the TCP's shortfall; a reset parks it again."""
    from vistiff.tasks.cut import OBSTACLE_HALF

    task = vistiff.make("cut", seed=0)
    p = task.data.site_xpos[task.robot.tcp_id].copy()
    task.place_obstacle(p - [0.0, 0.0, 0.05 + OBSTACLE_HALF])
    move_to(task, p - [0.0, 0.0, 0.07], TOOL_DOWN, np.array([1000.0] * 3 + [50.0] * 3), 1.0)
    task.step(1000)
    shortfall = task.data.site_xpos[task.robot.tcp_id][2] - (p[2] - 0.07)
    assert task.obstacle_force() == pytest.approx(np.linalg.norm(task.robot.wrench()[:3]),
                                                  rel=1e-6)
    assert task.obstacle_force() == pytest.approx(1000.0 * shortfall, rel=0.05)
    task.reset()
    task.step(10)
    assert task.obstacle_force() == 0.0
    with pytest.raises(ValueError, match="center"):
        task.place_obstacle(np.array([0.5, np.nan, 0.2]))


_PRESS_K = np.array([2500.0] * 3 + [200.0] * 3)


def _press_on_the_bar(tool: str, quat: np.ndarray, offset: np.ndarray) -> tuple:
    """Press ``tool`` (orientation ``quat``) towards 3 cm under the top of a 60 mm bar at
    2500 N/m, the TCP ``offset`` (3,) m from the cut's middle. Returns the task and how far
    the TCP stopped short of its target after 1 s of pressing (m)."""
    task = vistiff.make("cut", seed=0, thickness=0.06, toughness=200.0, tool=tool)
    above = np.array([*task.cut_xy, BOARD_TOP + task.thickness]) + offset
    for dz in (0.06, -0.03):
        move_to(task, above + [0.0, 0.0, dz], quat, _PRESS_K, seconds=2.0)
    task.step(1000)
    short = task.data.site_xpos[task.robot.tcp_id][2] - (above[2] - 0.03)
    return task, float(short)


def _touching(task, prefix: str) -> set[str]:
    """Names of the geoms starting with ``prefix`` in contact, and what they touch."""
    m, d = task.model, task.data
    mujoco.mj_forward(m, d)
    pairs = [(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[:d.ncon]]
    return {b for a, b in pairs if a.startswith(prefix)} | {
        a for a, b in pairs if b.startswith(prefix)}


def test_the_knife_edge_cuts_the_bar_pressed_to_its_threshold() -> None:
    """The edge pressed 3 cm deep at K = 2500 N/m cuts until K·(remaining) = G_c·w: the
    depth reached is 3 cm − threshold/K (quasi-static), and the edge is at that depth."""
    task, short = _press_on_the_bar("knife", TOOL_DOWN, np.zeros(3))
    expected = 0.03 - task.threshold / 2500.0
    assert task.depth == pytest.approx(expected, abs=1.5e-3)
    assert short == pytest.approx(0.03 - task.depth, abs=1e-3)
    assert _touching(task, "edge") == {"cut_front"}


def _flat_blade() -> tuple[np.ndarray, np.ndarray]:
    """The knife turned flat (blade plane horizontal, long axis across the kerf), tipped
    0.2 rad so that the handle rises clear of the bar, and the TCP (the edge's middle) 4 cm
    off the cut's middle, beside the bar: the flat's underside lies across the bar."""
    flat = mul(about("z", np.pi / 2), mul(about("x", np.pi / 2), TOOL_DOWN))
    return mul(about("y", -0.2), flat), np.array([-0.04, 0.0, 0.0])


@pytest.mark.parametrize(("tool", "geoms"), [("flat of the blade", "blade"), ("pad", "pad_"),
                                             ("gripper", "finger_")])
def test_only_the_edge_cuts_blunt_contacts_are_held_by_the_stock(tool: str, geoms: str) -> None:
    """The flat of the blade, the wiping pad and the gripper pressed towards 3 cm into the
    bar at 2500 N/m (≈ 75 N, six times the 12 N the edge needs) rest on the stock, stop
    more than 2 cm short, and leave the cut depth at zero."""
    if tool == "flat of the blade":
        task, short = _press_on_the_bar("knife", *_flat_blade())
    else:
        task, short = _press_on_the_bar(tool, TOOL_DOWN, np.zeros(3))
    assert task.threshold == pytest.approx(12.0)
    assert task.depth < 1e-5
    assert short > 0.02, short
    assert _touching(task, geoms) & {"stock_-1", "stock_+1"}


@pytest.mark.parametrize(
    ("name", "option", "value"),
    [("press", "force", -1.0), ("press", "force", 100.0), ("press", "plate_height", np.nan),
     ("cut", "thickness", -0.01), ("cut", "toughness", 0.0), ("cut", "viscosity", np.inf),
     ("cut", "toughness", np.nan),
     ("groove", "clearance", 0.05), ("door", "friction", -0.5), ("screw", "pitch", 0.1),
     ("screw", "target_depth", 0.0), ("screw", "head_yaw", 2.0)],
)
def test_invalid_task_options_name_the_option(name: str, option: str, value: float) -> None:
    with pytest.raises(ValueError, match=option):
        vistiff.make(name, **{option: value})


def test_unknown_option_is_rejected() -> None:
    with pytest.raises(ValueError, match="thickness"):
        vistiff.make("lift", thickness=0.02)


def test_perturb_validates_its_arguments() -> None:
    task = vistiff.make("press", seed=0)
    with pytest.raises(ValueError, match="body"):
        task.perturb("nothing", displacement=[0, 0, 0.01])
    with pytest.raises(ValueError, match="displacement"):
        task.perturb("plate", displacement=[0, np.nan, 0])
    with pytest.raises(ValueError, match="needs"):
        task.perturb("plate")


def test_perturb_pushes_a_free_body_for_its_duration() -> None:
    task = vistiff.make("lift", seed=0)
    start = task.data.body("cube").xpos.copy()
    task.perturb("cube", force=[4.0, 0.0, 0.0], duration=0.2)
    task.step(200)
    assert not np.any(task.data.xfrc_applied)  # released after 0.2 s
    task.step(300)
    assert task.data.body("cube").xpos[0] > start[0] + 0.01


@pytest.mark.parametrize("name", SUITE)
def test_reset_on_a_used_task_and_expert_repeats_a_fresh_episode(name: str) -> None:
    fresh = vistiff.make(name, seed=11)
    expected = run_policy(fresh, fresh.expert(), seconds=2.0, stop_on_success=False)
    task = vistiff.make(name, seed=4)
    expert = task.expert()
    expert(task)  # used at t = 0 only: a reset at the same clock must still re-plan
    run_policy(task, expert, seconds=1.0, stop_on_success=False)
    task.reset(seed=11)
    again = run_policy(task, expert, seconds=2.0, stop_on_success=False)
    for key in expected:
        assert again[key] == pytest.approx(expected[key], rel=1e-9, abs=1e-9, nan_ok=True), key


def test_press_overshooting_the_reference_is_no_hold() -> None:
    """A hard press (≈45 N on a 10 N reference) crosses the reference on the way: no success."""
    task = vistiff.make("press", seed=0, force=10.0)
    metrics = run_policy(task, task.expert(force=45.0), stop_on_success=True)
    assert metrics["success"] == 0.0
    assert metrics["window_mean_force"] > 30.0


def test_groove_must_be_entered_at_its_open_end() -> None:
    from vistiff.frames import TOOL_DOWN as DOWN
    from vistiff.tasks.expert import ScriptedExpert, Segment
    from vistiff.tasks.groove import FLOOR_TOP, WALL_TOP

    task = vistiff.make("groove", seed=0)

    def straight_down(t):
        end = t.fixation_point()
        return [Segment(pos=[end[0], end[1], WALL_TOP + 0.03], quat=DOWN, duration=1.5),
                Segment(pos=[end[0], end[1], FLOOR_TOP + 0.006], duration=1.5)]

    metrics = run_policy(task, ScriptedExpert(straight_down), seconds=4.0)
    assert metrics["distance_to_fixation"] < 0.005 and task.in_groove()
    assert metrics["success"] == 0.0


@pytest.mark.parametrize("speed", [0.6, 1.2])
def test_push_needs_the_block_at_rest_in_the_target(speed: float) -> None:
    """Launched from the target's centre, the block slides v²/(2μg) (Coulomb friction with
    MuJoCo's max-combined μ) and succeeds only if it comes to rest within the tolerance."""
    import mujoco

    task = vistiff.make("push", seed=0)
    m = task.model
    adr, dof = (m.jnt_qposadr[m.joint("block").id], m.jnt_dofadr[m.joint("block").id])
    task.data.qpos[adr:adr + 2] = task.goal_pos()[:2]
    task.data.qvel[dof:dof + 3] = [speed, 0.0, 0.0]  # sliding through
    mujoco.mj_forward(m, task.data)
    assert not task.success()
    mu = max(m.geom("block").friction[0], m.geom("table").friction[0])
    slide = speed ** 2 / (2 * mu * 9.81)
    start = task.block_pos()
    task.step(1500)
    assert np.linalg.norm(task.data.qvel[dof:dof + 3]) < 1e-3  # at rest
    assert np.linalg.norm((task.block_pos() - start)[:2]) == pytest.approx(slide, rel=0.05)
    assert task.success() == (slide < task.tolerance)


def test_force_perturbation_needs_a_movable_body() -> None:
    task = vistiff.make("press", seed=0)
    with pytest.raises(ValueError, match="fixed"):
        task.perturb("plate", force=[0.0, 0.0, -50.0])  # mocap
    with pytest.raises(ValueError, match="fixed"):
        vistiff.make("door").perturb("door_frame", force=[10.0, 0.0, 0.0])  # static


def test_step_hooks_can_be_removed() -> None:
    task = vistiff.make("lift", seed=0)
    calls = []

    def hook(t):
        calls.append(t.time)

    task.add_step_hook(hook)
    task.step(3)
    task.remove_step_hook(hook)
    task.step(3)
    assert len(calls) == 3
    with pytest.raises(ValueError, match="hook"):
        task.remove_step_hook(hook)
