"""End to end through real libfranka protocol software: franky (client) ↔ franky-sim (server).

The suite starts franky-sim's MuJoCo server itself (``tests/franky_sim_server.py``, a
subprocess on a loopback address, port 1337 as libfranka fixes it) and stops it in the
fixture's finalizer. Then, through :class:`vistiff.backends.FrankyBackend` and the
safety layer:

- ``vistiff robot check --backend franky --host H`` succeeds;
- Commands move the simulated TCP to a target within ``TRACK_TOL``;
- a stiffness step changes the deflection under a known external force at the TCP
  (applied by the server in MuJoCo) by the inverse stiffness ratio within ``RATIO_TOL``;
- a Command outside the workspace is clipped before it reaches franky.

Skipped only where franky (or franky-sim) cannot be imported.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("franky", reason="franky-control is not installed (pip install "
                    "'vistiff[franky]'); no wheel for this platform?")
pytest.importorskip("franky_sim", reason="franky-sim is not installed (pip install franky-sim)")

from vistiff import Command  # noqa: E402
from vistiff.backends import FrankyBackend, SafetyLayer, SafetyLimits  # noqa: E402

SERVER = Path(__file__).parent / "franky_sim_server.py"
#: m: distance of the settled TCP from the target after a 6.2 cm move at 2000 N/m. The
#: franky-sim arm's MuJoCo model (joint friction 1.1 Nm, its own masses) is not
#: franky's model, so a static error of ~1 mm remains.
TRACK_TOL = 3e-3
#: Relative tolerance on the deflection ratio (joint friction, nullspace creep).
RATIO_TOL = 0.10
FORCE = np.array([0.0, 20.0, 0.0])  # N at the TCP, base frame


def _free_hosts() -> list[str]:
    """Loopback addresses, 127.0.0.1 first, whose libfranka port 1337 is free."""
    hosts = []
    for last in range(1, 40):
        host = f"127.0.0.{last}"
        with socket.socket() as sock:
            try:
                sock.bind((host, 1337))
            except OSError:
                continue
        hosts.append(host)
    return hosts


class SimServer:
    """The franky-sim subprocess: its host, and the external force it applies."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, str(SERVER), *_free_hosts()],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        line: list[str] = []
        reader = threading.Thread(target=lambda: line.append(self.proc.stdout.readline()),
                                  daemon=True)
        reader.start()
        reader.join(30.0)
        words = line[0].split() if line else []
        if len(words) != 2 or words[0] != "READY":
            self.stop()
            pytest.fail(f"franky-sim did not start: {line!r}")
        self.host = words[1]
        threading.Thread(target=self.proc.stdout.read, daemon=True).start()  # drain
        with socket.create_connection((self.host, 1337), timeout=5.0):
            pass  # it accepts connections

    def force(self, f: np.ndarray) -> None:
        """Apply ``f`` (3,) N at the TCP from the next simulation step on."""
        self.proc.stdin.write("force {} {} {}\n".format(*map(float, f)))
        self.proc.stdin.flush()

    def stop(self) -> None:
        """Close stdin (the server ends), then terminate or kill it if it does not."""
        try:
            self.proc.stdin.close()
            self.proc.wait(5.0)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture(scope="module")
def server():
    srv = SimServer()
    try:
        yield srv
    finally:
        srv.stop()


def _hold(layer: SafetyLayer, cmd: Command, seconds: float) -> np.ndarray:
    """Send ``cmd`` every period for ``seconds``; TCP positions of the last 0.1 s (n, 3)."""
    robot = layer.backend
    ticks = round(seconds / robot.control_period)
    tail = []
    for i in range(ticks):
        state = robot.state()
        layer.send(cmd, state.time)
        robot.advance()
        if i >= ticks - 100:
            tail.append(state.position)
    return np.array(tail)


def test_robot_check_succeeds(server):
    out = subprocess.run([sys.executable, "-m", "vistiff.cli", "robot", "check", "--backend",
                          "franky", "--host", server.host, "--json"],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stdout + out.stderr
    info = json.loads(out.stdout)
    assert info["connection"] == f"connected to {server.host}"
    assert len(info["q"]) == 7 and len(info["dq"]) == 7
    # franky-sim's start pose: the Franka Hand's TCP 0.55 m ahead, 0.52 m up, pointing down.
    np.testing.assert_allclose(info["position"], [0.554, 0.0, 0.521], atol=0.01)
    assert abs(info["orientation"][1]) > 0.99


def test_commands_move_tcp_to_target(server):
    with FrankyBackend(server.host, realtime=False) as robot:
        layer = SafetyLayer(robot)
        start = robot.state()
        target = start.position + np.array([-0.03, 0.05, -0.02])
        cmd = Command(target, start.orientation, stiffness=[2000.0] * 3 + [200.0] * 3)
        tail = _hold(layer, cmd, 1.5)
        error = float(np.linalg.norm(tail[-1] - target))
        print(f"\nfranky-sim tracking: |TCP - target| = {1e3 * error:.2f} mm after 1.5 s "
              f"(move {1e3 * np.linalg.norm(target - start.position):.1f} mm at 2000 N/m)")
        assert error < TRACK_TOL
        assert layer.counts["speed"] > 0  # the 62 mm step was paced at 0.5 m/s


def test_stiffness_step_changes_deflection(server):
    """Deflection under 20 N at the TCP, 500 vs 1500 N/m: ratio 3 (spring law F = K d)."""
    stiffness = (500.0, 1500.0)
    deflection = []
    with FrankyBackend(server.host, realtime=False) as robot:
        layer = SafetyLayer(robot)
        start = robot.state()
        for k in stiffness:
            cmd = Command(start.position, start.orientation, stiffness=[k] * 3 + [150.0] * 3)
            rest = _hold(layer, cmd, 0.8).mean(axis=0)
            server.force(FORCE)
            try:
                pushed = _hold(layer, cmd, 1.0).mean(axis=0)
            finally:
                server.force(np.zeros(3))
            deflection.append(float((pushed - rest) @ FORCE / np.linalg.norm(FORCE)))
    ratio = deflection[0] / deflection[1]
    print(f"\nfranky-sim stiffness step: deflection {1e3 * deflection[0]:.2f} mm at "
          f"{stiffness[0]:g} N/m, {1e3 * deflection[1]:.2f} mm at {stiffness[1]:g} N/m "
          f"(F/K: {1e3 * 20 / stiffness[0]:.1f}, {1e3 * 20 / stiffness[1]:.1f} mm); "
          f"ratio {ratio:.3f}, expected {stiffness[1] / stiffness[0]:g}")
    assert ratio == pytest.approx(stiffness[1] / stiffness[0], rel=RATIO_TOL)


def test_safety_layer_clips_workspace_before_the_robot(server):
    limits = SafetyLimits()
    with FrankyBackend(server.host, realtime=False) as robot:
        layer = SafetyLayer(robot, limits)
        start = robot.state()
        outside = np.array([1.2, 0.0, start.position[2]])  # 0.4 m beyond x_max = 0.8
        cmd = Command(outside, start.orientation, stiffness=[1000.0] * 3 + [100.0] * 3)
        sent = []
        for _ in range(300):
            state = robot.state()
            sent.append(layer.send(cmd, state.time).position)
            robot.advance()
        reference = robot._tracker.motion.get_reference().target.translation
        assert layer.counts["workspace"] == 300
        assert np.all(np.array(sent) <= limits.workspace_max + 1e-12)
        assert np.all(np.asarray(reference) <= limits.workspace_max + 1e-12)
        assert robot.state().position[0] < limits.workspace_max[0] + 0.005
