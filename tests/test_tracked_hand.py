"""Teleoperation from a tracked hand (vistiff.teach.tracked_hand): the paper's motion
calibration from strokes, and `vistiff teach --device tracker` over a real UDP stream."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff.cli import app
from vistiff.errors import InvalidArgumentError
from vistiff.signals.poses import message
from vistiff.teach.tracked_hand import stroke_calibration


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


R_TRACKER = _rz(np.radians(30))  # robot axes as the tracker sees them


def test_strokes_recover_the_tracker_rotation():
    rng = np.random.default_rng(0)
    s = np.linspace(0, 0.15, 30)[:, None]
    strokes = {a: (np.array([0.3, -0.2, 1.1]) + s * (R_TRACKER @ e)
                   + rng.normal(0, 5e-4, (30, 3)))
               for a, e in (("x", np.array([1.0, 0, 0])), ("y", np.array([0, 1.0, 0])))}
    cal = stroke_calibration(strokes)
    np.testing.assert_allclose(cal.R, R_TRACKER.T, atol=0.02)
    with pytest.raises(InvalidArgumentError, match=r"moved 1\.\d cm"):
        stroke_calibration({"x": strokes["x"][:3], "y": strokes["y"]})
    with pytest.raises(InvalidArgumentError, match="less than 30°"):
        stroke_calibration({"x": strokes["x"], "y": strokes["x"] + 0.001})


def _publish(port: int, stop_at: float, seconds: float = 4.0) -> threading.Thread:
    """The hand moves 5 cm along the robot's +x over 1 s (after 0.3 s), in the tracker's
    frame, at 100 Hz; the tracker falls silent at ``stop_at`` s."""
    def run():
        h0 = np.array([0.3, -0.2, 1.1])
        start = time.monotonic()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while (t := time.monotonic() - start) < seconds:
                if t < stop_at:
                    x = 0.05 * min(max(t - 0.3, 0.0), 1.0)
                    h = h0 + R_TRACKER @ np.array([x, 0.0, 0.0])
                    s.sendto(message(t, {"hand": (h, np.array([1.0, 0, 0, 0]))}),
                             ("127.0.0.1", port))
                time.sleep(0.01)
    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_teleoperation_follows_the_tracked_hand_and_holds_when_it_goes_silent():
    import vistiff
    from vistiff.cli._emg import paced_headless
    from vistiff.signals import MotionCalibration
    from vistiff.signals.poses import UDPObjectSource
    from vistiff.teach import TeleopLoop
    from vistiff.teach.tracked_hand import TrackedHandDevice

    cal = MotionCalibration()
    cal.R = R_TRACKER.T
    source = UDPObjectSource()
    task = vistiff.make("lift", seed=0)
    device = TrackedHandDevice(source, cal)
    targets = []
    pace = paced_headless(lambda t: "", every=1e9)

    def tick(t):
        pace(t)
        targets.append(t.controller.target[0].copy())

    try:
        publisher = _publish(source.port, stop_at=1.8)
        time.sleep(0.05)  # the first pose is the origin: let it arrive
        TeleopLoop(task, device).run(3.0, on_tick=tick)
        publisher.join()
    finally:
        source.close()
    moved = np.asarray(targets) - targets[0]
    times = np.arange(1, len(targets) + 1) * task.timestep
    # 5 cm along the robot's x, nothing along y or z (the tracker's 30° undone).
    np.testing.assert_allclose(moved[times > 1.6][0], [0.05, 0.0, 0.0], atol=2e-3)
    # After the tracker fell silent the target stayed where it was, and the hold is logged.
    late = moved[times > 2.1]
    np.testing.assert_allclose(late, np.broadcast_to(late[0], late.shape), atol=1e-12)
    assert device.holds and "'hand'" in device.holds[0][1] and 1.8 < device.holds[0][0] < 2.1


def test_bad_tracker_options_are_named(tmp_path):
    result = CliRunner().invoke(app, ["teach", "lift", "--device", "tracker", "--headless"])
    assert result.exit_code == 2 and "go together" in " ".join(result.output.split())
    result = CliRunner().invoke(app, ["teach", "lift", "--device", "tracker", "--tracker",
                                      "tcp:9", "--headless", "--out", str(tmp_path / "d.h5")])
    assert result.exit_code == 1 and "udp:PORT or file:PATH" in " ".join(result.output.split())
    (tmp_path / "m.json").write_text('{"format": "x"}')
    result = CliRunner().invoke(app, ["teach", "lift", "--device", "tracker", "--tracker",
                                      "udp:0", "--motion", str(tmp_path / "m.json"),
                                      "--headless", "--out", str(tmp_path / "d.h5")])
    assert result.exit_code == 1 and "not a motion calibration" in " ".join(result.output.split())
