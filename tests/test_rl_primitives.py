"""Impedance primitives in the simulator, and the primitive (PAMDP) environment."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vistiff
from vistiff.envs import primitive_env_id
from vistiff.rl import primitives, spec
from vistiff.rl.pamdp import TASKS, make_env
from vistiff.rl.primitives import MAX_PUSH, NAMES, ImpedancePrimitives, make_task


@pytest.fixture(scope="module")
def lift():
    return make_task("lift", seed=0)


def _u(lib: ImpedancePrimitives, pos: np.ndarray) -> np.ndarray:
    """Parameters in [−1, 1] of a workspace position."""
    return 2.0 * (np.asarray(pos) - lib.low) / (lib.high - lib.low) - 1.0


def _ku(lib: ImpedancePrimitives, k: float) -> np.ndarray:
    return np.full(3, 2.0 * (k - lib.k_min) / (lib.k_max - lib.k_min) - 1.0)


def test_reach_arrives_within_tolerance_and_passes_stiffness_unchanged(lift) -> None:
    lift.reset(seed=0)
    lib = ImpedancePrimitives(lift, adaptive=False)
    goal = np.array([0.50, 0.06, 0.15])  # 0.25 m from the home pose
    res = lib.execute("reach", np.concatenate((_u(lib, goal), _ku(lib, 300.0))))
    assert res.success
    assert np.linalg.norm(lift.robot.tcp_pose()[0] - goal) <= lib.tolerance
    assert res.atomic_steps <= 30
    # The policy's stiffness reaches the controller as it is, every step.
    np.testing.assert_allclose(res.stiffness, 300.0, rtol=1e-12)
    np.testing.assert_allclose(np.diag(lift.controller.stiffness)[:3], 300.0, rtol=1e-12)
    np.testing.assert_allclose(np.diag(lift.controller.stiffness)[3:], 150.0)


def test_adaptive_stiffness_rescues_a_too_compliant_reach(lift) -> None:
    results = {}
    for adaptive in (False, True):
        lift.reset(seed=0)
        lib = ImpedancePrimitives(lift, adaptive=adaptive)
        goal = np.array([0.45, 0.10, 0.20])
        results[adaptive] = lib.execute("reach", np.concatenate((_u(lib, goal),
                                                                 _ku(lib, 30.0))))
    assert not results[False].success  # 30 N/m cannot finish the move within 30 steps
    assert results[True].success
    k = results[True].stiffness
    assert k[0].max() == pytest.approx(30.0) and k.max() > 150.0  # grew from the policy's


def test_grasp_picks_the_cube_and_reach_lifts_it(lift) -> None:
    lift.reset(seed=3)
    lib = ImpedancePrimitives(lift, adaptive=False)
    c = lift.cube_pos()
    grasp = lib.execute("grasp", np.concatenate((_u(lib, c), [2 * lift.cube_yaw / np.pi],
                                                 _ku(lib, 400.0))))
    assert grasp.success and lift.grasped()
    assert lib.affordance("grasp", np.concatenate((_u(lib, c), [0.0], _ku(lib, 0.0)))) \
        == pytest.approx(1.0)
    up = lib.execute("reach", np.concatenate((_u(lib, c + [0, 0, 0.1]), _ku(lib, 400.0))))
    assert up.success and lift.success()


def test_push_moves_the_block() -> None:
    task = make_task("push", seed=1)
    lib = ImpedancePrimitives(task, adaptive=False)
    b, g = task.block_pos(), task.goal_pos()
    d = (g - b)[:2] / np.linalg.norm((g - b)[:2])
    start = np.array([*(b[:2] - 0.06 * d), 0.02])
    delta = np.array([*(0.12 * d), 0.0]) / MAX_PUSH
    res = lib.execute("push", np.concatenate((_u(lib, start), delta, _ku(lib, 400.0))))
    moved = (task.block_pos() - b)[:2] @ d
    assert res.success
    assert moved > 0.04


def test_static_mode_has_no_stiffness_parameters(lift) -> None:
    lift.reset(seed=0)
    lib = ImpedancePrimitives(lift, variable_stiffness=False, adaptive=False,
                              static_stiffness=250.0)
    assert lib.param_dims == {"reach": 3, "grasp": 4, "push": 6, "atomic": 5, "open": 0,
                              "close": 0}
    res = lib.execute("reach", _u(lib, [0.5, 0.0, 0.2]))
    np.testing.assert_allclose(res.stiffness, 250.0)
    # MAPLE's affordance is position-only: at the cube it is 1 however stiff.
    assert lib.affordance("grasp", np.concatenate((_u(lib, lift.cube_pos()), [0.0]))) == 1.0


def test_affordances_follow_the_formulas(lift) -> None:
    lift.reset(seed=0)
    lib = ImpedancePrimitives(lift, adaptive=False)
    c = lift.cube_pos()
    far = c + [0.0, 0.0, 0.1]  # 10 cm above: 8 cm past the 2 cm threshold on z
    a_pos = 1.0 - np.tanh(10.0 * 0.08)
    half = np.zeros(3)  # mid-range stiffness: stiffness affordance 0.5
    assert lib.affordance("reach", np.concatenate((_u(lib, far), half))) == \
        pytest.approx(np.sqrt(a_pos * 0.5), rel=1e-9)
    assert lib.affordance("atomic", np.ones(8)) == 1.0
    assert lib.affordance("open", np.zeros(0)) == 1.0
    assert lib.affordance("reach", np.concatenate((_u(lib, c), np.ones(3)))) == 0.0
    # lift names no keypoints for push: nothing to push, afforded nowhere.
    assert lib.affordance("push", np.concatenate((_u(lib, c), np.zeros(3), -np.ones(3)))) == 0.0
    # The ablation without coupling scores position only, whatever the stiffness.
    plain = ImpedancePrimitives(lift, adaptive=False, coupled_affordance=False)
    assert plain.affordance("reach", np.concatenate((_u(plain, far), half))) == \
        pytest.approx(a_pos, rel=1e-9)
    assert plain.affordance("reach", np.concatenate((_u(plain, c), np.ones(3)))) == 1.0


def test_gripper_primitives_keep_the_commanded_stiffness(lift) -> None:
    lift.reset(seed=0)
    lib = ImpedancePrimitives(lift, adaptive=False)  # the reset commands the top, 400 N/m
    lib.execute("open", np.zeros(0))
    lib.execute("close", np.zeros(0))
    np.testing.assert_allclose(np.diag(lift.controller.stiffness)[:3], 400.0)
    # the filter heads there (before the fix it stayed at the default 1000 N/m)
    np.testing.assert_allclose(np.diag(lift.controller.active_stiffness)[:3], 400.0, rtol=0.1)


def test_gripperless_tools_get_no_gripper_primitives() -> None:
    lib = ImpedancePrimitives(make_task("wipe", seed=0))
    assert lib.names == ("reach", "push", "atomic")
    with pytest.raises(ValueError, match="primitive"):
        lib.execute("grasp", np.zeros(7))


def test_bad_primitive_input_is_rejected(lift) -> None:
    lib = ImpedancePrimitives(lift)
    with pytest.raises(ValueError, match="primitive"):
        lib.execute("fly", np.zeros(3))
    with pytest.raises(ValueError, match="params"):
        lib.execute("reach", np.zeros(4))
    with pytest.raises(ValueError, match="params"):
        lib.execute("reach", np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="adaptive"):
        ImpedancePrimitives(lift, variable_stiffness=False, adaptive=True)
    with pytest.raises(ValueError, match="primitive spec"):
        ImpedancePrimitives(vistiff.make("press", seed=0))
    with pytest.raises(ValueError, match="static_stiffness"):
        ImpedancePrimitives(lift, variable_stiffness=False, adaptive=False,
                            static_stiffness=900.0)


@pytest.mark.parametrize("task", ["lift", "door", "push", "wipe"])
def test_primitive_env_passes_check_env(task: str) -> None:
    env = gym.make(primitive_env_id(task), seed=0).unwrapped
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env, skip_render_check=True)


def test_primitive_env_reward_budget_and_logging() -> None:
    env = make_env("lift", seed=0)
    assert env.budget == 150 and make_env("wipe", seed=0).budget == 300
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    total_steps, done = 0, False
    while not done:
        k = int(rng.integers(len(env.names)))
        params = rng.uniform(-1, 1, env.max_params)
        name, own = env.split_action((k, params))
        score = env.library.affordance(name, own)
        _, r, term, trunc, info = env.step((k, params))
        total_steps += info["atomic_steps"]
        assert info["primitive"] == name and info["affordance"] == pytest.approx(score)
        assert r <= 2.0 * info["atomic_steps"] - 15.0 * (1.0 - score) + 1e-9
        assert r >= -15.0 * (1.0 - score) - 1e-9
        done = term or trunc
    assert total_steps == env.steps == 150 and trunc and not term
    assert len(env.episode_log) >= 1
    with pytest.raises(ValueError, match="budget"):
        env.step((0, np.zeros(env.max_params)))


def test_primitive_env_is_deterministic_per_seed() -> None:
    env = make_env("push", seed=0)
    actions = [(int(k), np.random.default_rng(k).uniform(-1, 1, env.max_params))
               for k in (2, 0, 3, 2)]

    def rollout(seed: int) -> list[float]:
        env.reset(seed=seed)
        return [env.step(a)[1] for a in actions]

    first = rollout(4)
    rollout(8)
    assert rollout(4) == first


def test_primitive_env_rejects_bad_actions_and_options() -> None:
    env = make_env("lift", seed=0)
    env.reset()
    with pytest.raises(ValueError, match="primitive index"):
        env.step((9, np.zeros(env.max_params)))
    with pytest.raises(ValueError, match="params"):
        env.step((0, np.zeros(3)))
    with pytest.raises(ValueError, match="params"):
        env.step((0, np.full(env.max_params, np.inf)))
    with pytest.raises(ValueError, match="method"):
        make_env("lift", method="ppo")
    with pytest.raises(ValueError, match="adaptive"):
        make_env("lift", method="maple", adaptive=True)
    with pytest.raises(KeyError, match="task"):
        make_env("groove")
    with pytest.raises(ValueError, match="budget"):
        make_env("lift", budget=0)


def test_specs_name_the_primitive_tasks_once() -> None:
    assert TASKS == spec.TASKS == tuple(spec.SPECS) == ("lift", "door", "push", "wipe")
    registered = {i for i in gym.registry if i.endswith("Primitives-v0")}
    assert registered == {primitive_env_id(t) for t in TASKS}
    # The budget counts atomic steps, which TimeLimit cannot: no max_episode_steps.
    assert all(gym.spec(i).max_episode_steps is None for i in registered)
    assert primitives.make_task is spec.make_task  # the old import path
    with pytest.raises(KeyError, match="lift"):
        spec.spec_for("press")
    good = spec.SPECS["lift"]
    for field, bad in (("workspace_low", (0.7, 0.0, 0.0)), ("affordance_threshold", -0.01),
                       ("keypoints", None), ("episode_budget", 0),
                       ("workspace_high", (1.0, np.nan, 1.0))):
        with pytest.raises(ValueError, match=field.split("_")[0]):
            dataclasses.replace(good, **{field: bad})


def test_keypoints_come_from_the_tasks_public_state() -> None:
    lift = make_task("lift", seed=4)
    kp = spec.SPECS["lift"].keypoints(lift)
    assert set(kp) == {"reach", "grasp"}
    np.testing.assert_array_equal(kp["grasp"], [lift.cube_pos()])
    door = make_task("door", seed=4)
    kp = spec.SPECS["door"].keypoints(door)
    np.testing.assert_array_equal(kp["push"], [door.lever_point(0.03), door.lever_point(0.07)])
    wipe = make_task("wipe", seed=4)
    wipe.wiped[:5] = True  # five markers already clean: only the others are afforded
    kp = spec.SPECS["wipe"].keypoints(wipe)
    np.testing.assert_array_equal(kp["reach"], wipe.marker_positions()[5:])
    assert spec.SPECS["wipe"].episode_budget == 300 and spec.SPECS["lift"].episode_budget == 150


def test_workspace_mapping_matches_the_spec_box(lift) -> None:
    lib = ImpedancePrimitives(lift)
    low, high = (np.array(v) for v in (spec.SPECS["lift"].workspace_low,
                                         spec.SPECS["lift"].workspace_high))
    np.testing.assert_allclose(lib.position(np.array([-1.0, 0.0, 1.0])),
                               [low[0], (low[1] + high[1]) / 2, high[2]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(lib.stiffness_of("reach", np.array([0, 0, 0, -1.0, 0.0, 1.0])),
                               [0.0, 200.0, 400.0])


def test_every_primitive_runs_and_a_stopped_call_reports_it(lift) -> None:
    lift.reset(seed=0)
    lib = ImpedancePrimitives(lift, adaptive=False)
    for name in NAMES:
        res = lib.execute(name, np.zeros(lib.param_dims[name]))
        assert res.name == name and 1 <= res.atomic_steps <= sum(primitives.BUDGETS[name])
    calls = []
    res = lib.execute("reach", np.zeros(6), on_step=lambda: calls.append(1) or True)
    assert res.stopped and res.atomic_steps == len(calls) == 1
    # The next call starts afresh: nothing of the stopped one carries over.
    res = lib.execute("open", np.zeros(0))
    assert not res.stopped and res.atomic_steps == primitives.BUDGETS["open"][0]


def test_primitive_env_reward_terms_sum_to_the_reward() -> None:
    env = make_env("push", seed=0)
    env.reset(seed=3)
    task, execute = env.task, env.library.execute
    seen: list[tuple[float, float]] = []

    def recording_execute(name, params, on_step):
        def step() -> bool:
            seen.append((float(np.clip(task.progress(), 0.0, 1.0)), float(task.success())))
            return on_step()
        return execute(name, params, step)

    env.library.execute = recording_execute
    rng = np.random.default_rng(5)
    for _ in range(4):
        seen.clear()
        action = (int(rng.integers(len(env.names))), rng.uniform(-1, 1, env.max_params))
        _, r, _, _, info = env.step(action)
        assert info["reward_progress"] == pytest.approx(sum(p for p, _ in seen), rel=1e-12)
        assert info["reward_success"] == sum(s for _, s in seen)
        assert info["reward_affordance_penalty"] == pytest.approx(
            -15.0 * (1.0 - info["affordance"]), rel=1e-12)
        assert r == (info["reward_progress"] + info["reward_success"]
                     + info["reward_affordance_penalty"])


def test_termination_on_success_pays_for_the_budget_left() -> None:
    """The oracle lifts the cube: the call that lifts it ends the episode, with 2 per atomic
    step left (progress 1 + success 1, what holding it would earn); without the option the
    same call leaves the episode running; with potential shaping nothing is left to pay."""
    from vistiff.rl.oracle import PrimitiveOracle

    for terminate, shaping in ((True, None), (False, None), (True, 50.0)):
        env = make_env("lift", seed=0, terminate_on_success=terminate,
                       potential_shaping=shaping)
        oracle = PrimitiveOracle(env)
        obs, _ = env.reset(seed=4)
        while True:
            _, r, term, trunc, info = env.step(oracle(obs))
            if env.task.success() or trunc:
                break
        assert env.task.success() and term == terminate and not trunc
        left = 150 - env.steps
        # With potential shaping holding earns nothing, so ending early costs nothing.
        held = 2.0 if shaping is None else 0.0
        assert left > 0 and info["reward_hold_bonus"] == (held * left if terminate else 0.0)
        assert r == pytest.approx(info["reward_progress"] + info["reward_success"]
                                  + info["reward_affordance_penalty"]
                                  + info["reward_hold_bonus"], rel=1e-12)
    env = make_env("lift", seed=0, terminate_on_success=True)
    env.reset(seed=4)
    env.terminated = True
    with pytest.raises(ValueError, match="reset"):
        env.step((0, np.zeros(env.max_params)))
    with pytest.raises(ValueError, match="terminate_on_success"):
        make_env("lift", terminate_on_success=1)


def test_a_success_bonus_is_paid_once_by_the_call_that_ends_on_success() -> None:
    """The oracle's lift, played twice from one seed: with the bonus, its return is the
    plain run's plus the bonus, all of it on the last call."""
    from vistiff.rl.oracle import PrimitiveOracle

    returns, last = [], []
    for bonus in (0.0, 50.0):
        env = make_env("lift", seed=0, terminate_on_success=True, potential_shaping=50.0,
                       success_bonus=bonus)
        oracle, (obs, _), ret, done = PrimitiveOracle(env), env.reset(seed=4), 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(oracle(obs))
            ret, done = ret + r, term or trunc
            assert info["reward_success_bonus"] == (bonus if term else 0.0)
        assert term and r == pytest.approx(sum(v for k, v in info.items()
                                               if k.startswith("reward_")), rel=1e-12)
        returns.append(ret)
        last.append(info["reward_success_bonus"])
    assert returns[1] == pytest.approx(returns[0] + 50.0, rel=1e-9) and last == [0.0, 50.0]
    with pytest.raises(ValueError, match="terminate_on_success"):
        make_env("lift", success_bonus=10.0)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="success_bonus"):
            make_env("lift", terminate_on_success=True, success_bonus=bad)


def test_potential_shaping_pays_the_change_of_progress_not_its_sum() -> None:
    """With a weight W the progress term is W · (progress after − before), read from the
    task around each call; a hand that only holds still earns nothing."""
    env = make_env("lift", seed=0, potential_shaping=50.0, budget=1000)
    env.reset(seed=5)
    rng = np.random.default_rng(2)
    for _ in range(5):
        before = float(np.clip(env.task.progress(), 0.0, 1.0))
        action = (int(rng.integers(len(env.names))), rng.uniform(-1, 1, env.max_params))
        _, r, _, _, info = env.step(action)
        after = float(np.clip(env.task.progress(), 0.0, 1.0))
        assert info["reward_progress"] == pytest.approx(50.0 * (after - before), abs=1e-9)
        assert r == pytest.approx(sum(info[k] for k in (
            "reward_progress", "reward_success", "reward_affordance_penalty",
            "reward_hold_bonus")), rel=1e-12)
    close = env.names.index("close")
    summed = make_env("lift", seed=0, budget=1000)
    from vistiff.rl.oracle import Call, PrimitiveOracle

    for e in (env, summed):  # the hand parked 3 cm above the cube
        e.reset(seed=5)
        e.step(PrimitiveOracle(e).encode(Call("reach", target=e.task.cube_pos() + [0, 0, 0.03])))
        for _ in range(3):  # let the arm settle
            e.step((close, np.zeros(e.max_params)))
    _, r, _, _, info = env.step((close, np.zeros(env.max_params)))
    assert abs(info["reward_progress"]) < 0.1 and abs(r) < 0.1
    assert summed.step((close, np.zeros(env.max_params)))[4]["reward_progress"] > 1.0
    with pytest.raises(ValueError, match="potential_shaping"):
        make_env("lift", potential_shaping=float("nan"))
