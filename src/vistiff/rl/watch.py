"""A primitive policy acting frame by frame, for a live view (``vistiff view --policy``).

A primitive call runs hundreds of physics steps inside :meth:`PrimitiveEnv.step`; to draw
while it runs, :class:`Watch` gives the primitive library a drive that pauses at every
frame boundary of the simulated clock and hands the task to a callback (which draws and
holds the simulation to real time). Physics between frames stays in the compiled loop.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from vistiff._checks import positive_int
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.rl.evaluate import run_episode
from vistiff.rl.primitives import TaskDrive, impedance_library


class _Closed(Exception):
    """The view was closed: unwind out of the running primitive."""


class _FrameDrive(TaskDrive):
    """:class:`TaskDrive` that stops at every ``frame_steps``-th physics step of the task's
    clock, calls ``on_frame(task)`` there, and raises :class:`_Closed` once ``running()``
    is False."""

    def __init__(self, task, frame_steps: int, on_frame: Callable[[Any], None],
                 running: Callable[[], bool]) -> None:
        super().__init__(task)
        self.frame_steps, self.on_frame, self.running = frame_steps, on_frame, running

    def step(self, n: int) -> None:
        """Advance ``n`` physics steps, in pieces that end on frame boundaries."""
        while n > 0:
            into = int(round(self.task.time / self.task.timestep)) % self.frame_steps
            k = min(n, self.frame_steps - into)
            self.task.step(k)
            n -= k
            if k == self.frame_steps - into:
                if not self.running():
                    raise _Closed
                self.on_frame(self.task)


class Watch:
    """Play a policy on ``env`` episode after episode, calling back at every frame.

    Parameters
    ----------
    env : PrimitiveEnv
        The policy's environment (:func:`vistiff.rl.pamdp.make_env`); its library's
        drive is replaced while :meth:`episodes` runs.
    act : callable
        ``act(obs) -> (primitive index, params)``, e.g. a trained agent's deterministic
        action.
    frame_steps : int
        Physics steps per frame (1 ms each by default).
    on_frame : callable
        ``on_frame(task)`` at every frame; :attr:`acting` says what runs.
    running : callable
        ``running() -> bool``; False ends :meth:`episodes` at the next frame.
    """

    def __init__(self, env: PrimitiveEnv, act: Callable[[np.ndarray], Any], frame_steps: int,
                 on_frame: Callable[[Any], None], running: Callable[[], bool]) -> None:
        self.env, self.act, self.running = env, act, running
        self.drive = _FrameDrive(env.task, positive_int("frame_steps", frame_steps),
                                 on_frame, running)
        #: The primitive running now, with its episode seed and call number.
        self.acting = "policy starting"
        self._seed = 0

    def episodes(self, seed: int) -> Iterator[dict]:
        """Episodes from ``seed``, ``seed + 1``, … until ``running()`` is False.

        Yields
        ------
        dict
            Per finished episode: ``seed``, ``success`` (at its end), ``return`` and
            ``calls`` (the primitive names in order).
        """
        lib = impedance_library(self.env)
        own, lib.drive = lib.drive, self.drive
        try:
            while self.running():
                yield self._episode(seed)
                seed += 1
        except _Closed:
            return
        finally:
            lib.drive = own

    def _act(self, obs: np.ndarray) -> Any:
        """The policy's action, noting which primitive it starts (:attr:`acting`)."""
        action = self.act(obs)
        name, _ = self.env.split_action(action)
        self.acting = (f"{name} (episode seed {self._seed}, call "
                       f"{len(self.env.episode_log) + 1})")
        return action

    def _episode(self, seed: int) -> dict:
        self._seed = seed
        e = run_episode(self.env, self._act, seed)
        return {"seed": seed, "success": e["success"], "return": e["return"],
                "calls": e["sequence"]}
