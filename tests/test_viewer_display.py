"""``vistiff view`` and ``vistiff teach`` on a real X display (Xvfb), driven by xdotool.

Each test starts its own Xvfb (on a free display number, ``-displayfd``) and MuJoCo's GLFW
viewer on it (Mesa's llvmpipe renders), takes screenshots with Pillow's XCB grabber and
types with ``xdotool`` as a user at a keyboard would. Where Xvfb or xdotool is not
installed (``.ci/run`` installs them with apt), the tests are skipped with the reason.
"""

from __future__ import annotations

import os
import queue
import select
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from vistiff.data import load_demos
from vistiff.teach import KeyboardDevice, StiffnessInterface

MISSING = [tool for tool in ("Xvfb", "xdotool") if shutil.which(tool) is None]
pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    bool(MISSING), reason=f"{' and '.join(MISSING)} not installed (apt-get install xvfb "
                          "xdotool): no X display to test the viewer on")]
WAIT_S = 90.0  # starting vistiff compiles its kernels: generous under load


@pytest.fixture
def display() -> Iterator[dict[str, str]]:
    """A fresh Xvfb; yields the environment for programs to run on it."""
    from PIL import features

    if not features.check("xcb"):
        pytest.skip("Pillow was built without XCB: no screenshots")
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24", "+extension",
         "GLX", "-nolisten", "tcp", "-br"], pass_fds=(write,), stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        ready, _, _ = select.select([read], [], [], 20.0)
        number = os.read(read, 16).decode().strip() if ready else ""
        if not number:
            pytest.fail("Xvfb did not report a display number within 20 s")
        yield {**os.environ, "DISPLAY": f":{number}", "MUJOCO_GL": "glfw",
               "PYTHONUNBUFFERED": "1"}
    finally:
        os.close(read)
        server.terminate()
        server.wait(timeout=10)


def _grab(env: dict[str, str]) -> np.ndarray:
    from PIL import ImageGrab

    return np.asarray(ImageGrab.grab(xdisplay=env["DISPLAY"]).convert("RGB")).astype(int)


def _xdotool(env: dict[str, str], *args: str, timeout: float = 10.0) -> str:
    return subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True,
                          timeout=timeout, check=True).stdout


def _window(env: dict[str, str]) -> tuple[str, tuple[int, int, int, int]]:
    """The visible MuJoCo viewer window: its id and (x, y, width, height) in pixels."""
    wid = _xdotool(env, "search", "--sync", "--onlyvisible", "--name", "^MuJoCo",
                   timeout=WAIT_S).split()[0]
    geo = dict(line.split("=") for line in
               _xdotool(env, "getwindowgeometry", "--shell", wid).split())
    return wid, tuple(int(geo[k]) for k in ("X", "Y", "WIDTH", "HEIGHT"))


class _Vistiff:
    """``vistiff ARGS`` on the display; its output lines arrive on a queue."""

    def __init__(self, env: dict[str, str], *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "vistiff.cli", *args], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line)

    def wait_for(self, text: str, timeout: float = WAIT_S) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if text in self.lines.get(timeout=0.2):
                    return
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
        pytest.fail(f"no {text!r} from vistiff within {timeout} s: {''.join(self.output)}")

    def finish(self, timeout: float = WAIT_S) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            pytest.fail(f"vistiff did not end within {timeout} s: {''.join(self.output)}")

    def __enter__(self) -> _Vistiff:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def _robot_white(shot: np.ndarray) -> np.ndarray:
    """Pixels of the Panda's white links: bright and grey."""
    return (shot.min(axis=2) > 150) & (np.ptp(shot, axis=2) < 30)


def _robot_shown(env: dict[str, str], empty: np.ndarray) -> np.ndarray:
    """A screenshot once MuJoCo has drawn the robot (it draws a moment after mapping)."""
    end, shot = time.monotonic() + WAIT_S, empty
    while time.monotonic() < end and _robot_white(shot).mean() < 0.005:
        time.sleep(0.25)
        shot = _grab(env)
    return shot


def test_view_shows_the_robot_and_the_expert_moves_it(display, tmp_path) -> None:
    empty = _grab(display)
    with _Vistiff(display, "view", "lift", "--expert") as vistiff:
        wid, (x, y, w, h) = _window(display)
        shot = _robot_shown(display, empty)
        time.sleep(1.5)
        later = _grab(display)
        _xdotool(display, "windowfocus", "--sync", wid)
        _xdotool(display, "key", "ctrl+q")  # MuJoCo's viewer closes on Ctrl+Q
        assert vistiff.finish() == 0, "".join(vistiff.output)
    from PIL import Image

    Image.fromarray(shot.astype(np.uint8)).save(tmp_path / "view.png")
    changed = np.any(shot != empty, axis=2)
    inside = np.zeros_like(changed)
    inside[y:y + h, x:x + w] = True
    assert changed[inside].mean() > 0.5  # the window is drawn, not blank
    assert not changed[~inside].any()  # and nothing outside it
    window = shot[y:y + h, x:x + w]
    white = _robot_white(window)
    overlay = np.zeros_like(white)  # the help text (white too) sits top left
    overlay[:h // 4, :w // 2] = True
    assert white[~overlay].mean() > 0.015, f"robot white {white[~overlay].mean():.4f}"
    table = ((window[..., 0] > window[..., 1] + 20) & (window[..., 1] > window[..., 2] + 10))
    assert table.mean() > 0.1  # the brown table top
    moved = np.any(later[y:y + h, x:x + w] != window, axis=2) & ~overlay
    assert moved.mean() > 0.002, "the expert did not move the arm"


def test_view_policy_shows_a_trained_run_moving_the_arm(display, tmp_path) -> None:
    """A tiny ``vistiff train`` run (300 random atomic steps) acting in the viewer: its
    deterministic primitives move the arm, and each finished episode is reported."""
    torch = pytest.importorskip("torch")  # noqa: F841  (training and the policy need it)
    from vistiff.rl.train import TrainConfig, train

    run = tmp_path / "run"
    train(run, TrainConfig(task="lift", steps=300, seed=3, random_steps=300,
                           eval_every=10_000, eval_episodes=1, checkpoint_every=300,
                           sac={"hidden": 32, "batch_size": 16, "lr": 1e-3}),
          show_progress=False)
    empty = _grab(display)
    shots: dict[str, list[np.ndarray]] = {"hold": [], "policy": []}
    for who in shots:  # the home pose held, then the policy from the same seed
        args = ["--policy", str(run / "policy.npz")] if who == "policy" else []
        with _Vistiff(display, "view", "lift", *args) as vistiff:
            wid, (x, y, w, h) = _window(display)
            shots[who].append(_robot_shown(display, empty)[y:y + h, x:x + w])
            # Held: a second look a moment later. The policy: screenshots through a whole
            # episode played in the viewer.
            end = time.monotonic() + (1.0 if who == "hold" else WAIT_S)
            while time.monotonic() < end and "episode seed 0:" not in "".join(vistiff.output):
                time.sleep(0.5)
                shots[who].append(_grab(display)[y:y + h, x:x + w])
            _xdotool(display, "windowfocus", "--sync", wid)
            _xdotool(display, "key", "ctrl+q")
            assert vistiff.finish() == 0, "".join(vistiff.output)
    output = "".join(vistiff.output)
    assert "(lift, impedance) acting from seed 0" in output and "episode seed 0:" in output
    overlay = np.zeros(shots["hold"][0].shape[:2], dtype=bool)  # the help text, top left
    overlay[:h // 4, :w // 2] = True
    # Where the arm was at home and where the policy took it, the pixels differ; held,
    # they do not.
    home = shots["hold"][0]
    still = max((np.any(shot != home, axis=2) & ~overlay).mean() for shot in shots["hold"])
    moved = [(np.any(shot != home, axis=2) & ~overlay).mean() for shot in shots["policy"]]
    from PIL import Image

    Image.fromarray(shots["policy"][int(np.argmax(moved))].astype(np.uint8)).save(
        tmp_path / "view_policy.png")
    assert all(_robot_white(shot)[~overlay].mean() > 0.015 for shot in shots["policy"])
    assert still < 0.001, f"the held arm moved ({still:.4f})"
    assert max(moved) > 0.005, f"the policy did not move the arm (at most {max(moved):.4f})"


def test_teach_records_what_the_keyboard_typed(display, tmp_path) -> None:
    out = tmp_path / "demo.h5"
    presses_x, presses_k = 12, 8
    with _Vistiff(display, "teach", "lift", "--device", "keyboard", "--seconds", "4",
                  "--out", str(out)) as vistiff:
        vistiff.wait_for("recording")
        wid, _ = _window(display)
        _xdotool(display, "windowfocus", "--sync", wid)
        _xdotool(display, "key", "--delay", "60", "--repeat", str(presses_x), "Left")
        _xdotool(display, "key", "--delay", "60", "--repeat", str(presses_k), "minus")
        assert vistiff.finish() == 0, "".join(vistiff.output)
    assert "demonstration appended" in "".join(vistiff.output)
    (demo,) = load_demos(out, allow_incomplete=False)
    # Left moves the target +x by one step per press; the TCP followed it there.
    travel = demo["cmd_pos"][-1] - demo["cmd_pos"][0]
    np.testing.assert_allclose(travel, [presses_x * KeyboardDevice.STEP, 0, 0], atol=1e-9)
    moved = demo["tcp_pos"][-1] - demo["tcp_pos"][0]
    assert moved[0] > 0.8 * presses_x * KeyboardDevice.STEP and abs(moved[1]) < 0.01
    # Each "-" lowers the channel by 0.25 V; the potentiometer law gives the stiffness. A
    # software-rendered viewer handles key events once a frame (~3 per second under
    # Xvfb), so presses may land together: every level is on the law's grid, not each.
    k = demo["cmd_stiffness"][:, 0]
    law = StiffnessInterface()
    levels = [law(5.0 - KeyboardDevice.CHANNEL_STEP * i)[0] for i in range(presses_k + 1)]
    assert k[0] == levels[0] and k[-1] == pytest.approx(levels[-1])
    assert np.all(np.diff(k) <= 0)
    assert all(np.isclose(levels, v).any() for v in np.unique(k))
