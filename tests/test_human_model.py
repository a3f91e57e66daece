"""The reactive teacher's model, each part against an independent computation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from vistiff.teach import HUMAN, HumanModelParams, ReactiveTeacher, StiffnessInterface, TutorPhase
from vistiff.teach.emg_teacher import EMGTeacher, activation_step, excitation
from vistiff.teach.human_model import Tremor, adapt_stiffness

DT = 1e-3


def _hold_teacher(seed: int = 0, params: HumanModelParams = HUMAN) -> ReactiveTeacher:
    """A teacher whose intended path holds the start: only what it senses moves its stiffness."""
    teacher = ReactiveTeacher([TutorPhase(np.zeros(3), 5.0, 0.0)], StiffnessInterface(),
                              np.random.default_rng(seed), params)
    teacher.reset(np.zeros(3))
    return teacher


def _drive(teacher: ReactiveTeacher, error_of_t, seconds: float):
    """Run the teacher for ``seconds`` with a sensed error ``error_of_t(t)`` (3,), m; returns
    times, adapted stiffness per axis and the commanded stiffness (interface, x axis)."""
    times, k_axes, k_cmd = [], [], []
    for i in range(int(round(seconds / DT))):
        t = i * DT
        reading = teacher.read(t, DT)
        teacher.observe(np.zeros(3), np.asarray(error_of_t(t)))
        times.append(t)
        k_axes.append(teacher.k_axes.copy())
        k_cmd.append(teacher.interface(reading.channel)[0])
    return np.array(times), np.array(k_axes), np.array(k_cmd)


def test_adaptation_settles_at_alpha_e_over_gamma_plus_k0() -> None:
    e = np.array([0.001, 0.002, 0.0])
    k = np.full(3, HUMAN.k0)
    for _ in range(int(10 / HUMAN.gamma / DT)):
        k = adapt_stiffness(k, e, DT)
    expected = HUMAN.k0 + HUMAN.alpha * np.abs(e) / HUMAN.gamma
    np.testing.assert_allclose(k, expected, rtol=1e-3)


def test_adaptation_follows_the_closed_form_first_order_response() -> None:
    e, k0, t_end = np.array([0.003, 0.0, 0.0]), np.full(3, 500.0), 0.7
    k = k0.copy()
    for _ in range(int(round(t_end / DT))):
        k = adapt_stiffness(k, e, DT)
    k_ss = HUMAN.k0 + HUMAN.alpha * np.abs(e) / HUMAN.gamma
    exact = k_ss + (k0 - k_ss) * np.exp(-HUMAN.gamma * t_end)
    np.testing.assert_allclose(k, exact, rtol=2e-3)


def test_the_response_starts_one_reaction_delay_after_the_error() -> None:
    t_step = 1.0
    t, k, _ = _drive(_hold_teacher(), lambda t: [0.002 * (t >= t_step), 0.0, 0.0], 2.0)
    first = t[np.argmax(k[:, 0] > HUMAN.k0 + 1e-9)]
    assert first == pytest.approx(t_step + HUMAN.reaction_delay, abs=2 * DT)
    assert np.all(k[t < t_step + HUMAN.reaction_delay - 2 * DT, 0] == HUMAN.k0)
    assert 0.15 <= HUMAN.reaction_delay <= 0.25


def test_tremor_spectrum_peaks_in_the_physiological_band_with_its_rms() -> None:
    tremor = Tremor(10.0, HUMAN.tremor_q, HUMAN.tremor_rms, np.random.default_rng(3))
    x = np.array([tremor.step(DT) for _ in range(60_000)])[5000:]
    f, pxx = welch(x[:, 0], fs=1 / DT, nperseg=8192)
    assert 8.0 <= f[np.argmax(pxx)] <= 12.0
    assert x.std(axis=0) == pytest.approx(np.full(3, HUMAN.tremor_rms), rel=0.2)


def test_every_teacher_draws_its_tremor_frequency_in_the_band() -> None:
    freqs = [_hold_teacher(s).tremor_freq for s in range(20)]
    assert min(freqs) >= HUMAN.tremor_band[0] and max(freqs) <= HUMAN.tremor_band[1]
    assert np.ptp(freqs) > 1.0  # not one frequency for all


@pytest.mark.slow  # 9 s of simulated teaching
def test_stiffness_noise_std_scales_with_the_command() -> None:
    stds, means = [], []
    for e in (0.0005, 0.002):  # steady stiffness 300 and 900 N/m
        _, _, k_cmd = _drive(_hold_teacher(5), lambda t, e=e: [e, 0.0, 0.0], 40.0)
        steady = k_cmd[10_000:]
        stds.append(steady.std())
        means.append(steady.mean())
    np.testing.assert_allclose(means, HUMAN.k0 + HUMAN.alpha * np.array([0.0005, 0.002]),
                               rtol=0.05)
    np.testing.assert_allclose(np.array(stds) / np.array(means), HUMAN.command_noise_cv,
                               rtol=0.3)
    assert stds[1] / stds[0] == pytest.approx(means[1] / means[0], rel=0.3)


def test_demonstrations_have_independent_noise_and_a_seed_repeats_one() -> None:
    noise = []
    for s in (1, 1, 2):
        _, k, k_cmd = _drive(_hold_teacher(s), lambda t: [0.001, 0.0, 0.0], 3.0)
        noise.append(k_cmd / k.max(axis=1) - 1.0)  # the multiplicative motor noise
    np.testing.assert_array_equal(noise[0], noise[1])
    assert abs(np.corrcoef(noise[0], noise[2])[0, 1]) < 0.2


def test_tempo_varies_between_cycles_by_tempo_cv() -> None:
    path = [TutorPhase(np.array([0.0, 0.0, 0.01 * i]), 1.0, 0.0) for i in range(5)]
    teacher = ReactiveTeacher(path, StiffnessInterface(), np.random.default_rng(0))
    teacher.reset(np.zeros(3))
    teacher.intended_state(400.0)  # draws the cycles up to t = 400 s
    durations = np.diff(teacher.cycle_starts)
    # A cycle sums 5 segments, each scaled by 1 + tempo_cv·N(0, 1): sd = tempo_cv·√5 s.
    assert durations.std() == pytest.approx(HUMAN.tempo_cv * np.sqrt(5), rel=0.25)


@pytest.mark.parametrize("field, value", [("alpha", -1.0), ("gamma", 0.0),
                                          ("reaction_delay", float("nan")),
                                          ("tremor_band", (12.0, 8.0)),
                                          ("command_noise_cv", 2.0)])
def test_bad_parameters_are_refused_by_name(field: str, value) -> None:
    with pytest.raises(ValueError, match=field):
        HumanModelParams(**{field: value})


def test_the_teleoperation_loop_shows_the_teacher_its_tracking_error() -> None:
    import vistiff
    from vistiff.teach import TeleopLoop

    task = vistiff.make("empty", seed=0)
    start, _ = task.robot.tcp_pose()
    path = [TutorPhase(start + [0.05, 0.0, 0.0], 0.5, 0.0)]
    teacher = ReactiveTeacher(path, StiffnessInterface(), np.random.default_rng(0))
    seen = []
    observe = teacher.observe

    def spy(tcp_pos, target, *quats):
        seen.append((np.array(target) - tcp_pos, task.controller.target[0] - task.data.site_xpos[
            task.robot.tcp_id]))
        observe(tcp_pos, target, *quats)

    teacher.observe = spy
    TeleopLoop(task, teacher).run(0.5)
    assert len(seen) == 500
    np.testing.assert_allclose([a for a, _ in seen], [b for _, b in seen], atol=1e-12)
    assert max(np.linalg.norm(a) for a, _ in seen) > 1e-4  # the robot lags the moving hand
    assert teacher.k_axes[0] > HUMAN.k0  # and the teacher stiffened in response


def _emg_teacher(seed: int = 0) -> EMGTeacher:
    iface = StiffnessInterface(v_max=1.0, k_min=(300.0,) * 3 + (0.0,) * 3,
                               k_max=(2500.0,) * 3 + (0.0,) * 3, offset=(0,) * 3 + (30,) * 3,
                               mapping="linear")
    teacher = EMGTeacher([TutorPhase(np.zeros(3), 10.0, 0.0)], iface, np.random.default_rng(seed))
    teacher.reset(np.zeros(3))
    return teacher


def _resisted(resistance: float, seconds: float = 7.0, hold: tuple = (1.0, 4.5)):
    """Drive an sEMG teacher whose robot lags ``resistance`` m behind its target (the
    material holding the blade back) during ``hold`` s, then catches up (breakthrough).
    Returns the teacher, and the co-contraction the adaptation law predicts at the times
    of the teacher's log (integrated here, without the motor noise)."""
    teacher = _emg_teacher()
    target = np.zeros(3)
    for i in range(int(round(seconds / DT))):
        t = i * DT
        target = target + teacher.read(t, DT).delta_pos
        lag = resistance if hold[0] <= t < hold[1] else 0.0
        teacher.observe(target - [0.0, 0.0, lag], target)
    # k̇ = α|e(t − τ)| − γ(k − k₀), c = (k − 300)/2200 clipped.
    t = np.arange(0.0, seconds, DT)
    e = np.where((t - HUMAN.reaction_delay >= hold[0]) & (t - HUMAN.reaction_delay < hold[1]),
                 resistance, 0.0)
    k = np.empty_like(t)
    k[0] = HUMAN.k0
    for i in range(1, t.size):
        k[i] = k[i - 1] + DT * (HUMAN.alpha * e[i] - HUMAN.gamma * (k[i - 1] - HUMAN.k0))
    c = np.clip((k - 300.0) / 2200.0, 0.0, 1.0)
    return teacher, np.interp(teacher.log["time"], t, c)


def test_semg_activation_rises_with_the_sensed_resistance_and_falls_after_breakthrough() -> None:
    """Through muscles, raw sEMG (hum, noise) and the live chain, the calibrated activation
    follows the co-contraction that Franklin's law predicts for the sensed lag: higher for
    a larger resistance, decaying at γ once the robot catches up."""
    means = {}
    for lag in (0.002, 0.004):
        teacher, predicted = _resisted(lag)
        t, a = np.asarray(teacher.log["time"]), np.asarray(teacher.log["activation"])
        late = (t > 3.5) & (t < 4.5)  # near the steady state under resistance
        after = (t > 6.0) & (t < 7.0)  # 1.5-2.5 s after breakthrough
        assert a[late].mean() == pytest.approx(predicted[late].mean(), abs=0.08)
        assert a[after].mean() == pytest.approx(predicted[after].mean(), abs=0.08)
        assert a[after].mean() < 0.6 * a[late].mean()
        assert a[t < 1.0].mean() < 0.03  # relaxed before the resistance
        means[lag] = a[late].mean()
    assert means[0.004] > means[0.002] + 0.2


def test_muscle_model_pieces() -> None:
    """Excitation: tone + co-contraction, pressing adds |F|/F_MVC to the flexor only;
    activation reaches 1 − e⁻¹ of a step in τ_act rising and in τ_deact falling."""
    np.testing.assert_allclose(excitation(0.3, -20.0), [0.08 + 0.3 + 0.2, 0.06 + 0.3])
    np.testing.assert_allclose(excitation(0.3, 10.0), [0.08 + 0.3, 0.06 + 0.3 + 0.1])
    a = np.zeros(2)
    for _ in range(15):
        a = activation_step(a, np.ones(2), 1e-3)
    np.testing.assert_allclose(a, 1 - np.exp(-1), rtol=1e-9)
    a = np.ones(2)
    for _ in range(50):
        a = activation_step(a, np.zeros(2), 1e-3)
    np.testing.assert_allclose(a, np.exp(-1), rtol=1e-9)
    for co, effort, name in ((np.nan, 0.0, "co"), (1.5, 0.0, "co"), (0.5, np.inf, "effort_z")):
        with pytest.raises(ValueError, match=name):
            excitation(co, effort)


def test_on_a_rotational_channel_the_same_law_runs_on_the_rotation_error() -> None:
    """A held rotation error θ about z: k_rot → k₀ + α·r·θ/γ (felt at the lever r), and the
    channel commands r²·k_rot Nm/rad about z."""
    params = HumanModelParams(command_noise_cv=0.0, tremor_rms=0.0)
    iface = StiffnessInterface(k_min=(0,) * 6, k_max=(0, 0, 0, 0, 0, 50.0), offset=(0,) * 6)
    teacher = ReactiveTeacher([TutorPhase(np.zeros(3), 5.0, 0.0)], iface,
                              np.random.default_rng(0), params, channel_axis=5)
    teacher.reset(np.zeros(3))
    theta = 0.02
    target = np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])  # θ about world z
    for i in range(int(round(8.0 / DT))):
        reading = teacher.read(i * DT, DT)
        teacher.observe(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), target)
    r = params.lever
    k_rot = params.k0 + params.alpha * r * theta / params.gamma
    assert teacher.k_rot_axes[2] == pytest.approx(k_rot, rel=1e-3)
    assert teacher.k_rot_axes[0] == pytest.approx(params.k0, rel=1e-6)  # no error about x
    assert iface(reading.channel)[5] == pytest.approx(r**2 * k_rot, rel=1e-2)
    np.testing.assert_allclose(teacher.k_axes, params.k0)  # no translational error
