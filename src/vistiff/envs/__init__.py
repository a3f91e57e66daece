"""Gymnasium environments: ``gymnasium.make("vistiff/<Task>-v0")`` for every task, and
``"vistiff/<Task>Primitives-v0"`` (PAMDP over impedance primitives) for the tasks that
:mod:`vistiff.rl.spec` describes.

Importing :mod:`vistiff` registers both: the task environments here, the primitive ones
in :mod:`vistiff.rl.pamdp` (``envs/`` may not import ``rl/``, which owns the list of
primitive tasks).
"""

from __future__ import annotations

import gymnasium as gym

from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.envs.task_env import TaskEnv, episode_steps
from vistiff.tasks import names
from vistiff.tasks.registry import task_class


def env_id(task: str) -> str:
    """The Gymnasium id of a task, e.g. ``"lift"`` → ``"vistiff/Lift-v0"``."""
    return f"vistiff/{task.capitalize()}-v0"


def primitive_env_id(task: str) -> str:
    """The Gymnasium id of a task's primitive (PAMDP) environment, e.g.
    ``"vistiff/LiftPrimitives-v0"``; pass ``method="maple"`` to ``gymnasium.make`` for
    static stiffness."""
    return f"vistiff/{task.capitalize()}Primitives-v0"


def register_all() -> None:
    """Register ``vistiff/<Task>-v0`` for every task (idempotent).

    Each id carries ``max_episode_steps``: the task's horizon at the default 20 Hz
    policy rate, so :class:`gymnasium.wrappers.TimeLimit` truncates and the environment
    is built with ``time_limit=False``. Change the length with
    ``gymnasium.make(id, max_episode_steps=n)`` (policy steps). The primitive
    environments are registered by :func:`vistiff.rl.pamdp.register_primitive_envs`.
    """
    for task in names():
        if env_id(task) not in gym.registry:
            gym.register(id=env_id(task), entry_point="vistiff.envs.task_env:TaskEnv",
                         kwargs={"task": task, "time_limit": False},
                         max_episode_steps=episode_steps(task_class(task).horizon))


register_all()

__all__ = ["PrimitiveEnv", "TaskEnv", "env_id", "primitive_env_id", "register_all"]
