"""The load calibration: the target shift supplies the measured force; the dithered probe
reads an unmodelled payload as its weight and is not fooled by joint friction."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff import Command
from vistiff.backends import RobotState, SimBackend
from vistiff.backends.calibration import MAX_SHIFT, LoadOffset, LoadProbe, measure_load
from vistiff.backends.safety import SafetyLayer
from vistiff.errors import BackendError, InvalidArgumentError
from vistiff.tasks.mismatch import PlantMismatch

G = 9.81


def _spd(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=(6, 6))
    return a @ a.T * 200.0 + np.eye(6) * 300.0


def test_the_shifted_target_makes_the_spring_supply_the_load() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        k, f = _spd(rng), rng.normal(size=3) * 3.0
        offset = LoadOffset(f, max_shift=1.0)
        cmd = Command(position=[0.4, 0.0, 0.3], orientation=[0, 1, 0, 0], stiffness=k)
        shifted = offset.apply(cmd, np.eye(6))
        np.testing.assert_allclose(k[:3, :3] @ (shifted.position - cmd.position), f,
                                   atol=1e-10)


def test_the_shift_is_capped_and_uses_the_present_stiffness_when_none_is_commanded() -> None:
    weak = np.diag([1.0] * 3 + [10.0] * 3)
    d = LoadOffset([0.0, 0.0, 5.0]).shift(weak)
    assert np.linalg.norm(d) == pytest.approx(MAX_SHIFT)
    np.testing.assert_allclose(d / np.linalg.norm(d), [0, 0, 1])
    current = np.diag([500.0] * 3 + [30.0] * 3)
    cmd = Command(position=[0.4, 0.0, 0.3], orientation=[0, 1, 0, 0])
    moved = LoadOffset([0.0, 1.0, 0.0]).apply(cmd, current)
    np.testing.assert_allclose(moved.position - cmd.position, [0, 1 / 500, 0], atol=1e-15)


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [np.inf, 0, 0], [1, 2]])
def test_bad_forces_are_refused(bad) -> None:
    with pytest.raises(InvalidArgumentError, match="force"):
        LoadOffset(bad)
    with pytest.raises(InvalidArgumentError, match="max_shift"):
        LoadOffset([0, 0, 0], max_shift=-1.0)


def test_the_probe_reads_an_unmodelled_payload_as_its_weight() -> None:
    mass = 0.5
    with SimBackend("empty", seed=0, plant=PlantMismatch(payload_kg=mass)) as robot:
        state = robot.state()
        hold = Command(position=state.position, orientation=state.orientation,
                       stiffness=[1500.0] * 3 + [150.0] * 3)
        offset = measure_load(robot, hold)
    # The spring must lift the payload: m g upwards, nothing sideways (measured 4.99 N
    # against 4.905 N; the payload's moment at 5 cm couples in through the rotation).
    np.testing.assert_allclose(offset.force, [0.0, 0.0, mass * G], atol=0.2)


def test_dithering_frees_the_estimate_of_joint_friction() -> None:
    """Friction alone is no static load: dithered, the probe finds (nearly) none; holding
    still, it reads wherever stiction stopped the arm."""
    plant = PlantMismatch(joint_friction_nm=0.3)
    found = {}
    for dither in (0.0, 0.01):
        with SimBackend("empty", seed=0, plant=plant) as robot:
            state = robot.state()
            hold = Command(position=state.position + [0.0, 0.0, -0.02],
                           orientation=state.orientation, stiffness=[400.0] * 3 + [60.0] * 3)
            probe = LoadProbe(hold, dither=dither)
            SafetyLayer(robot).run(probe.step, 3.05)
            found[dither] = np.linalg.norm(probe.offset.force)
    assert found[0.01] < 0.3
    assert found[0.01] < found[0.0] / 3


def _state(t: float, position: np.ndarray, k: float) -> RobotState:
    return RobotState(q=np.zeros(7), dq=np.zeros(7), position=position,
                      orientation=[0, 1, 0, 0], twist=np.zeros(6), wrench=np.zeros(6),
                      stiffness=np.diag([k] * 3 + [100.0] * 3), time=t)


def _feed(probe: LoadProbe, offset_of_time, k: float = 2000.0) -> None:
    """Run ``probe`` on states whose TCP sits ``offset_of_time(t)`` (3,) m off the target
    it sent last."""
    t, target = 0.0, probe.hold.position
    while True:
        sent = probe.step(_state(t, target - offset_of_time(t), k))
        if sent is None:
            return
        t, target = t + 0.001, sent.position


def test_a_steady_reading_is_k_times_the_sag_and_an_unsteady_one_is_refused() -> None:
    hold = Command(position=[0.4, 0.0, 0.3], orientation=[0, 1, 0, 0])
    steady = LoadProbe(hold)
    _feed(steady, lambda t: np.array([0.0, 0.0, 0.003]))  # 3 mm low throughout
    # The dither's own step per tick (≤ 63 µm) averages out over whole periods.
    np.testing.assert_allclose(steady.offset.force, [0.0, 0.0, 6.0], atol=0.01)
    assert steady.offset.spread < 0.01
    # Sagging 3 mm in the first period and 1 mm in the second: 4 N apart at 2000 N/m.
    drifting = LoadProbe(hold)
    with pytest.raises(BackendError, match="unsteady"):
        _feed(drifting, lambda t: np.array([0.0, 0.0, 0.003 if t < 2.0 else 0.001]))
