"""sEMG conditioning, calibration, synthetic sEMG and GMR against their definitions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from vistiff.signals import (
    EMGStream,
    MotionCalibration,
    SyntheticEMGStream,
    antagonist_activation,
    bridge_dropouts,
    emg_activation,
    read_c3d,
    read_csv,
    read_edf,
    rms_length,
    stiffness_from_activation,
    stiffness_matrix,
    synthetic_emg,
    windowed_rms,
)
from vistiff.signals.emg import design_filters
from vistiff.skills import GMR

FS = 2000.0


def _recording(seed: int = 0, seconds: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds, 1 / FS)
    env = np.column_stack([0.2 + 0.6 * np.clip(np.sin(2 * np.pi * 0.2 * t), 0, None),
                           0.1 + 0.4 * (t > seconds / 2)])
    return env, synthetic_emg(env, np.random.default_rng(seed), mains_amplitude=0.5)


def test_activation_recovers_the_envelope_through_mains_interference() -> None:
    env, raw = _recording()
    a = emg_activation(raw, FS, 1.0, window=200, shift=50)
    truth = env[np.arange(a.shape[0]) * 50 + 100]
    for j in range(2):
        assert np.corrcoef(a[:, j], truth[:, j])[0, 1] > 0.95


def test_mains_is_attenuated_by_40_db() -> None:
    w, h = signal.sosfreqz(design_filters(FS, 50.0), worN=[50.0], fs=FS)
    assert 20 * np.log10(abs(h[0])) <= -40.0
    w, h = signal.sosfreqz(design_filters(FS, 60.0), worN=[60.0], fs=FS)
    assert 20 * np.log10(abs(h[0])) <= -40.0


@pytest.mark.parametrize(("window", "shift"), [(1, 1), (50, 10), (200, 50), (199, 7), (400, 400)])
def test_rms_length_formula(window: int, shift: int) -> None:
    x = np.random.default_rng(0).normal(size=1003)
    out = windowed_rms(x, window, shift)
    assert out.shape[0] == (1003 - window) // shift + 1 == rms_length(1003, window, shift)
    np.testing.assert_allclose(out[1], np.sqrt(np.mean(x[shift:shift + window] ** 2)))


def test_streaming_equals_one_shot_causal() -> None:
    _, raw = _recording(seconds=4.0)
    ref = emg_activation(raw, FS, [0.8, 1.2], 200, 50, causal=True)
    stream = EMGStream(2, FS, [0.8, 1.2], 200, 50)
    rng = np.random.default_rng(1)
    parts, i = [], 0
    while i < raw.shape[0]:
        n = int(rng.integers(1, 400))
        parts.append(stream.process(raw[i:i + n]))
        i += n
    out = np.vstack(parts)
    assert out.shape == ref.shape
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)


def test_bad_signals_are_rejected() -> None:
    _, raw = _recording(seconds=1.0)
    bad = raw.copy()
    bad[10, 0] = np.inf
    with pytest.raises(ValueError, match="infinite"):
        emg_activation(bad, FS, 1.0, 100, 10)
    flat = raw.copy()
    flat[:, 1] = 0.3
    with pytest.raises(ValueError, match="flat"):
        emg_activation(flat, FS, 1.0, 100, 10)
    with pytest.raises(ValueError, match="Nyquist"):
        emg_activation(raw, 800.0, 1.0, 100, 10)
    with pytest.raises(ValueError, match="mvc"):
        emg_activation(raw, FS, 0.0, 100, 10)
    with pytest.raises(ValueError, match="window"):
        emg_activation(raw, FS, 1.0, 5000, 10)
    with pytest.raises(ValueError, match="shift"):
        emg_activation(raw, FS, 1.0, 100, 0)


def test_stiffness_calibration() -> None:
    a = np.array([[0.1, 0.2], [0.5, 0.2], [0.1, 0.8], [0.05, 0.1]])
    co = antagonist_activation(a)
    np.testing.assert_allclose(co, [0.0, 0.2, 0.3, 0.0])
    k = stiffness_from_activation(co, 300.0, 2500.0)
    np.testing.assert_allclose(k, [300.0, 740.0, 960.0, 300.0])
    rot = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    mat = stiffness_matrix(np.array([100.0, 200.0, 300.0]), rot)
    np.testing.assert_allclose(np.linalg.eigvalsh(mat), [100, 200, 300])
    np.testing.assert_allclose(mat @ rot[:, 0], 100 * rot[:, 0])
    with pytest.raises(ValueError, match="k_min"):
        stiffness_from_activation(co, 3000.0, 2500.0)
    with pytest.raises(ValueError, match="orthonormal"):
        stiffness_matrix(np.ones(3), np.ones((3, 3)))


def test_motion_calibration_recovers_the_transform() -> None:
    rng = np.random.default_rng(0)
    angle = 0.7
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                    [0, 0, 1.0]])
    p = np.array([0.4, -0.1, 0.2])
    tutor = rng.uniform(-0.3, 0.3, size=(10, 3))
    cal = MotionCalibration().fit(tutor, tutor @ rot.T + p)
    np.testing.assert_allclose(cal.R, rot, atol=1e-12)
    np.testing.assert_allclose(cal.apply(tutor[0]), tutor[0] @ rot.T + p, atol=1e-12)
    with pytest.raises(ValueError, match="collinear"):
        MotionCalibration().fit(np.outer(np.arange(4.0), [1, 0, 0]), np.zeros((4, 3)))


def test_csv_reader_and_optional_formats(tmp_path) -> None:
    path = tmp_path / "emg.csv"
    path.write_text("time,EMG1 (uV),EMG2 (uV)\n" + "\n".join(
        f"{i / 2000},{np.sin(i)},{np.cos(i)}" for i in range(100)))
    data, fs, names = read_csv(path, {"flexor": "EMG1 (uV)", "extensor": "EMG2 (uV)"},
                               time_column="time")
    assert data.shape == (100, 2) and fs == pytest.approx(2000.0) and names == ["flexor",
                                                                                 "extensor"]
    with pytest.raises(ValueError, match="lacks the columns"):
        read_csv(path, {"x": "EMG9"}, fs=2000.0)
    for reader, package in ((read_c3d, "ezc3d"), (read_edf, "pyedflib")):
        try:
            __import__(package)
        except ImportError:
            with pytest.raises(ValueError, match=package):
                reader(tmp_path / "x")


def _reference_gmr(g: GMR, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 20-26 written out component by component, one query at a time."""
    d = g.d_in
    means, covs = [], []
    for xq in x:
        w, mus, sig = [], [], []
        for pi, mu, s in zip(g.priors_, g.means_, g.covariances_, strict=True):
            sii, soi, sio, soo = s[:d, :d], s[d:, :d], s[:d, d:], s[d:, d:]
            diff = xq - mu[:d]
            dens = np.exp(-0.5 * diff @ np.linalg.solve(sii, diff)) / np.sqrt(
                (2 * np.pi) ** d * np.linalg.det(sii))
            w.append(pi * dens)
            mus.append(mu[d:] + soi @ np.linalg.solve(sii, diff))
            sig.append(soo - soi @ np.linalg.solve(sii, sio))
        h = np.array(w) / np.sum(w)
        m = sum(hk * mk for hk, mk in zip(h, mus, strict=True))
        c = sum(hk * (sk + np.outer(mk, mk)) for hk, sk, mk in zip(h, sig, mus, strict=True))
        means.append(m)
        covs.append(c - np.outer(m, m))
    return np.array(means), np.array(covs)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gmr_matches_the_reference_equations(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(600, 2))
    y = np.column_stack([np.sin(x[:, 0]) + x[:, 1], x[:, 0] * x[:, 1]]) + 0.1 * rng.normal(
        size=(600, 2))
    g = GMR(4, seed=seed).fit(x, y)
    q = rng.normal(size=(20, 2))
    mean, cov = g.predict(q)
    ref_mean, ref_cov = _reference_gmr(g, q)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(cov, ref_cov, rtol=1e-9, atol=1e-9)


def test_gmr_recovers_a_known_function_within_its_noise() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, 2000)
    noise = 0.05
    y = np.sin(2 * np.pi * x) + noise * rng.normal(size=2000)
    g = GMR(10).fit(x, y)
    q = np.linspace(0.05, 0.95, 50)
    mean, cov = g.predict(q)
    assert np.abs(mean[:, 0] - np.sin(2 * np.pi * q)).max() < 0.05
    assert np.sqrt(cov[:, 0, 0]).mean() == pytest.approx(noise, rel=0.5)
    chosen = GMR("bic", candidates=range(2, 8)).fit(x, y)
    assert len(chosen.priors_) == _bic_choice(np.column_stack([x, y]), range(2, 8))


def _bic_choice(data: np.ndarray, counts) -> int:
    """The count minimising BIC = −2 ln L + p ln N, p = free parameters of a full-covariance
    mixture, with the log-likelihood summed from the Gaussian densities written out."""
    from scipy.stats import multivariate_normal
    from sklearn.mixture import GaussianMixture

    n, d = data.shape
    bics = []
    for k in counts:
        gm = GaussianMixture(k, covariance_type="full", init_params="kmeans", random_state=0,
                             reg_covar=1e-6, max_iter=500).fit(data)
        dens = sum(w * multivariate_normal(mu, c).pdf(data)
                   for w, mu, c in zip(gm.weights_, gm.means_, gm.covariances_, strict=True))
        p = (k - 1) + k * d + k * d * (d + 1) // 2
        bics.append(-2 * np.log(dens).sum() + p * np.log(n))
    return list(counts)[int(np.argmin(bics))]


def test_gmr_bad_input() -> None:
    with pytest.raises(ValueError, match="fewer than"):
        GMR(10).fit(np.arange(5.0), np.arange(5.0))
    with pytest.raises(ValueError, match="NaN"):
        GMR(2).fit(np.array([0.0, np.nan, 1, 2]), np.arange(4.0))
    with pytest.raises(ValueError, match="as many"):
        GMR(2).fit(np.arange(6.0), np.arange(5.0))
    with pytest.raises(ValueError, match="fit"):
        GMR(2).predict(np.zeros(3))


def test_file_replay_streams_into_the_conditioner() -> None:
    from vistiff.signals import FileReplaySource

    _, raw = _recording(seconds=2.0)
    source = FileReplaySource(raw, FS, chunk=37)
    stream = EMGStream(source.channels, FS, 1.0, 200, 50)
    out = np.vstack([stream.process(c) for c in source])
    np.testing.assert_allclose(out, emg_activation(raw, FS, 1.0, 200, 50, causal=True),
                               atol=1e-12)
    import time

    start = time.perf_counter()
    list(FileReplaySource(raw[:400], FS, chunk=100, realtime=True))
    assert time.perf_counter() - start >= 0.14  # 0.2 s of data, paced


def _with_gaps(raw: np.ndarray, gaps: list[tuple[int, int, int]]) -> np.ndarray:
    """``raw`` with NaN over each (channel, start, length)."""
    out = raw.copy()
    for c, a, n in gaps:
        out[a:a + n, c] = np.nan
    return out


GAPS = [(0, 0, 40), (0, 3001, 60), (1, 3030, 200), (1, 7000, 1), (0, 19_950, 50)]


def test_short_dropouts_are_bridged_by_interpolation_with_a_mask() -> None:
    from vistiff.errors import DropoutWarning

    _, raw = _recording()
    holed = _with_gaps(raw, GAPS)
    with pytest.warns(DropoutWarning, match="5 dropout"):
        a, mask = emg_activation(holed, FS, 1.0, 200, 50, return_mask=True)
    np.testing.assert_array_equal(mask, np.isnan(holed))
    with pytest.warns(DropoutWarning):
        filled, _ = bridge_dropouts(holed, FS)
    for c, s, n in GAPS:  # the straight line between the samples either side, written out
        left = raw[s - 1, c] if s > 0 else raw[s + n, c]
        right = raw[s + n, c] if s + n < raw.shape[0] else left
        line = left + (right - left) * np.arange(1, n + 1) / (n + 1) if s > 0 else np.full(
            n, right)
        np.testing.assert_allclose(filled[s:s + n, c], line, rtol=0, atol=1e-12)
    # Three notch time constants (0.6 s) away from the gaps the activation is the intact
    # recording's: bridging disturbs the filters only for as long as they ring.
    clean = emg_activation(raw, FS, 1.0, 200, 50)
    centre = np.arange(a.shape[0]) * 50 + 100
    far = np.all([np.abs(centre - (s + n / 2)) > 0.6 * FS + 100 for _, s, n in GAPS], axis=0)
    assert far.sum() > 0.5 * far.size
    assert np.abs(a[far] - clean[far]).max() < 1e-3 * clean.max()


def test_a_long_dropout_is_refused_with_where_it_is() -> None:
    from vistiff.errors import DropoutError, DropoutWarning

    _, raw = _recording(seconds=3.0)
    holed = _with_gaps(raw, [(0, 100, 20), (1, 3000, 201)])
    where = r"channel 1 .*201 samples .*sample 3000 \(t = 1\.5000 s\)"
    with pytest.raises(DropoutError, match=where) as info:
        emg_activation(holed, FS, 1.0, 200, 50)
    assert (info.value.channel, info.value.sample, info.value.length) == (1, 3000, 201)
    assert info.value.time == pytest.approx(1.5)
    assert isinstance(info.value, ValueError)
    stream, fed = EMGStream(2, FS, 1.0, 200, 50), 0
    holed[3000:5000, 1] = np.nan
    with pytest.raises(DropoutError, match="sample 3000"), pytest.warns(DropoutWarning):
        for fed in range(0, 5000, 100):
            stream.process(holed[fed:fed + 100])
    assert fed == 3200  # refused while the gap was still open, as soon as it passed 200



def _edge_leak(a: np.ndarray, window: int, shift: int) -> float:
    """Largest activation in the first and last 0.3 s relative to the largest overall."""
    n = int(0.3 * FS - window) // shift + 1
    return float(max(a[:n].max(), a[-n:].max()) / a.max())


@pytest.mark.parametrize(("mains", "seed"), [(50.0, 0), (50.0, 1), (60.0, 2)])
def test_strong_mains_hum_does_not_leak_into_the_edges(mains: float, seed: int) -> None:
    """Hum at half the signal's peak; the envelope is quiet (2 %) for 1.5 s at both ends."""
    t = np.arange(0.0, 6.0, 1 / FS)
    env = 0.02 + np.where((t > 1.5) & (t < 4.5), 0.8 * np.sin(np.pi * (t - 1.5) / 3) ** 2, 0)
    rng = np.random.default_rng(seed)
    emg = synthetic_emg(env, rng, mains_amplitude=0.0, baseline_noise=0.005)
    hum = 0.5 * np.abs(emg).max() * np.sin(2 * np.pi * mains * t + rng.uniform(0, 2 * np.pi))
    without = _edge_leak(emg_activation(emg, FS, 1.0, 200, 50, mains=mains), 200, 50)
    leak = _edge_leak(emg_activation(emg + hum, FS, 1.0, 200, 50, mains=mains), 200, 50)
    assert without < 0.05  # the quiet edges' own level: 2 % tone plus noise
    assert leak < without + 0.01
    # The case is a hard one: scipy's default padding leaks the hum at these edges.
    naive = signal.sosfiltfilt(design_filters(FS, mains), emg + hum)
    assert _edge_leak(windowed_rms(np.abs(naive), 200, 50), 200, 50) > 0.2


def test_streaming_bridges_dropouts_like_one_shot_causal() -> None:
    from vistiff.errors import DropoutWarning

    _, raw = _recording(seconds=10.0)
    holed = _with_gaps(raw, GAPS)
    with pytest.warns(DropoutWarning):
        ref = emg_activation(holed, FS, [0.8, 1.2], 200, 50, causal=True)
    rng = np.random.default_rng(3)
    for _ in range(3):
        stream = EMGStream(2, FS, [0.8, 1.2], 200, 50)
        parts, i = [], 0
        with pytest.warns(DropoutWarning):
            while i < holed.shape[0]:
                n = int(rng.integers(1, 300))
                parts.append(stream.process(holed[i:i + n]))
                i += n
            parts.append(stream.flush())
        out = np.vstack(parts)
        assert out.shape == ref.shape
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)


def test_synthetic_stream_is_the_same_signal_however_it_is_chunked() -> None:
    env = np.column_stack([np.linspace(0.0, 1.0, 4000), np.full(4000, 0.2)])
    whole = SyntheticEMGStream(2, np.random.default_rng(3)).generate(env)
    stream = SyntheticEMGStream(2, np.random.default_rng(3))
    edges = [0, 1, 20, 21, 500, 1999, 4000]
    parts = [stream.generate(env[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    np.testing.assert_allclose(np.vstack(parts), whole, atol=1e-12)


def test_synthetic_stream_carries_the_envelope_and_the_hum() -> None:
    """Conditioned by the paper's chain, a step of the envelope 0.2 → 0.6 comes back in the
    ratio 3 (the chain scales both alike); the raw signal holds the 50 Hz hum."""
    stream = SyntheticEMGStream(1, np.random.default_rng(5), mains_amplitude=0.5)
    env = np.where(np.arange(20000) < 10000, 0.2, 0.6)[:, None]
    raw = stream.generate(env)
    a = emg_activation(raw, FS, 1.0, window=200, shift=50)[:, 0]
    low, high = a[40:180].mean(), a[240:380].mean()
    assert high / low == pytest.approx(3.0, rel=0.1)
    f, p = signal.welch(raw[:, 0], FS, nperseg=4000)
    assert p[np.argmin(np.abs(f - 50.0))] > 100 * np.median(p)


def test_synthetic_stream_refuses_bad_envelopes() -> None:
    stream = SyntheticEMGStream(2, np.random.default_rng(0))
    for bad in (np.full((10, 3), 0.1), np.full((10, 2), -0.1), np.full((10, 2), np.nan)):
        with pytest.raises(ValueError, match="envelope"):
            stream.generate(bad)
    with pytest.raises(ValueError, match="channels"):
        SyntheticEMGStream(0, np.random.default_rng(0))
