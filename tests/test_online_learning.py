"""Online RLS learning of a periodic DMP, cycle by cycle, against the known signal."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff.errors import InvalidArgumentError
from vistiff.skills import OnlineCycleLearner, PeriodicDMP


def _signal(phase: float) -> np.ndarray:
    """An absolute position (m) and a stiffness (N/m) along the cycle."""
    return np.array([0.5 + 0.05 * np.sin(phase) + 0.02 * np.cos(3 * phase),
                     800.0 + 600.0 * np.sin(2 * phase)])


def _learn(prior_variance: float, noise: bool = False) -> np.ndarray:
    """Learn two cycles of different tempo online; the rollout's max error per channel."""
    rng = np.random.default_rng(0)
    dmp = PeriodicDMP(2)
    learner = OnlineCycleLearner(dmp, 10.0, prior_variance=prior_variance)
    starts = [0.0]
    for period in (9.0, 11.5):  # the demonstrator's tempo changes between cycles
        starts.append(starts[-1] + period)
        for t in np.arange(starts[-2], starts[-1], 0.01):
            y = _signal(2 * np.pi * (t - starts[-2]) / period)
            if noise:  # 0.1 mm on the position, 5 % of the command on the stiffness
                y = y + np.array([1e-4, 0.05 * y[1]]) * rng.standard_normal(2)
            learner.add(t, y)
        learner.end_cycle(starts[-2], starts[-1])
    assert learner.cycles_learned == 2 and dmp.omega == pytest.approx(2 * np.pi / 10.0)
    y = dmp.rollout(np.linspace(0.0, 10.0, 1001))
    ref = np.array([_signal(p) for p in np.linspace(0.0, 2 * np.pi, 1001)])
    return np.abs(y - ref).max(axis=0)


def test_cycles_of_different_tempo_are_learned_onto_one_phase() -> None:
    err = _learn(1e6)
    assert err[0] < 0.003 and err[1] < 40.0  # 3 mm, 40 N/m


def test_signal_dependent_noise_is_smoothed_before_differentiation() -> None:
    err = _learn(1e6, noise=True)
    assert err[0] < 0.004 and err[1] < 150.0  # the noise itself is 40 N/m per sample


def test_a_unit_prior_shrinks_absolute_positions_towards_zero() -> None:
    """Why the learner sets a large P₀: with P₀ = 1 the weights start shrunk by ~1/(1 + Σψ)."""
    assert _learn(1.0)[0] > 2 * _learn(1e6)[0]


def test_a_cycle_with_too_few_samples_is_refused() -> None:
    learner = OnlineCycleLearner(PeriodicDMP(2), 10.0)
    learner.add(0.0, np.zeros(2))
    with pytest.raises(InvalidArgumentError, match="samples"):
        learner.end_cycle(0.0, 1.0)
