"""End to end through real libfranka protocol software: franky (client) ↔ franky-sim (server).

The suite starts franky-sim's MuJoCo server itself (``tests/franky_sim_server.py``, a
subprocess on a loopback address, port 1337 as libfranka fixes it) and stops it in the
fixture's finalizer. Then, through :class:`vistiff.backends.FrankyBackend` and the
safety layer:

- ``vistiff robot check --backend franky --host H`` succeeds;
- Commands move the simulated TCP to a target within ``TRACK_TOL``;
- a stiffness step changes the deflection under a known external force at the TCP
  (applied by the server in MuJoCo) by the inverse stiffness ratio within ``RATIO_TOL``;
- a Command outside the workspace is clipped before it reaches franky;
- ``vistiff play`` of a groove-like periodic skill (a learned DMP, the groove
  experiment's player) moves the simulated TCP along the learned path within
  ``PATH_TOL``.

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
from helpers import free_loopback_hosts

pytest.importorskip("franky", reason="franky-control is not installed (pip install "
                    "'vistiff[franky]'); no wheel for this platform?")
pytest.importorskip("franky_sim", reason="franky-sim is not installed (pip install franky-sim)")

from vistiff import Command  # noqa: E402
from vistiff.backends import FrankyBackend, SafetyLayer, SafetyLimits  # noqa: E402
from vistiff.backends.pandapy import PandaPyBackend, bundled_libfranka  # noqa: E402
from vistiff.backends.play import play  # noqa: E402
from vistiff.errors import UnsupportedCommandError  # noqa: E402
from vistiff.experiments.groove import _player as groove_player  # noqa: E402
from vistiff.skills import PeriodicDMP, load_skill, save_skill  # noqa: E402

pytestmark = pytest.mark.slow

SERVER = Path(__file__).parent / "franky_sim_server.py"
#: m: distance of the settled TCP from the target after a 6.2 cm move at 2000 N/m. The
#: franky-sim arm's MuJoCo model (joint friction 1.1 Nm, its own masses) is not
#: franky's model, so a static error of ~1 mm remains.
TRACK_TOL = 3e-3
#: Relative tolerance on the deflection ratio (joint friction, nullspace creep).
RATIO_TOL = 0.10
FORCE = np.array([0.0, 20.0, 0.0])  # N at the TCP, base frame
#: m: largest distance of the played TCP from the learned path over the last cycle, and
#: the mean. franky-sim's FR3 has Coulomb joint friction (MuJoCo ``frictionloss`` 1.14 Nm
#: on joints 1-4, 0.25-0.76 Nm on the wrist) that franky's model does not compensate:
#: some 10 N at the TCP, against 1000-2000 N/m, so the TCP cuts the turns short by 5-7 mm;
#: a loaded machine (the Python loop missing ticks) adds to it.
PATH_TOL = 12e-3
PATH_MEAN_TOL = 5e-3
#: s: the groove-like skill's period (the groove experiment's is 10 s; 2 s keeps the test short).
SKILL_PERIOD = 2.0
#: The research-interface protocol franky-sim 1.0.4 speaks (its RobotServer's version; an
#: FR3 with system version ≥ 5.9.0). franky 2.0's libfranka 0.21.2 connects with it too.
FRANKY_SIM_PROTOCOL = 10


class SimServer:
    """The franky-sim subprocess: its host, and the external force it applies."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, str(SERVER), *free_loopback_hosts()],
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


def _groove_like_skill(path: Path) -> np.ndarray:
    """Fit and save a groove-like periodic skill; return its learned path (n, 3), m.

    A slide of ±3 cm along x with a 3 cm sideways excursion, 1 cm below franky-sim's
    start pose, with the stiffness along the slide high (2000 N/m) at the ends and
    lower (1000 N/m) in the middle, 2000 N/m across it, learned by a 6-channel
    PeriodicDMP and played through the groove experiment's player (tool down, stiffness
    kept in its 0–2000 N/m range). The learned path is the DMP's own reproduction over
    one period, at 1 ms.
    """
    t = np.arange(0.0, 2 * SKILL_PERIOD, 0.002)
    phi = 2 * np.pi * t / SKILL_PERIOD
    k = 1500.0 + 500.0 * np.cos(2 * phi)
    y = np.column_stack([0.55 + 0.03 * np.sin(phi), 0.015 * (1.0 - np.cos(phi)),
                         np.full_like(t, 0.51), k, np.full_like(t, 2000.0),
                         np.full_like(t, 2000.0)])
    save_skill(path, groove_player(PeriodicDMP(6).fit(t, y, omega=2 * np.pi / SKILL_PERIOD)))
    player = load_skill(path)
    player.reset()
    return np.array([player.step(0.001).position for _ in range(int(SKILL_PERIOD * 1000))])


def _path_error(tcp: np.ndarray, learned: np.ndarray) -> np.ndarray:
    """Distance, m, of each TCP sample (n, 3) from the nearest point of ``learned`` (m, 3)."""
    return np.linalg.norm(tcp[:, None, :] - learned[None, :, :], axis=2).min(axis=1)


def test_play_moves_the_robot_along_the_learned_path(server, tmp_path):
    """``play`` and ``vistiff play`` of a groove-like skill through franky-sim.

    Measured on this machine (6 runs, 2 shared cores): over the last 2 s cycle of a 4 s
    ``play`` (the approach to the start takes ~0.2 s), the TCP stays within 5.1-7.5 mm
    of the learned path (mean 2.8-3.3 mm; tolerances 12 and 5 mm) and slides 47-52 mm
    of the learned 59.5 mm along x: it cuts the turns short, where franky-sim's
    uncompensated joint friction (see ``PATH_TOL``) holds it against 2000 N/m. The
    time-aligned error to the target of the same tick is larger (~10 mm: the TCP lags
    ~0.1 s), so the test measures the distance to the path. The CLI run (1 s) ends
    3.3-3.6 mm from the learned path.
    """
    skill = tmp_path / "skill.npz"
    learned = _groove_like_skill(skill)
    with FrankyBackend(server.host, realtime=False) as robot:
        samples = []
        read = robot.state

        def recording():
            state = read()
            samples.append(state.position)
            return state

        robot.state = recording  # play's safety layer reads the state once per tick
        result = play(skill, robot, duration=4.0)
    tcp = np.array(samples[-int(SKILL_PERIOD * 1000):])
    error = _path_error(tcp, learned)
    print(f"\nfranky-sim play: TCP from the learned path over the last cycle: max "
          f"{1e3 * error.max():.2f} mm, mean {1e3 * error.mean():.2f} mm "
          f"(x span {1e3 * np.ptp(tcp[:, 0]):.1f} mm, learned {1e3 * np.ptp(learned[:, 0]):.1f})")
    assert result["ticks"] == 4000
    assert np.ptp(tcp[:, 0]) > 0.7 * np.ptp(learned[:, 0])  # it slid (nearly) end to end
    assert error.max() < PATH_TOL and error.mean() < PATH_MEAN_TOL
    out = subprocess.run([sys.executable, "-m", "vistiff.cli", "play", str(skill),
                          "--backend", "franky", "--host", server.host, "--duration", "1",
                          "--json"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    cli = json.loads(out.stdout)
    end = _path_error(np.array([cli["tcp_position"]]), learned)[0]
    print(f"vistiff play --backend franky: {cli['ticks']} ticks, TCP "
          f"{1e3 * end:.2f} mm from the learned path")
    assert cli["ticks"] == 1000 and end < PATH_TOL


def test_panda_py_through_franky_sim(server):
    """PandaPyBackend on franky-sim: a non-diagonal stiffness is refused, a move is tracked.

    Runs only where panda-py's bundled libfranka speaks franky-sim's protocol 10 (the
    panda-py wheel for libfranka 0.21.3, from panda-py's release archives). The PyPI
    wheel bundles libfranka 0.9.2 (protocol 5, a Panda/FER): franky-sim answers its
    connect with protocol 10 and libfranka 0.9.2 fails on the state message ("incorrect
    object size"); the test then checks that ``robot check`` says so, and skips.
    """
    pytest.importorskip("panda_py", reason="panda-python is not installed "
                        "(pip install 'vistiff[pandapy]')")
    version, protocol = bundled_libfranka()
    if protocol != FRANKY_SIM_PROTOCOL:
        out = subprocess.run([sys.executable, "-m", "vistiff.cli", "robot", "check",
                              "--backend", "panda-py", "--host", server.host],
                             capture_output=True, text=True, timeout=30)
        assert out.returncode == 1 and f"protocol {protocol}" in " ".join(out.stdout.split())
        reason = (f"panda-py's bundled libfranka {version} speaks research-interface protocol "
                  f"{protocol}, franky-sim speaks {FRANKY_SIM_PROTOCOL}: they cannot talk "
                  "(install panda-py's libfranka 0.21.3 wheel to run this)")
        print(f"\nSKIP: {reason}")
        pytest.skip(reason)
    with PandaPyBackend(server.host, realtime=False) as robot:
        layer = SafetyLayer(robot)
        start = robot.state()
        coupled = np.diag([1000.0] * 3 + [100.0] * 3)
        coupled[0, 1] = coupled[1, 0] = 300.0
        with pytest.raises(UnsupportedCommandError, match="element-wise"):
            robot.send(Command(start.position + 0.05, start.orientation, stiffness=coupled))
        np.testing.assert_allclose(robot.state().position, start.position, atol=2e-3)
        target = start.position + np.array([-0.03, 0.05, -0.02])
        cmd = Command(target, start.orientation, stiffness=[2000.0] * 3 + [200.0] * 3)
        tail = _hold(layer, cmd, 1.5)
    error = float(np.linalg.norm(tail[-1] - target))
    print(f"\npanda-py on franky-sim: |TCP - target| = {1e3 * error:.2f} mm after 1.5 s")
    assert error < 2 * TRACK_TOL


def test_losing_the_connection_during_play_stops_with_the_reason(tmp_path):
    """The server dies mid-skill: the next control period raises a ``BackendError`` that
    says why, within franky's own timeout, instead of the loop going on or hanging."""
    import time

    from vistiff.backends.play import producer
    from vistiff.errors import BackendError

    skill = tmp_path / "skill.npz"
    _groove_like_skill(skill)
    lost = SimServer()
    ticks = {"n": 0, "killed_at": None}
    try:
        # As `vistiff play` does: the backend as a context manager, whose close after the
        # error only logs (the link is gone, so stopping franky's tracker fails too).
        with pytest.raises(BackendError) as info, \
                FrankyBackend(lost.host, realtime=False) as robot:
            make = producer(load_skill(skill), robot.control_period)

            def dying(state):
                ticks["n"] += 1
                if ticks["n"] == 500:
                    lost.proc.kill()
                    ticks["killed_at"] = time.monotonic()
                return make(state)

            SafetyLayer(robot).run(dying, 20.0)
        waited = time.monotonic() - ticks["killed_at"]
        print(f"\nlost connection: {info.value} (raised {waited:.2f} s after the kill)")
        assert "link to the robot is lost" in str(info.value) and waited < 10.0
    finally:
        lost.stop()
