"""The live sEMG chain (vistiff.teach.emg_live) on a scripted source with its own clock:
the activation against the offline causal chain, and the stream's gaps, holds and loss."""

from __future__ import annotations

import numpy as np
import pytest
from emg_outlet import FS, HUM, NOISE, TONE, calibration_for

from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import CalibrationError, StreamLostError
from vistiff.signals import SyntheticEMGStream, antagonist_activation, emg_activation
from vistiff.teach.emg_live import HOLD, LiveEMG, StreamLimits

DT = 0.001


class ClockSource:
    """Delivers ``raw`` (T, 2) in real time on a clock the test advances; samples of a
    ``stall`` window (start, end) s are never delivered; from ``lost_at`` on it raises."""

    name, fs, channels = "scripted", FS, 2

    def __init__(self, raw, stall=None, lost_at=None):
        self.raw, self.stall, self.lost_at = raw, stall, lost_at
        self.t, self._i = 0.0, 0

    def now(self):
        return self.t

    def pull(self):
        if self.lost_at is not None and self.t >= self.lost_at:
            raise StreamLostError("the scripted source went away", 0.0)
        due = min(int(self.t * FS) + 1, self.raw.shape[0])
        idx = np.arange(self._i, due)
        self._i = max(due, self._i)
        stamps = idx / FS
        if self.stall is not None:
            keep = (stamps < self.stall[0]) | (stamps >= self.stall[1])
            idx, stamps = idx[keep], stamps[keep]
        return self.raw[idx], stamps


def _raw(c: float, seconds: float, seed: int = 1, nan=None):
    env = np.tile(TONE + c, (int(seconds * FS), 1))
    raw = SyntheticEMGStream(2, np.random.default_rng(seed), FS, mains_amplitude=HUM,
                             baseline_noise=NOISE).generate(env)
    if nan is not None:
        raw[int(nan[0] * FS):int(nan[1] * FS)] = np.nan
    return raw


def _drive(live: LiveEMG, src: ClockSource, seconds: float, rec=None) -> np.ndarray:
    """Tick at 1 kHz; the channel per tick (a robot sample recorded every 10 ms)."""
    out = []
    for i in range(int(round(seconds / DT))):
        src.t = i * DT
        out.append(live.update(src.t))
        if rec is not None and i % 10 == 0:
            rec.append(time=src.t, cmd_pos=np.zeros(3), cmd_quat=[1, 0, 0, 0],
                       cmd_stiffness=np.full(6, 300.0), tcp_pos=np.zeros(3),
                       tcp_quat=[1, 0, 0, 0], tcp_twist=np.zeros(6), wrench=np.zeros(6),
                       gripper=0.0)
    return np.asarray(out)


def _record(tmp_path, live, src, seconds):
    rec = DemoRecorder(tmp_path / "d.h5")
    streams, attrs = live.streams(), live.attrs()
    live.start(0.0)
    rec.start("cut", 0, "scripted", 1000.0, 100.0, streams=streams, attrs=attrs)
    live.attach(rec)
    try:
        channel = _drive(live, src, seconds, rec)
    finally:
        rec.stop(complete=True, attrs=live.final_attrs())
    return channel, load_demos(tmp_path / "d.h5")[0]


def test_streamed_activation_equals_the_offline_causal_chain(tmp_path):
    cal = calibration_for()
    raw = _raw(0.5, 2.0)
    src = ClockSource(raw)
    channel, demo = _record(tmp_path, LiveEMG(src, cal), src, 1.9)
    e = demo.streams["emg"]
    n = e["activation"].shape[0]
    rms = emg_activation(raw, FS, np.asarray(cal.mvc), cal.window, cal.shift, causal=True)
    offline = np.minimum(antagonist_activation(rms, cal.baseline), 1.0)
    np.testing.assert_allclose(e["activation"], offline[:n], atol=1e-12)
    # The co-contraction 0.5 is read back once the filters have settled.
    assert abs(np.mean(e["activation"][50:]) - 0.5) < 0.05
    assert np.all(e["stiffness"] >= 300.0) and np.all(e["stiffness"] <= 2500.0)
    np.testing.assert_allclose(e["stiffness"], 300.0 + 2200.0 * e["activation"])
    assert abs(demo.streams["emg_raw"]["raw"].shape[0] - 1.9 * FS) <= 2  # every sample
    assert channel[-1] == pytest.approx(e["activation"][-1])


def test_a_short_gap_is_bridged_and_marked(tmp_path):
    src = ClockSource(_raw(0.4, 2.0), stall=(1.0, 1.05))  # 50 ms never sent
    live = LiveEMG(src, calibration_for())
    channel, demo = _record(tmp_path, live, src, 1.9)
    raw = demo.streams["emg_raw"]
    assert raw["bridged"].sum() == 100  # 50 ms at 2 kHz, filled and marked
    np.testing.assert_allclose(np.diff(raw["lsl_time"]), 1 / FS, atol=1e-9)  # no hole left
    assert not any("hold" in text for _, text in live.events)
    assert np.all(demo.streams["emg"]["state"] != HOLD)
    assert channel[-1] > 0.2


def test_a_long_stall_holds_k_min_then_recovers():
    src = ClockSource(_raw(0.6, 3.0), stall=(1.0, 1.3))
    live = LiveEMG(src, calibration_for(), limits=StreamLimits(bridge=0.1, lost=1.0, settle=0.25))
    live.start(0.0)
    channel = _drive(live, src, 2.5)
    t = np.arange(channel.size) * DT
    held = (t > 1.12) & (t < 1.5)  # silent > 0.1 s, then 0.25 s of settling after 1.3 s
    assert np.all(channel[held] == 0.0)
    assert channel[(t > 1.7)].mean() > 0.4  # the muscles are followed again
    texts = [text for _, text in live.events]
    assert texts[0].startswith("hold at k_min") and "healthy again" in texts[-1]
    when = live.events[0][0]
    assert 1.09 <= when <= 1.12


def test_a_long_dropout_of_nan_samples_holds():
    src = ClockSource(_raw(0.6, 3.0, nan=(1.0, 1.25)))  # 250 ms of NaN: beyond the bridge
    live = LiveEMG(src, calibration_for())
    live.start(0.0)
    channel = _drive(live, src, 2.5)
    t = np.arange(channel.size) * DT
    assert np.all(channel[(t > 1.26) & (t < 1.5)] == 0.0)
    assert any("hold" in text for _, text in live.events)
    assert channel[t > 1.9].mean() > 0.4


def test_silence_beyond_the_loss_limit_raises_and_is_logged():
    src = ClockSource(_raw(0.3, 3.0), stall=(1.0, 3.0))
    live = LiveEMG(src, calibration_for())
    live.start(0.0)
    with pytest.raises(StreamLostError, match="sent nothing for 1.0"):
        _drive(live, src, 3.0)
    assert src.t == pytest.approx(1.0 + 1.0, abs=0.01)
    assert live.events[-1][1].startswith("lost")


def test_a_source_gone_is_lost_at_once():
    src = ClockSource(_raw(0.3, 3.0), lost_at=0.5)
    live = LiveEMG(src, calibration_for())
    live.start(0.0)
    with pytest.raises(StreamLostError):
        _drive(live, src, 1.0)
    assert src.t == pytest.approx(0.5)
    assert live.events[-1][1] == "lost: the source went away"


def test_a_calibration_of_another_layout_is_refused():
    class ThreeChannels(ClockSource):
        channels = 3

    with pytest.raises(CalibrationError, match="3 channels, not its 2"):
        LiveEMG(ThreeChannels(np.zeros((10, 3))), calibration_for())


def test_the_teach_overlay_shows_activation_stiffness_and_health():
    import vistiff
    from vistiff.teach import KeyboardDevice
    from vistiff.teach.emg_live import EMGStiffnessDevice
    from vistiff.teach.overlay import teach_overlay

    src = ClockSource(_raw(0.5, 2.0))
    live = LiveEMG(src, calibration_for())
    live.start(0.0)
    _drive(live, src, 0.5)
    dev = EMGStiffnessDevice(KeyboardDevice(), live)
    labels, values = teach_overlay(vistiff.make("cut", seed=0), dev, 0.5, 5.0)
    row = values.splitlines()[labels.splitlines().index("sEMG")]
    k = 300.0 + 2200.0 * live.channel
    assert f"a = {live.channel:.2f}" in row and f"K = {k:.0f} N/m" in row
    rate = float(row.split("|")[1].split("Hz")[0])
    assert 990 <= rate <= 1000 and row.endswith("ok")  # 0.5 s of 2 kHz in the last second
    assert "stiffness channel" not in labels and "stiffness up / down" not in values


@pytest.mark.slow
def test_teach_from_a_recording_replayed_at_real_time(tmp_path):
    from typer.testing import CliRunner

    from vistiff.cli import app

    raw = _raw(0.5, 4.0)
    t = np.arange(raw.shape[0]) / FS
    np.savetxt(tmp_path / "emg.csv", np.column_stack((t, raw)), delimiter=",",
               header="time,flexor,extensor", comments="")
    calibration_for().save(tmp_path / "cal.json")
    result = CliRunner().invoke(app, [
        "teach", "cut", "--device", "scripted", "--stiffness", "emg", "--emg",
        f"file:{tmp_path / 'emg.csv'}", "--calibration", str(tmp_path / "cal.json"),
        "--headless", "--seconds", "2", "--out", str(tmp_path / "d.h5")])
    assert result.exit_code == 0, result.output
    demo = load_demos(tmp_path / "d.h5")[0]
    assert demo.attrs["complete"] and demo.attrs["emg_source"] == "file:emg.csv"
    e = demo.streams["emg"]
    assert abs(np.mean(e["activation"][e["time"] > 0.5]) - 0.5) < 0.06
    # A recording shorter than the demonstration ends it, kept: the stream is lost.
    # Replayed at wall-clock rate, it ends by 4 s of simulated time at the latest;
    # how far short of 4 s depends on how fast the loaded cores simulate.
    result = CliRunner().invoke(app, [
        "teach", "cut", "--device", "scripted", "--stiffness", "emg", "--emg",
        f"file:{tmp_path / 'emg.csv'}", "--calibration", str(tmp_path / "cal.json"),
        "--headless", "--seconds", "6", "--out", str(tmp_path / "d.h5")])
    assert result.exit_code == 0 and "recording ended" in " ".join(result.output.split())
    last = load_demos(tmp_path / "d.h5")[-1]
    assert not last.attrs["complete"] and 0.5 < last["time"][-1] < 4.1
