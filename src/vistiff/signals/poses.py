"""Stamped object poses from a tracker's network stream or a recording, and none used once
stale (numpy only; the simulation as a tracker is :mod:`vistiff.backends.objects`).

A source gives the latest :class:`ObjectPose` of each named object (:meth:`ObjectSource.
latest`); :func:`fresh_poses` refuses a missing or stale one with the reason
(:class:`~vistiff.errors.StalePoseError`), which a caller turns into a hold. Velocities
come from :class:`PoseFilter`, the same filter whatever the source. Users: a policy's
objects (:mod:`vistiff.backends.objects`), a tutor's tracked hand
(:mod:`vistiff.teach.tracked_hand`).

The stream format (UDP datagrams on ``host:port``, one JSON object each, UTF-8), as a
motion-capture system, an AprilTag tracker or a ROS bridge would send it::

    {"t": 12.345, "objects": {"cube": {"p": [0.5, 0.0, 0.02], "q": [1, 0, 0, 0]}}}

``t`` is the capture time on the sender's clock, s; ``p`` the position in the robot's base
frame, m; ``q`` the orientation, unit quaternion w-x-y-z. A datagram that is not such an
object, or holds a non-finite or non-unit value, is dropped and counted (``rejected``,
with the last reason). A pose's age is judged by its arrival on this machine's monotonic
clock, so sender clocks need no synchronisation; latency before the send is the
tracker's own. A recording is the same objects, one per line (JSONL),
replayed by their ``t``.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.errors import InvalidArgumentError, StalePoseError


@dataclass(frozen=True)
class ObjectPose:
    """One object's pose at one instant.

    Attributes
    ----------
    position : (3,) array
        m, robot base frame.
    quaternion : (4,) array
        Unit quaternion w-x-y-z.
    stamp : float
        When it was measured, s, on the clock of :meth:`ObjectSource.now`.
    """

    position: np.ndarray
    quaternion: np.ndarray
    stamp: float


class ObjectSource(Protocol):
    """Where a policy's object poses come from."""

    def now(self) -> float:
        """The clock the poses' stamps are on, s."""

    def latest(self) -> dict[str, ObjectPose]:
        """The latest pose of every object heard of."""


def fresh_poses(source: ObjectSource, names: tuple[str, ...],
                max_age: float) -> dict[str, ObjectPose]:
    """The latest poses of ``names``, each at most ``max_age`` s old.

    Raises
    ------
    StalePoseError
        An object never seen, or last seen more than ``max_age`` s ago (named, with its age).
    """
    poses, now = source.latest(), source.now()
    for name in names:
        if name not in poses:
            raise StalePoseError(f"no pose of {name!r} has arrived (objects heard: "
                                 f"{sorted(poses) or 'none'})", name, np.inf)
        age = now - poses[name].stamp
        if age > max_age:
            raise StalePoseError(f"the pose of {name!r} is {1000 * age:.0f} ms old, beyond "
                                 f"the {1000 * max_age:.0f} ms allowed", name, age)
    return {n: poses[n] for n in names}


def _pose(raw: object, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) of one object entry, checked: finite, 3 and 4 values, q a unit quaternion."""
    if not isinstance(raw, dict) or set(raw) != {"p", "q"}:
        raise ValueError(f"{where} must be {{'p': [x, y, z], 'q': [w, x, y, z]}}")
    p = np.asarray(raw["p"], dtype=np.float64)
    q = np.asarray(raw["q"], dtype=np.float64)
    if p.shape != (3,) or q.shape != (4,):
        raise ValueError(f"{where} has p of shape {p.shape} and q of {q.shape}, not (3,), (4,)")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        raise ValueError(f"{where} holds NaN or inf")
    if abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise ValueError(f"{where}: q is not a unit quaternion (norm {np.linalg.norm(q):.4f})")
    return p, q


def parse_message(text: str) -> tuple[float, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """A stream message: (``t``, object → (p, q)); ValueError naming what is wrong."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not JSON ({exc.msg})") from exc
    if not isinstance(doc, dict) or set(doc) != {"t", "objects"} or not isinstance(
            doc["objects"], dict) or not doc["objects"]:
        raise ValueError("a message is {'t': seconds, 'objects': {name: {'p': …, 'q': …}}}")
    t = doc["t"]
    if isinstance(t, bool) or not isinstance(t, int | float) or not np.isfinite(t):
        raise ValueError(f"t must be a finite number of seconds, got {t!r}")
    return float(t), {str(n): _pose(v, f"object {n!r}") for n, v in doc["objects"].items()}


def message(t: float, poses: dict[str, tuple[np.ndarray, np.ndarray]]) -> bytes:
    """The stream message for ``poses`` (object → (p, q)) captured at ``t``, encoded."""
    return json.dumps({"t": float(t), "objects": {
        n: {"p": np.asarray(p, float).tolist(), "q": np.asarray(q, float).tolist()}
        for n, (p, q) in poses.items()}}).encode()


class UDPObjectSource:
    """Poses from a tracker's UDP stream (the module's format), received in a thread.

    Parameters
    ----------
    port : int
        Port to listen on (0: any free one, see :attr:`port`).
    host : str
        Address to bind (``"127.0.0.1"``: this machine only).
    """

    def __init__(self, port: int = 0, host: str = "127.0.0.1") -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise InvalidArgumentError(f"cannot listen for object poses on {host}:{port} "
                                       f"({exc})") from exc
        self._sock.settimeout(0.05)
        self.host, self.port = host, self._sock.getsockname()[1]
        self._poses: dict[str, ObjectPose] = {}
        self._lock = threading.Lock()
        self.received = self.rejected = 0
        self.last_rejection = ""
        self._running = True
        self._thread = threading.Thread(target=self._listen, daemon=True)
        self._thread.start()

    def now(self) -> float:
        """This machine's monotonic clock, s: poses are stamped on arrival."""
        return time.monotonic()

    def latest(self) -> dict[str, ObjectPose]:
        """The latest pose of every object heard of."""
        with self._lock:
            return dict(self._poses)

    def _listen(self) -> None:
        while self._running:
            try:
                data = self._sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            arrival = time.monotonic()
            try:
                _, objects = parse_message(data.decode("utf-8", errors="strict"))
            except (ValueError, UnicodeDecodeError) as exc:
                with self._lock:
                    self.rejected += 1
                    self.last_rejection = str(exc)
                continue
            with self._lock:
                self.received += 1
                for name, (p, q) in objects.items():
                    self._poses[name] = ObjectPose(p, q, arrival)

    def close(self) -> None:
        """Stop listening."""
        self._running = False
        self._thread.join(timeout=1.0)
        self._sock.close()


class RecordedObjectSource:
    """Poses replayed from a recording (JSONL of stream messages) by their ``t``: the first
    message at the first :meth:`latest` call, the rest as their times come.

    Raises
    ------
    InvalidArgumentError
        A missing file, or a line that is not a stream message (its number and the reason).
    """

    def __init__(self, path: str | Path) -> None:
        p = Path(path)
        if not p.is_file():
            raise InvalidArgumentError(f"no recording of object poses at {p}")
        self._rows = []
        for i, line in enumerate(p.read_text().splitlines(), start=1):
            if line.strip():
                try:
                    self._rows.append(parse_message(line))
                except ValueError as exc:
                    raise InvalidArgumentError(f"{p}:{i}: {exc}") from exc
        if not self._rows:
            raise InvalidArgumentError(f"{p} holds no object poses")
        self._start: float | None = None

    def now(self) -> float:
        """Seconds since the replay began (the first :meth:`latest`)."""
        return 0.0 if self._start is None else time.monotonic() - self._start

    def latest(self) -> dict[str, ObjectPose]:
        """The latest pose of every object whose time has come."""
        if self._start is None:
            self._start = time.monotonic()
        t0, now = self._rows[0][0], self.now()
        out: dict[str, ObjectPose] = {}
        for t, objects in self._rows:
            if t - t0 > now:
                break
            for name, (p, q) in objects.items():
                out[name] = ObjectPose(p, q, t - t0)
        return out


class PoseFilter:
    """Velocity from stamped positions: a finite difference through a first-order low-pass
    of time constant ``tau`` s, the same filter for every source (simulation included).

    ``update(position, stamp)`` returns the filtered velocity (3,) m/s; a repeated stamp
    (no new measurement) returns the last velocity unchanged.
    """

    def __init__(self, tau: float = 0.05) -> None:
        self.tau = finite_scalar("tau", tau, 0.0)
        self.reset()

    def reset(self) -> None:
        """Forget the history."""
        self._p: np.ndarray | None = None
        self._t = -np.inf
        self.velocity = np.zeros(3)

    def update(self, position: np.ndarray, stamp: float) -> np.ndarray:
        """The filtered velocity after a measurement at ``stamp`` s."""
        p = np.asarray(position, dtype=np.float64)
        if self._p is not None and stamp > self._t:
            dt = stamp - self._t
            raw = (p - self._p) / dt
            alpha = 1.0 if self.tau == 0 else dt / (self.tau + dt)
            self.velocity = self.velocity + alpha * (raw - self.velocity)
        if self._p is None or stamp > self._t:
            self._p, self._t = p.copy(), float(stamp)
        return self.velocity.copy()
