"""DMPs and variability-based stiffness against their defining properties."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff.skills import DiscreteDMP, PeriodicDMP, variability_stiffness

PERIOD = 2.0


def _two_harmonics(t: np.ndarray) -> np.ndarray:
    w = 2 * np.pi / PERIOD
    return np.column_stack([np.sin(w * t) + 0.5 * np.sin(2 * w * t + 0.3),
                            0.3 * np.cos(w * t) - 0.2 * np.sin(2 * w * t)])


@pytest.fixture(scope="module")
def fitted() -> tuple[PeriodicDMP, np.ndarray, np.ndarray]:
    t = np.arange(0.0, 2 * PERIOD, 0.001)
    y = _two_harmonics(t)
    return PeriodicDMP(2).fit(t, y, PERIOD), t, y


def test_periodic_dmp_reproduces_two_harmonics(fitted) -> None:
    dmp, t, y = fitted
    out = dmp.rollout(t, PERIOD)
    rmse = np.sqrt(((out - y) ** 2).mean(axis=0))
    assert np.all(rmse < 0.02 * np.ptp(y, axis=0)), rmse / np.ptp(y, axis=0)


def test_rls_converges_to_the_batch_fit(fitted) -> None:
    dmp, t, y = fitted
    online = PeriodicDMP(2)
    yd = np.gradient(y, t, axis=0)
    ydd = np.gradient(yd, t, axis=0)
    omega = 2 * np.pi / PERIOD
    for _ in range(3):
        for i in range(t.size):
            online.update(omega * t[i], y[i], yd[i], ydd[i], omega)
    np.testing.assert_allclose(online.forcing(np.linspace(0, 2 * np.pi, 100)),
                               dmp.forcing(np.linspace(0, 2 * np.pi, 100)),
                               atol=0.01 * np.abs(dmp.weights).max())


def test_zero_frequency_holds_and_speed_keeps_the_path(fitted) -> None:
    dmp, t, _ = fitted
    dmp.reset()
    for _ in range(700):
        dmp.step(0.001, 2 * np.pi / PERIOD)
    held = dmp.a.copy()
    for _ in range(3000):
        assert np.array_equal(dmp.step(0.001, 0.0), held)
    normal = dmp.rollout(t, PERIOD)
    slow = dmp.rollout(np.arange(0.0, 4 * PERIOD, 0.001), 2 * PERIOD)
    assert np.abs(slow[::2][: normal.shape[0]] - normal).max() < 1e-3 * np.ptp(normal)


def test_discrete_dmp_reproduces_and_reaches_new_goals() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    y = np.column_stack([t**2 * (3 - 2 * t), 0.2 * np.sin(np.pi * t) + 0.1 * t])
    dmp = DiscreteDMP(2).fit(t, y)
    out = dmp.rollout(t)
    assert np.sqrt(((out - y) ** 2).mean()) < 0.01 * np.ptp(y)
    settle = np.linspace(0.0, 3.0, 3001)
    for goal in ([2.0, 0.5], [-1.0, -0.3]):
        end = dmp.rollout(settle, start=np.array([0.1, 0.0]), goal=np.array(goal))[-1]
        np.testing.assert_allclose(end, goal, atol=1e-6)


def test_variability_stiffness_is_high_where_demos_agree() -> None:
    rng = np.random.default_rng(0)
    phase = np.linspace(0, 1, 300)
    spread = np.where(phase < 0.5, 0.02, 0.001)  # first half varies, second half agrees
    demos = [np.sin(2 * np.pi * phase)[:, None] + spread[:, None] * rng.normal(size=(300, 1))
             for _ in range(15)]
    k = variability_stiffness(demos, 200.0, 2000.0, n_samples=100)
    assert k.shape == (100, 1)
    assert k.min() >= 200.0 and k.max() <= 2000.0
    assert k[60:].mean() > 5 * k[:40].mean()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: PeriodicDMP(1).fit(np.array([0.0]), np.array([[1.0]]), 1.0), "at least 3"),
        (lambda: PeriodicDMP(1).fit(np.arange(5.0), np.zeros((4, 1)), 1.0), "shape"),
        (lambda: PeriodicDMP(1).fit(np.arange(5.0), np.array([[0], [1], [np.nan], [2], [3.0]]),
                                    1.0), "finite"),
        (lambda: PeriodicDMP(1).fit(np.arange(5.0), np.zeros((5, 1)), 0.0), "period"),
        (lambda: PeriodicDMP(1).fit(np.zeros(5), np.zeros((5, 1)), 1.0), "increasing"),
        (lambda: PeriodicDMP(0), "n_dims"),
        (lambda: PeriodicDMP(1).step(0.001, -1.0), "omega"),
        (lambda: DiscreteDMP(2).fit(np.arange(3.0), np.zeros((3, 3))), "shape"),
        (lambda: variability_stiffness([np.zeros((5, 1))] * 3, 500.0, 100.0), "k_min"),
        (lambda: variability_stiffness([np.zeros((5, 1))], 0.0, 100.0), "at least 2"),
        (lambda: variability_stiffness([np.zeros((5, 1)), np.zeros((5, 2))], 0.0, 1.0), "width"),
        (lambda: variability_stiffness([np.zeros((1, 1))] * 2, 0.0, 1.0), "T ≥ 2"),
    ],
)
def test_bad_demonstrations_are_rejected(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()
