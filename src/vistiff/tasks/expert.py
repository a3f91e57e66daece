"""Scripted experts: waypoint plans with a stiffness per segment, and a runner.

An expert is any callable ``policy(task) -> Command``. :class:`ScriptedExpert`
builds a plan of :class:`Segment` s when it is first called after a reset (so
it can read the randomised object poses) and interpolates between them with a
minimum-jerk profile; a segment may hold its target until a condition holds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.command import Command
from vistiff.tasks.base import Task

Vec = np.ndarray


@dataclass
class Segment:
    """Move to ``pos``/``quat`` in ``duration`` s with ``stiffness``, then maybe wait.

    Parameters
    ----------
    pos : (3,) array
        Target TCP position at the end of the segment, m (world).
    quat : (4,) array, optional
        Target orientation (w-x-y-z); None keeps the previous one.
    stiffness : (6,) or (3,) array, optional
        Stiffness for the whole segment; None keeps the previous one.
    duration : float
        Time of the min-jerk move, s.
    gripper : "open", "close", float or None
        Gripper command for the segment.
    until : callable, optional
        After the move, hold the target until ``until(task)`` is true (or ``timeout``).
    timeout : float
        Longest wait for ``until``, s.
    wrench : (6,) array, optional
        Feed-forward wrench during the segment (N, Nm).
    """

    pos: Vec
    quat: Vec | None = None
    stiffness: Vec | None = None
    duration: float = 1.0
    gripper: str | float | None = None
    until: Callable[[Task], bool] | None = None
    timeout: float = 5.0
    wrench: Vec | None = None


def min_jerk(s: float) -> float:
    """Minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class ScriptedExpert:
    """Run a plan of segments built by ``plan(task)``; returns Commands.

    Parameters
    ----------
    plan : callable
        ``plan(task) -> list[Segment]``, called at the first tick of an episode
        (detected as the task's clock going back, i.e. after a reset).
    """

    def __init__(self, plan: Callable[[Task], Sequence[Segment]]) -> None:
        self.plan = plan
        self._segments: list[Segment] = []
        self._index = 0
        self._t0 = 0.0
        self._episode: tuple[int, int] | None = None
        self._start: tuple[Vec, Vec, Vec] = (np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(6))

    @property
    def segment(self) -> int:
        """Index of the running segment (== number of segments when done)."""
        return self._index

    @property
    def done(self) -> bool:
        """True once every segment has finished."""
        return bool(self._segments) and self._index >= len(self._segments)

    def __call__(self, task: Task) -> Command:
        now = task.time
        if self._episode != (id(task), task.episode):  # a new episode
            self._episode = (id(task), task.episode)
            self._segments = list(self.plan(task))
            self._index, self._t0 = 0, now
            pos, quat = task.controller.target
            self._start = (pos, quat, np.diag(task.controller.stiffness).copy())
        while self._index < len(self._segments):
            seg = self._segments[self._index]
            elapsed = now - self._t0
            if elapsed < seg.duration or (
                seg.until is not None and not seg.until(task)
                and elapsed < seg.duration + seg.timeout
            ):
                break
            self._start = self._end_of(seg)
            self._index, self._t0 = self._index + 1, now
        if self._index >= len(self._segments):
            pos, quat, k = self._start
            last = self._segments[-1] if self._segments else None
            return Command(position=pos, orientation=quat, stiffness=k,
                           wrench=None if last is None else last.wrench,
                           gripper=None if last is None else last.gripper)
        seg = self._segments[self._index]
        start_pos, start_quat, _ = self._start
        end_pos, end_quat, k = self._end_of(seg)
        s = min_jerk((now - self._t0) / max(seg.duration, 1e-9))
        return Command(position=start_pos + s * (end_pos - start_pos),
                       orientation=_slerp(start_quat, end_quat, s), stiffness=k,
                       wrench=seg.wrench, gripper=seg.gripper)

    def _end_of(self, seg: Segment) -> tuple[Vec, Vec, Vec]:
        _, prev_quat, prev_k = self._start
        k = prev_k if seg.stiffness is None else np.asarray(seg.stiffness, float)
        if k.shape == (3,):
            k = np.concatenate((k, prev_k[3:]))
        quat = prev_quat if seg.quat is None else np.asarray(seg.quat, float)
        return np.asarray(seg.pos, float), quat, k


def _slerp(q0: Vec, q1: Vec, s: float) -> Vec:
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


def run_policy(task: Task, policy: Callable[[Task], Command], seconds: float | None = None,
               rate_hz: float = 100.0, stop_on_success: bool = True) -> dict[str, float]:
    """Run ``policy`` on ``task`` from its current state; return the episode metrics.

    Parameters
    ----------
    task : Task
        The task (reset it first for a fresh episode).
    policy : callable
        ``policy(task) -> Command``, called at ``rate_hz``.
    seconds : float, optional
        Episode length; defaults to the task's :attr:`~Task.horizon`.
    rate_hz : float
        Policy rate; the controller runs at every physics step in between.
    stop_on_success : bool
        End the episode as soon as ``task.success()``.
    """
    seconds = task.horizon if seconds is None else finite_scalar("seconds", seconds, 0.0)
    rate_hz = finite_scalar("rate_hz", rate_hz, 0.0, 1.0 / task.timestep, low_open=True)
    every = max(1, round(1.0 / (rate_hz * task.timestep)))
    n_ticks = int(round(seconds / (every * task.timestep)))
    for _ in range(n_ticks):
        task.controller.command(policy(task))
        task.step(every)
        if stop_on_success and task.success():
            break
    return task.metrics()


def evaluate(name: str, episodes: int = 20, seed: int = 0,
             on_episode: Callable[[int, dict[str, float]], None] | None = None,
             **options: object) -> dict:
    """Run a task's scripted expert over ``episodes`` seeds (``seed``, ``seed + 1``, …).

    Returns
    -------
    dict
        ``task``, ``episodes``, ``success_rate`` and ``metrics`` (the mean of
        every metric over the episodes; NaN entries such as ``time_to_success``
        of failed episodes are left out of their mean).
    """
    import vistiff

    episodes = positive_int("episodes", episodes)
    task = vistiff.make(name, seed=seed, **options)
    runs = []
    for i in range(episodes):
        task.reset(seed=seed + i)
        metrics = run_policy(task, task.expert())
        runs.append(metrics)
        if on_episode is not None:
            on_episode(i, metrics)
    keys = runs[0].keys()
    mean = {}
    for k in keys:
        values = np.array([r[k] for r in runs], dtype=float)
        finite = values[np.isfinite(values)]
        mean[k] = float(finite.mean()) if finite.size else float("nan")
    return {"task": name, "episodes": episodes,
            "success_rate": float(np.mean([r["success"] for r in runs])), "metrics": mean}


def move_to(task: Task, pos: np.ndarray, quat: np.ndarray, stiffness: np.ndarray,
            seconds: float = 2.0) -> None:
    """Move the target to ``pos``/``quat`` along a min-jerk path in ``seconds`` s."""
    run_policy(task, ScriptedExpert(lambda t: [Segment(np.asarray(pos, dtype=np.float64),
                                                       np.asarray(quat, dtype=np.float64),
                                                       np.asarray(stiffness, dtype=np.float64),
                                                       seconds)]),
               seconds=seconds, stop_on_success=False)
