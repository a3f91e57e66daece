"""Object poses for a policy that observes objects (DESIGN: an ``ObjectSource``): the
simulation as a tracker here; a tracker's UDP stream and a recording in
:mod:`vistiff.signals.poses`, whose names this module also offers.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.signals.poses import (
    ObjectPose,
    ObjectSource,
    PoseFilter,
    RecordedObjectSource,
    UDPObjectSource,
    fresh_poses,
    message,
    parse_message,
)

__all__ = ["ObjectPose", "ObjectSource", "PoseFilter", "RecordedObjectSource",
           "SimObjectSource", "UDPObjectSource", "fresh_poses", "message", "object_source",
           "parse_message"]


def object_source(spec: str) -> ObjectSource:
    """The source that ``--objects`` names: ``udp:PORT`` (a tracker's stream on this
    machine, :class:`UDPObjectSource`) or ``file:PATH`` (a JSONL recording replayed by
    its stamps, :class:`RecordedObjectSource`).

    Raises
    ------
    InvalidArgumentError
        Another form, a port outside 1–65535 or one in use, or a missing file.
    """
    from vistiff.errors import InvalidArgumentError

    kind, _, arg = str(spec).partition(":")
    if kind == "udp" and arg.isdigit() and 0 < int(arg) < 65536:
        return UDPObjectSource(port=int(arg))
    if kind == "file" and arg:
        return RecordedObjectSource(arg)
    raise InvalidArgumentError(f"--objects must be udp:PORT (1-65535, a tracker's stream on "
                               f"this machine) or file:PATH (a JSONL recording), got {spec!r}")


class SimObjectSource:
    """Poses of simulated bodies as a tracker would deliver them: every ``period`` s, each
    ``latency`` s late, with Gaussian noise on position (m) and orientation (rad).

    Parameters
    ----------
    task : vistiff.tasks.Task
        The scene; ``bodies`` maps object names to its body names.
    bodies : dict of str
        Object name → MuJoCo body name.
    period, latency, position_noise, angle_noise : float
        Tracker period and latency, s; noise standard deviations, m and rad.
    rng : numpy.random.Generator, optional
        Source of the noise.
    """

    def __init__(self, task, bodies: dict[str, str], period: float = 0.0, latency: float = 0.0,
                 position_noise: float = 0.0, angle_noise: float = 0.0,
                 rng: np.random.Generator | None = None) -> None:
        self.task = task
        self.ids = {n: task.model.body(b).id for n, b in bodies.items()}
        self.period = finite_scalar("period", period, 0.0)
        self.latency = finite_scalar("latency", latency, 0.0)
        self.sigma_p = finite_scalar("position_noise", position_noise, 0.0)
        self.sigma_a = finite_scalar("angle_noise", angle_noise, 0.0)
        self.rng = rng or np.random.default_rng(0)
        self._captured: deque[tuple[float, dict[str, ObjectPose]]] = deque()
        self._next = -np.inf

    def now(self) -> float:
        """The simulation's time, s."""
        return float(self.task.time)

    def capture(self) -> None:
        """Take a measurement now if the tracker's period has passed (call every step)."""
        t = self.now()
        if self._captured and t < self._captured[-1][0]:  # the task was reset
            self._captured.clear()
            self._next = -np.inf
        if t < self._next:
            return
        self._next = t + self.period
        poses = {}
        for name, b in self.ids.items():
            p = self.task.data.xpos[b] + self.rng.normal(0.0, self.sigma_p, 3)
            q = _perturbed(self.task.data.xquat[b], self.rng, self.sigma_a)
            poses[name] = ObjectPose(p, q, t)
        self._captured.append((t, poses))

    def latest(self) -> dict[str, ObjectPose]:
        """The newest measurement delivered by now (taken ≥ ``latency`` s ago)."""
        self.capture()
        now = self.now()
        while len(self._captured) > 1 and self._captured[1][0] <= now - self.latency:
            self._captured.popleft()
        t, poses = self._captured[0]
        return poses if t <= now - self.latency + 1e-12 else {}


def _perturbed(q: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    """``q`` (w-x-y-z) turned by a random rotation of angle ~ N(0, σ) per axis."""
    q = np.asarray(q, dtype=np.float64).copy()
    if sigma <= 0:
        return q
    from vistiff._quat import from_rotvec, mul

    return mul(from_rotvec(rng.normal(0.0, sigma, 3)), q)
