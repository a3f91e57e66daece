"""The sEMG paper's calibration (vistiff.signals.emg_calibration): levels against the
synthetic person's known ones, each refusal with its reason, reuse from a file."""

from __future__ import annotations

import numpy as np
import pytest
from emg_outlet import FS, HUM, NOISE, TONE, calibration_for

from vistiff.errors import CalibrationError
from vistiff.signals import EMGCalibration, SyntheticEMGStream, calibrate, emg_activation

NAMES = ("flexor", "extensor")


def _gen(seed=5):
    return SyntheticEMGStream(2, np.random.default_rng(seed), FS, mains_amplitude=HUM,
                              baseline_noise=NOISE)


def _trials(gen, level=1.0):
    out = []
    for i in range(2):
        env = np.tile(TONE, (int(2 * FS), 1))
        env[:, i] = level
        out.append(gen.generate(env))
    return out


def test_levels_match_the_chain_on_the_known_envelopes():
    gen = _gen()
    rest = gen.generate(np.tile(TONE, (int(2 * FS), 1)))
    cal = calibrate(rest, _trials(gen), FS, NAMES)
    # Independently: a long steady contraction through the offline chain, normalised by 1.
    ref = emg_activation(_gen(6).generate(np.ones((int(4 * FS), 2))), FS, 1.0, 100, 20)
    np.testing.assert_allclose(cal.mvc, ref[ref.shape[0] // 4:].mean(axis=0), rtol=0.03)
    # The resting baseline, in MVC units, is the tone plus the noise floor.
    np.testing.assert_allclose(cal.baseline, TONE, rtol=0.25)
    assert cal.channels == NAMES and cal.fs == FS


def test_a_flat_channel_is_dead():
    gen = _gen()
    rest = gen.generate(np.tile(TONE, (int(2 * FS), 1)))
    rest[:, 1] = 0.0
    with pytest.raises(CalibrationError, match=r"channel 1 \(extensor\) is dead"):
        calibrate(rest, _trials(gen), FS, NAMES)


def test_a_clipped_contraction_is_saturated():
    gen = _gen()
    rest = gen.generate(np.tile(TONE, (int(2 * FS), 1)))
    trials = _trials(gen)
    rail = 0.4 * np.max(np.abs(trials[0][:, 0]))
    trials[0][:, 0] = np.clip(trials[0][:, 0], -rail, rail)
    with pytest.raises(CalibrationError, match=r"channel 0 \(flexor\) saturates.*gain"):
        calibrate(rest, trials, FS, NAMES)


def test_an_mvc_no_stronger_than_rest_is_refused():
    gen = _gen()
    rest = gen.generate(np.tile(TONE, (int(2 * FS), 1)))
    weak = _trials(gen, level=0.12)  # "maximal" at 1.5× the tone: under 3× rest
    with pytest.raises(CalibrationError, match=r"flexor.*not above rest.*3×"):
        calibrate(rest, weak, FS, NAMES)


def test_round_trip_and_layout_checks(tmp_path):
    cal = calibration_for()
    cal.save(tmp_path / "c.json")
    back = EMGCalibration.load(tmp_path / "c.json")
    assert back == cal
    back.check_layout(2, FS, NAMES)
    with pytest.raises(CalibrationError, match="3 channels, not its 2"):
        back.check_layout(3, FS)
    with pytest.raises(CalibrationError, match=r"channels \['biceps', 'triceps'\]"):
        back.check_layout(2, FS, ("biceps", "triceps"))
    with pytest.raises(CalibrationError, match="1000 Hz, not its 2000 Hz"):
        back.check_layout(2, 1000.0)
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(CalibrationError, match="not a vistiff sEMG calibration"):
        EMGCalibration.load(tmp_path / "bad.json")
    doc = cal.to_json().replace(str(cal.mvc[0]), "NaN")
    with pytest.raises(CalibrationError, match="finite"):
        EMGCalibration.from_json(doc)
