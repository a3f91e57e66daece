"""The on-screen help of view and teach, the keyboard device and the overlay's pacing.

No display needed: the viewer is replaced by a recorder of ``set_texts`` calls (the real
viewer is tested under Xvfb in ``test_viewer_display.py``).
"""

from __future__ import annotations

import numpy as np

import vistiff
from vistiff.teach import KeyboardDevice
from vistiff.teach.overlay import LiveOverlay, teach_overlay, view_overlay

LEFT, RIGHT, UP, PGUP, MINUS, EQUAL, KP_MINUS = 263, 262, 265, 266, 45, 61, 333


def test_keys_move_the_target_and_set_the_channel() -> None:
    dev = KeyboardDevice(speed=0.05)
    dev.reset(np.zeros(3))
    for key in (LEFT, LEFT, UP, PGUP, MINUS, KP_MINUS, MINUS, EQUAL):
        dev.key_callback(key)
    assert dev.channel == 5.0 - 2 * KeyboardDevice.CHANNEL_STEP
    travel = sum(dev.read(0.0, 0.001).delta_pos for _ in range(1000))  # 1 s at ≤ 5 cm/s
    np.testing.assert_allclose(travel, np.array([2, -1, 1]) * KeyboardDevice.STEP)
    for _ in range(40):
        dev.key_callback(EQUAL)
    assert dev.channel == 5.0  # clipped at v_max


def test_teach_help_lists_the_keys_and_the_stiffness_in_force() -> None:
    task = vistiff.make("lift", seed=0)
    task.controller.set_stiffness(np.array([720.0, 720.0, 720.0, 200.0, 200.0, 200.0]))
    dev = KeyboardDevice()
    for _ in range(8):
        dev.key_callback(MINUS)
    labels, values = teach_overlay(task, dev, elapsed=1.5, seconds=30.0)
    assert len(labels.splitlines()) == len(values.splitlines())
    for keys, action in KeyboardDevice.HELP:
        assert keys in labels and action in values
    assert "720 720 720 N/m, 200 200 200 Nm/rad" in values
    assert "3.00 V" in values and "1.5 / 30 s" in values
    labels, values = view_overlay(task, "scripted expert acting")
    assert "expert" in values and "720 720 720 N/m" in values and "Ctrl+Q" in labels


class _Viewer:
    def __init__(self) -> None:
        self.running, self.texts = True, []

    def is_running(self) -> bool:
        return self.running

    def set_texts(self, texts) -> None:
        self.texts.append(texts[2:])


def test_overlay_updates_rarely_and_never_on_a_closed_viewer() -> None:
    viewer, now = _Viewer(), [0.0]
    overlay = LiveOverlay(viewer, period=0.5, clock=lambda: now[0])
    for i, t in enumerate(np.arange(0.0, 2.0, 1 / 60)):  # 60 frames a second for 2 s
        now[0] = t
        overlay.show((f"frame {i}", "x"))
    assert len(viewer.texts) == 4  # at 0, 0.5, 1.0 and 1.5 s
    overlay.show(viewer.texts[-1])
    now[0] = 10.0
    overlay.show(("frame 0", "x"))
    assert len(viewer.texts) == 5
    viewer.running = False
    now[0] = 20.0
    overlay.show(("closed", "x"))
    assert len(viewer.texts) == 5
