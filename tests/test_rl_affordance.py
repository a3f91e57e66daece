"""Affordance formulas on hand-computed cases; the adaptive stiffness law."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff.rl import AdaptiveStiffness, affordance


def test_position_affordance_matches_maple() -> None:
    kp = np.array([[0.5, 0.0, 0.1], [0.6, 0.2, 0.1]])
    assert affordance.position(np.array([0.5, 0.0, 0.1]), kp, 0.02) == 1.0
    # 3 cm off in x with a 2 cm threshold: excess 0.01 → 1 − tanh(0.1).
    x = np.array([0.53, 0.0, 0.1])
    assert affordance.position(x, kp, 0.02) == pytest.approx(1 - np.tanh(0.1))
    # The nearest keypoint counts; excesses add over axes.
    x = np.array([0.63, 0.24, 0.1])
    assert affordance.position(x, kp, 0.02) == pytest.approx(1 - np.tanh(10 * (0.01 + 0.02)))


def test_stiffness_and_coupled_affordance() -> None:
    assert affordance.stiffness(np.array([0.0, 0.0, 0.0]), 0.0, 400.0) == 1.0
    assert affordance.stiffness(np.array([400.0, 200.0, 0.0]), 0.0, 400.0) == pytest.approx(0.5)
    assert affordance.coupled(0.81, 0.25) == pytest.approx(0.45)
    assert affordance.penalty(1.0) == 0.0
    assert affordance.penalty(0.2) == pytest.approx(-12.0)
    with pytest.raises(ValueError, match="k_max"):
        affordance.stiffness(np.ones(3), 400.0, 0.0)
    with pytest.raises(ValueError, match="keypoints"):
        affordance.position(np.zeros(3), np.zeros((0, 3)), 0.01)
    with pytest.raises(ValueError, match="a_pos"):
        affordance.coupled(1.5, 0.5)


def test_adaptive_stiffness_law() -> None:
    law = AdaptiveStiffness(0.0, 400.0)
    law.reset(np.array([100.0, 100.0, 100.0]))
    # 1 mm error on x, power 10 W, one control step: +0.14 N/m on x, −0.09 N/m on every axis.
    k = law.adapt(np.array([0.001, 0.0, 0.0]), 10.0)
    np.testing.assert_allclose(k, [100.0 + 0.14 - 0.09, 100.0 - 0.09, 100.0 - 0.09])
    for _ in range(100):
        law.adapt(np.array([0.05, 0.0, 0.0]), 0.0)
    np.testing.assert_allclose(law.k, [400.0, 100.0 - 0.09, 100.0 - 0.09])  # clipped
    for _ in range(100_000):
        law.adapt(np.zeros(3), 10.0)
    np.testing.assert_allclose(law.k, [0.0, 0.0, 0.0])  # clipped below
    with pytest.raises(ValueError, match="k_min"):
        AdaptiveStiffness(500.0, 100.0)
    with pytest.raises(ValueError, match="power"):
        law.adapt(np.zeros(3), float("nan"))


def test_adaptive_update_is_the_old_name_of_adapt() -> None:
    a, b = AdaptiveStiffness(0.0, 400.0), AdaptiveStiffness(0.0, 400.0)
    for law in (a, b):
        law.reset(np.full(3, 100.0))
    np.testing.assert_array_equal(a.update(np.array([0.01, 0, 0]), 2.0),
                                  b.adapt(np.array([0.01, 0, 0]), 2.0))
