"""`vistiff teach --stiffness emg` against a real LSL outlet on localhost (pylsl's liblsl):
the recorded stiffness follows a known activation profile; a stall holds k_min; a killed
outlet ends the demonstration, kept; bad streams are refused with the reason."""

from __future__ import annotations

import sys
import uuid

import numpy as np
import pytest
from emg_outlet import FS, Outlet, calibration_for, co_contraction, program
from typer.testing import CliRunner

pylsl = pytest.importorskip("pylsl", reason="pylsl (the vistiff[emg] extra) is not installed")

from vistiff.cli import app  # noqa: E402
from vistiff.data import load_demos  # noqa: E402
from vistiff.errors import InvalidArgumentError, StreamNotFoundError  # noqa: E402
from vistiff.signals import LSLSource, calibrate  # noqa: E402
from vistiff.signals.emg_calibration import guided  # noqa: E402

K_MIN, K_MAX = 300.0, 2500.0
PROFILE = [(1.0, 0.0, 0.0, 0), (1.0, 0.0, 0.6, 0), (1.0, 0.6, 0.6, 0), (0.5, 0.6, 0.2, 0),
           (3.0, 0.2, 0.2, 0)]
MAX_RMS_ERROR = 0.08  # activation units (176 N/m), at the best delay
MAX_DELAY = 0.08  # s: the 50 ms RMS window's half plus the filters' group delay


def _type() -> str:
    return f"EMG{uuid.uuid4().hex[:8]}"  # one outlet per test: no stream from another


def _teach(tmp_path, stream_type: str, seconds: float, *extra: str):
    cal = tmp_path / "cal.json"
    calibration_for().save(cal)
    out = tmp_path / "demos.h5"
    result = CliRunner().invoke(app, [
        "teach", "cut", "--device", "scripted", "--stiffness", "emg", "--emg",
        f"lsl:{stream_type}", "--calibration", str(cal), "--headless", "--seconds",
        str(seconds), "--out", str(out), *extra])
    return result, out


def _best_delay(lsl_t: np.ndarray, activation: np.ndarray) -> tuple[float, float]:
    """(delay s, RMS error) minimising the error against c(t − delay), delays 0-150 ms."""
    delays = np.arange(0.0, 0.151, 0.005)
    errors = [np.sqrt(np.mean((activation - co_contraction(PROFILE, lsl_t - d)) ** 2))
              for d in delays]
    i = int(np.argmin(errors))
    return float(delays[i]), float(errors[i])


@pytest.mark.slow
def test_recorded_stiffness_follows_the_known_profile(tmp_path):
    stream_type = _type()
    outlet = Outlet(program(PROFILE), stream_type)
    result, path = _teach(tmp_path, stream_type, 5.0)
    assert result.exit_code == 0, result.output
    demo = load_demos(path)[-1]
    assert demo.attrs["complete"]
    e = demo.streams["emg"]
    lsl_t = e["lsl_time"] - outlet.start_stamp  # the profile's own clock
    delay, error = _best_delay(lsl_t, e["activation"])
    print(f"stiffness vs profile: delay {1000 * delay:.0f} ms, RMS error {error:.3f} "
          f"({error * (K_MAX - K_MIN):.0f} N/m); latency median "
          f"{1000 * demo.attrs['emg_latency_median_s']:.1f} ms, p95 "
          f"{1000 * demo.attrs['emg_latency_p95_s']:.1f} ms")
    assert delay <= MAX_DELAY and error <= MAX_RMS_ERROR
    # A loaded machine may starve the outlet's thread past 100 ms: those rows hold k_min.
    held = e["state"] == 2
    np.testing.assert_allclose(e["stiffness"][~held],
                               K_MIN + e["activation"][~held] * (K_MAX - K_MIN))
    assert np.all(e["stiffness"][held] == K_MIN) and held.mean() < 0.2
    # On the robot's time axis: the Commands carried that stiffness (z, N/m). Robot time
    # maps to LSL time through the recorded pairs: a loaded machine's loop may lag.
    t_profile = np.interp(demo["time"], e["time"], e["lsl_time"]) - outlet.start_stamp
    expect = K_MIN + (K_MAX - K_MIN) * co_contraction(PROFILE, t_profile - delay)
    row = np.clip(np.searchsorted(e["time"], demo["time"]), 0, len(e["time"]) - 1)
    settled = (demo["time"] > 0.3) & ~held[row]
    rms = np.sqrt(np.mean((demo["cmd_stiffness"][settled, 2] - expect[settled]) ** 2))
    assert rms <= 1.5 * MAX_RMS_ERROR * (K_MAX - K_MIN)
    assert demo.attrs["emg_latency_p95_s"] < 0.05
    raw = demo.streams["emg_raw"]
    assert abs(raw["raw"].shape[0] - FS * (raw["lsl_time"][-1] - raw["lsl_time"][0])) <= 2


@pytest.mark.slow
def test_a_stall_holds_and_a_killed_outlet_ends_the_demonstration_kept(tmp_path):
    stream_type = _type()
    segments = [(1.0, 0.0, 0.0, 0), (1.0, 0.0, 0.6, 0), (6.0, 0.6, 0.6, 0)]
    outlet = Outlet(program(segments), stream_type, stall=(2.2, 0.4), kill_at=3.5)
    result, path = _teach(tmp_path, stream_type, 6.0)
    assert result.exit_code == 0, result.output
    said = " ".join(result.output.split())
    assert "marked incomplete" in said and "lost" in said
    demo = load_demos(path)[-1]
    assert not demo.attrs["complete"]
    e = demo.streams["emg"]
    def profile_time(sim_t):  # robot time → the profile's, through the recorded pairs
        return np.interp(sim_t, e["time"], e["lsl_time"]) - outlet.start_stamp

    events = eval(demo.attrs["emg_events"])  # a repr'd list of (time, text)
    texts = [text for _, text in events]
    assert texts[0].startswith("hold at k_min") and "healthy again" in texts[1]
    assert texts[-1] == "lost: the source went away"
    hold_at = float(profile_time(events[0][0]))
    # Silent for 0.1 s after the stall began at 2.2 s; the margins are for a loaded machine,
    # where the outlet's thread and the loop share the cores (it was 2.30 s on a quiet one).
    assert 2.0 <= hold_at <= 2.5
    t = profile_time(demo["time"])
    k = demo["cmd_stiffness"][:, 2]
    assert np.all(k[(t > hold_at + 0.05) & (t < 2.55)] == K_MIN)  # held while silent
    assert np.mean(k[(t > 3.0) & (t < 3.4)]) > 1200  # following the muscles again
    # Ended at the kill, kept up to it (the last robot sample within 0.3 s of it).
    assert 3.3 <= e["lsl_time"][-1] - outlet.start_stamp <= 3.8
    assert abs(demo["time"][-1] - e["time"][-1]) < 0.3


def test_an_unknown_stream_type_is_refused_in_time_listing_the_found():
    other = _type()
    Outlet(program([(5.0, 0.0, 0.0, 0)]), other)
    import time

    start = time.monotonic()
    with pytest.raises(StreamNotFoundError, match=rf"'EMGnone'.*0.5 s.*{other}"):
        LSLSource("EMGnone", timeout=0.5)
    # 0.5 s to wait, 0.5 s to list: about 1 s here when quiet, up to 6 s seen beside two
    # training runs (liblsl's resolver threads starved); never the default 5 s wait twice.
    assert time.monotonic() - start < 9.0


def test_channel_count_and_rate_are_checked():
    stream_type = _type()
    Outlet(program([(5.0, 0.0, 0.0, 0)]), stream_type)
    with pytest.raises(InvalidArgumentError, match="has 2 channels, expected 3"):
        LSLSource(stream_type, timeout=2.0, channels=3)
    slow = _type()
    info = pylsl.StreamInfo("slow", slow, 2, 500.0, pylsl.cf_float32, uuid.uuid4().hex)
    outlet = pylsl.StreamOutlet(info)
    with pytest.raises(InvalidArgumentError, match="500 Hz.*needs > 1000 Hz"):
        LSLSource(slow, timeout=2.0, min_rate=1000.0)
    del outlet


@pytest.mark.slow
def test_guided_calibration_over_lsl_matches_the_offline_one():
    stream_type = _type()
    segments = [(1.0, 0.0, 0.0, 0), (1.0, 0.0, 0.0, 1), (0.5, 0.0, 0.0, 0),
                (1.0, 0.0, 0.0, 2), (1.5, 0.0, 0.0, 0)]  # a tail: the outlet outlives it
    outlet = Outlet(program(segments), stream_type)
    prompts = []
    cal = guided(LSLSource(stream_type, timeout=2.0), ("flexor", "extensor"), prompts.append,
                 rest_s=1.0, mvc_s=1.0, pause_s=0.5)
    # Offline, on the very samples the outlet sent (float32) per segment: the same result.
    raw = outlet.raw.astype(np.float32)
    n = (np.cumsum([0] + [s[0] for s in segments]) * FS).astype(int)
    ref = calibrate(raw[n[0]:n[1]], [raw[n[1]:n[2]], raw[n[3]:n[4]]], FS,
                    ("flexor", "extensor"))
    np.testing.assert_allclose(cal.mvc, ref.mvc, rtol=1e-9)
    np.testing.assert_allclose(cal.rest, ref.rest, rtol=1e-9)
    assert len(prompts) == 5 and "flexor" in prompts[1] and "extensor" in prompts[3]
    outlet.join()


def test_without_pylsl_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pylsl", None)
    with pytest.raises(InvalidArgumentError, match=r'pip install "vistiff\[emg\]"'):
        LSLSource("EMG", timeout=0.1)


@pytest.mark.parametrize("args, message", [
    (["--stiffness", "emg"], "needs --emg lsl:TYPE"),
    (["--stiffness", "emg", "--emg", "udp:x"], "--emg must be lsl:TYPE"),
    (["--device", "keyboard", "--headless"], "--headless has no window"),
    (["--stiffness", "emg", "--emg", "lsl:X", "--emg-channels", "flexor"], "≥ 2 distinct"),
])
def test_bad_teach_options_are_named(tmp_path, args, message):
    base = ["teach", "cut", "--out", str(tmp_path / "d.h5")]
    if "--device" not in args:
        base += ["--device", "scripted", "--headless"]
    result = CliRunner().invoke(app, base + args)
    assert result.exit_code in (1, 2) and message in " ".join(result.output.split())
    assert not (tmp_path / "d.h5").exists()


def test_scripted_device_is_refused_where_no_teacher_path_exists(tmp_path):
    result = CliRunner().invoke(app, ["teach", "lift", "--device", "scripted", "--headless"])
    assert result.exit_code == 2 and "exists for cut" in " ".join(result.output.split())
