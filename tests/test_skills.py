"""DMPs and variability-based stiffness against their defining properties."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vistiff.errors import InvalidArgumentError
from vistiff.skills import DMP, DiscreteDMP, PeriodicDMP, variability_stiffness

PERIOD = 2.0
OMEGA = 2 * np.pi / PERIOD


def _two_harmonics(t: np.ndarray) -> np.ndarray:
    w = 2 * np.pi / PERIOD
    return np.column_stack([np.sin(w * t) + 0.5 * np.sin(2 * w * t + 0.3),
                            0.3 * np.cos(w * t) - 0.2 * np.sin(2 * w * t)])


@pytest.fixture(scope="module")
def fitted() -> tuple[PeriodicDMP, np.ndarray, np.ndarray]:
    t = np.arange(0.0, 2 * PERIOD, 0.001)
    y = _two_harmonics(t)
    return PeriodicDMP(2).fit(t, y, omega=OMEGA), t, y


def _discrete_demo() -> tuple[DiscreteDMP, np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, 1001)
    y = np.column_stack([t**2 * (3 - 2 * t), 0.2 * np.sin(np.pi * t) + 0.1 * t])
    return DiscreteDMP(2).fit(t, y), t, y


def test_periodic_dmp_reproduces_two_harmonics(fitted) -> None:
    dmp, t, y = fitted
    out = dmp.rollout(t, omega=OMEGA)
    rmse = np.sqrt(((out - y) ** 2).mean(axis=0))
    assert np.all(rmse < 0.02 * np.ptp(y, axis=0)), rmse / np.ptp(y, axis=0)


def test_rls_converges_to_the_batch_fit(fitted) -> None:
    dmp, t, y = fitted
    online = PeriodicDMP(2)
    yd = np.gradient(y, t, axis=0)
    ydd = np.gradient(yd, t, axis=0)
    for _ in range(3):
        for i in range(t.size):
            online.update(OMEGA * t[i], y[i], yd[i], ydd[i], OMEGA)
    np.testing.assert_allclose(online.forcing(np.linspace(0, 2 * np.pi, 100)),
                               dmp.forcing(np.linspace(0, 2 * np.pi, 100)),
                               atol=0.01 * np.abs(dmp.weights).max())


def test_zero_frequency_holds_and_speed_keeps_the_path(fitted) -> None:
    dmp, t, _ = fitted
    dmp.reset()
    for _ in range(700):
        dmp.step(0.001, OMEGA)
    held = dmp.a.copy()
    for _ in range(3000):
        assert np.array_equal(dmp.step(0.001, 0.0), held)
    normal = dmp.rollout(t, omega=OMEGA)
    slow = dmp.rollout(np.arange(0.0, 4 * PERIOD, 0.001), omega=OMEGA / 2)
    assert np.abs(slow[::2][: normal.shape[0]] - normal).max() < 1e-3 * np.ptp(normal)


def test_discrete_dmp_reproduces_and_reaches_new_goals() -> None:
    dmp, t, y = _discrete_demo()
    out = dmp.rollout(t)
    assert np.sqrt(((out - y) ** 2).mean()) < 0.01 * np.ptp(y)
    settle = np.linspace(0.0, 3.0, 3001)
    for goal in ([2.0, 0.5], [-1.0, -0.3]):
        end = dmp.rollout(settle, start=np.array([0.1, 0.0]), goal=np.array(goal))[-1]
        np.testing.assert_allclose(end, goal, atol=1e-6)


def _trained(kind: str, **options) -> DMP:
    """A DMP of ``kind`` fitted to this module's demonstration, built with ``options``."""
    if kind == "periodic":
        t = np.arange(0.0, 2 * PERIOD, 0.001)
        return PeriodicDMP(2, **options).fit(t, _two_harmonics(t), omega=OMEGA)
    _, t, y = _discrete_demo()
    return DiscreteDMP(2, **options).fit(t, y)


def _periodic_reference(dmp: PeriodicDMP, t: np.ndarray) -> np.ndarray:
    """Eqs. (1)-(4) in the phase, from the learned start, by a high-order adaptive solver."""
    a0 = dmp.reset()
    b0 = dmp.b.copy()
    n = dmp.n_dims

    def rhs(phi: float, s: np.ndarray) -> np.ndarray:
        psi = np.exp(dmp.h * (np.cos(phi - dmp.centers) - 1.0))
        f = psi @ dmp.weights / psi.sum()
        return np.concatenate([s[n:], dmp.alpha * (dmp.beta * (-s[:n]) - s[n:]) + f])

    sol = solve_ivp(rhs, (0.0, OMEGA * t[-1]), np.concatenate([a0, b0]), t_eval=OMEGA * t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    return sol.y[:n].T


def _discrete_reference(dmp: DiscreteDMP, t: np.ndarray) -> np.ndarray:
    """τż = α_z(β_z(g − y) − z) + f(x)x(g − y₀), τẏ = z, τẋ = −α_x x by an adaptive solver.

    f is the normalised kernel mixture, switched off where the kernels' sum falls below
    1e-12 (past the last kernel, as the DMP defines it).
    """
    y0, g, tau, n = dmp.reset(), dmp.goal, dmp.duration, dmp.n_dims
    scale = np.where(np.abs(g - y0) > 1e-9, g - y0, 1.0)

    def rhs(_: float, s: np.ndarray) -> np.ndarray:
        y, z, x = s[:n], s[n:2 * n], s[2 * n]
        psi = np.exp(-dmp.widths * (x - dmp.centers) ** 2)
        f = psi @ dmp.weights / max(psi.sum(), 1e-12) * x * scale
        zd = (dmp.alpha_z * (dmp.beta_z * (g - y) - z) + f) / tau
        return np.concatenate([z / tau, zd, [-dmp.alpha_x * x / tau]])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate([y0, np.zeros(n), [1.0]]), t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    return sol.y[:n].T


@pytest.mark.parametrize("kind", ["periodic", "discrete"])
def test_rollout_is_reset_then_one_step_per_interval(kind: str) -> None:
    dmp = _trained(kind)
    assert isinstance(dmp, DMP)
    t = np.cumsum(np.r_[0.0, np.random.default_rng(1).uniform(0.0005, 0.02, 120)])
    expected = [dmp.reset()]
    expected += [dmp.step(dt) for dt in np.diff(t)]
    np.testing.assert_array_equal(dmp.rollout(t), np.array(expected))


@pytest.mark.parametrize(("kind", "default", "horizon"),
                         [("periodic", 0.002, PERIOD / 2), ("discrete", 0.001, 1.5)])
def test_a_smaller_integration_step_converges_to_the_exact_path(kind: str, default: float,
                                                                horizon: float) -> None:
    t = np.arange(0.0, horizon + 1e-9, 0.01)
    reference = {"periodic": _periodic_reference, "discrete": _discrete_reference}[kind]
    exact = reference(_trained(kind), t)
    errors = [np.abs(_trained(kind, integration_step=default / 4**k).rollout(t) - exact).max()
              for k in range(3)]
    # Euler is first order: each 4× smaller step cuts the error about 4×.
    assert 3.0 < errors[0] / errors[1] < 5.0 and 3.0 < errors[1] / errors[2] < 5.0, errors
    assert errors[0] < 2e-3 * np.ptp(exact), errors


def test_the_discrete_phase_decays_by_euler_sub_steps() -> None:
    dmp = DiscreteDMP(1, integration_step=0.004)
    dmp.reset()
    dmp.step(0.0105)  # 3 sub-steps of 3.5 ms, τ = 1 s
    assert dmp.x == pytest.approx((1 - dmp.alpha_x * 0.0035) ** 3, rel=1e-14)


@pytest.mark.parametrize("cls", [PeriodicDMP, DiscreteDMP])
@pytest.mark.parametrize("bad", [0.0, -1e-3, np.nan, np.inf, True, "fine"])
def test_the_integration_step_is_validated(cls, bad) -> None:
    with pytest.raises(InvalidArgumentError, match="integration_step"):
        cls(2, integration_step=bad)


def test_period_and_omega_spell_the_same_rate(fitted) -> None:
    dmp, t, y = fitted
    old = PeriodicDMP(2).fit(t, y, PERIOD)
    np.testing.assert_array_equal(old.weights, dmp.weights)
    assert dmp.omega == pytest.approx(np.pi, rel=1e-15)
    grid = t[:500]
    by_omega = dmp.rollout(grid, omega=OMEGA)
    np.testing.assert_array_equal(dmp.rollout(grid, PERIOD), by_omega)
    np.testing.assert_array_equal(dmp.rollout(grid), by_omega)
    dmp.reset()
    first = dmp.step(0.01)
    dmp.reset()
    np.testing.assert_array_equal(dmp.step(0.01, OMEGA), first)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda d: d.fit(np.arange(5.0), np.zeros((5, 2))), "omega"),
        (lambda d: d.fit(np.arange(5.0), np.zeros((5, 2)), 2.0, omega=np.pi), "not both"),
        (lambda d: d.rollout(np.arange(5.0)), "omega"),
        (lambda d: d.step(0.01), "omega"),
    ],
)
def test_a_rate_is_needed_once_and_only_once(call, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        call(PeriodicDMP(2))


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
        (lambda: PeriodicDMP(1, n_kernels=1), "n_kernels"),
        (lambda: DiscreteDMP(True), "n_dims"),
        (lambda: DiscreteDMP(1, n_kernels=2.0), "n_kernels"),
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
