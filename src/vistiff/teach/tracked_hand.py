"""Teleoperation from a tracked hand: the sEMG paper's platform (§2.1.2, §3.1.1), where a
motion-capture system streams the tutor's wrist pose and the robot follows its motion.

The pose arrives as an object named ``hand`` on an object-pose stream
(:mod:`vistiff.backends.objects`: UDP in the documented JSON format, or a recording). The
paper's motion calibration maps the tutor's frame into the robot's: with the rotation R
of :class:`~vistiff.signals.MotionCalibration` (fitted from corresponding points, e.g. by
:func:`stroke_calibration`), the target is p_r = p_r(0) + R·(h − h(0)), the motion since
teaching began (``MotionCalibration.relative``). A pose that is missing or older than
``max_age`` holds the target where it is, and the hold is logged.
"""

from __future__ import annotations

import contextlib

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.errors import InvalidArgumentError, StalePoseError
from vistiff.signals import MotionCalibration
from vistiff.signals.poses import fresh_poses
from vistiff.teach.devices import DeviceReading

HAND = "hand"


def stroke_calibration(strokes: dict[str, np.ndarray]) -> MotionCalibration:
    """The tutor-to-robot rotation from hand strokes along the robot's axes.

    Parameters
    ----------
    strokes : dict
        ``"x"``, ``"y"`` (and optionally ``"z"``): each the tracked hand positions (n ≥ 2,
        3) while the tutor moved along that robot axis, m in the tracker's frame.

    Returns
    -------
    MotionCalibration
        Fitted (Kabsch) on the unit stroke directions and the origin.

    Raises
    ------
    InvalidArgumentError
        A missing stroke, one shorter than 5 cm, or strokes that are not apart by ≥ 30°.
    """
    axes = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0], "z": [0.0, 0.0, 1.0]}
    if not {"x", "y"} <= set(strokes):
        raise InvalidArgumentError(f"strokes needs at least 'x' and 'y', got {sorted(strokes)}")
    tutor, robot = [np.zeros(3)], [np.zeros(3)]
    dirs = []
    for name, path in strokes.items():
        if name not in axes:
            raise InvalidArgumentError(f"stroke {name!r}: only x, y and z are robot axes")
        p = np.asarray(path, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
            raise InvalidArgumentError(f"stroke {name!r} must be finite (n ≥ 2, 3) positions")
        d = p[-1] - p[0]
        if np.linalg.norm(d) < 0.05:
            raise InvalidArgumentError(f"stroke {name!r} moved {100 * np.linalg.norm(d):.1f} "
                                       "cm; move at least 5 cm along the robot's axis")
        dirs.append(d / np.linalg.norm(d))
        tutor.append(dirs[-1])
        robot.append(np.asarray(axes[name]))
    if abs(float(dirs[0] @ dirs[1])) > np.cos(np.radians(30)):
        raise InvalidArgumentError("the x and y strokes are less than 30° apart: move along "
                                   "the robot's x, then its y")
    return MotionCalibration().fit(np.array(tutor), np.array(robot))


class TrackedHandDevice:
    """A :class:`~vistiff.teach.Device` following the tracked hand's motion.

    Parameters
    ----------
    source : ObjectSource
        Delivers the ``hand`` pose (UDP stream, recording, or a simulated tracker).
    calibration : MotionCalibration
        Tutor frame → robot frame (its rotation is used; motion is relative).
    max_age : float
        Oldest usable pose, s; older (or none) holds the target.
    scale : float
        K_FF, robot motion per unit of hand motion.
    """

    name = "tracked_hand"

    def __init__(self, source, calibration: MotionCalibration, max_age: float = 0.1,
                 scale: float = 1.0) -> None:
        self.source, self.cal = source, calibration
        self.max_age = finite_scalar("max_age", max_age, 0.0, np.inf, low_open=True)
        self.scale = finite_scalar("scale", scale, 0.0, np.inf, low_open=True)
        self.holds: list[tuple[float, str]] = []

    def reset(self, start_pos: np.ndarray) -> None:
        """Teaching begins: the robot's TCP and the hand's current pose are the origins."""
        self._robot0 = np.asarray(start_pos, dtype=np.float64).copy()
        self._target = self._robot0.copy()
        self._hand0: np.ndarray | None = None
        self._held = False

    def read(self, t: float, dt: float) -> DeviceReading:
        """The target's move since the last reading (0 while the pose is stale)."""
        try:
            hand = fresh_poses(self.source, (HAND,), self.max_age)[HAND].position
        except StalePoseError as exc:
            if not self._held:
                self.holds.append((round(float(t), 4), str(exc)))
            self._held = True
            return DeviceReading()
        self._held = False
        if self._hand0 is None:
            self._hand0 = hand.copy()
        target = self.cal.relative(self.scale * hand, self.scale * self._hand0, self._robot0)
        delta, self._target = target - self._target, target
        return DeviceReading(delta_pos=delta)

    def feedback(self, force: np.ndarray) -> None:
        """A tracked hand renders no force."""


def record_stroke(source, seconds: float, max_age: float = 0.1,
                  clock=None, sleep=None) -> np.ndarray:
    """The hand's tracked positions (n, 3) over ``seconds`` s of ``source``'s clock."""
    import time

    clock = clock or source.now
    sleep = sleep or time.sleep
    end, rows = clock() + seconds, []
    while clock() < end:
        with contextlib.suppress(StalePoseError):  # a stale pose is no point of the stroke
            rows.append(fresh_poses(source, (HAND,), max_age)[HAND].position)
        sleep(0.01)
    if len(rows) < 2:
        raise InvalidArgumentError(f"no fresh pose of {HAND!r} arrived in {seconds:g} s: is "
                                   "the tracker streaming?")
    return np.asarray(rows)


def save_motion(cal: MotionCalibration, path) -> None:
    """Write the calibration's R (3, 3) and p (3,) as JSON."""
    import json
    from pathlib import Path

    Path(path).write_text(json.dumps({"format": "vistiff-motion-calibration-1",
                                      "R": cal.R.tolist(), "p": cal.p.tolist()}) + "\n")


def load_motion(path) -> MotionCalibration:
    """Read :func:`save_motion`'s file; a wrong format or a non-rotation is refused."""
    import json
    from pathlib import Path

    p = Path(path)
    try:
        doc = json.loads(p.read_text())
        r, t = np.asarray(doc["R"], dtype=float), np.asarray(doc["p"], dtype=float)
        ok = doc.get("format") == "vistiff-motion-calibration-1"
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InvalidArgumentError(f"{p} is not a motion calibration ({exc})") from exc
    if not ok or r.shape != (3, 3) or t.shape != (3,) or not np.allclose(
            r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise InvalidArgumentError(f"{p} is not a vistiff motion calibration with a rotation R")
    cal = MotionCalibration()
    cal.R, cal.p = r, t
    return cal
