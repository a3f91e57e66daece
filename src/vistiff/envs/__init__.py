"""Gymnasium environments: ``gymnasium.make("vistiff/<Task>-v0")`` for every task, and
``"vistiff/<Task>Primitives-v0"`` (PAMDP over impedance primitives) for lift, door, push
and wipe.

Importing :mod:`vistiff` registers them.
"""

from __future__ import annotations

import gymnasium as gym

from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.envs.task_env import TaskEnv
from vistiff.tasks import names


def env_id(task: str) -> str:
    """The Gymnasium id of a task, e.g. ``"lift"`` → ``"vistiff/Lift-v0"``."""
    return f"vistiff/{task.capitalize()}-v0"


def primitive_env_id(task: str) -> str:
    """The Gymnasium id of a task's primitive (PAMDP) environment, e.g.
    ``"vistiff/LiftPrimitives-v0"``; pass ``method="maple"`` to ``gymnasium.make`` for
    static stiffness."""
    return f"vistiff/{task.capitalize()}Primitives-v0"


def register_all() -> None:
    """Register every task and the primitive environments (idempotent)."""
    for task in names():
        if env_id(task) not in gym.registry:
            gym.register(id=env_id(task), entry_point="vistiff.envs.task_env:TaskEnv",
                         kwargs={"task": task})
    for task in ("lift", "door", "push", "wipe"):
        if primitive_env_id(task) not in gym.registry:
            gym.register(id=primitive_env_id(task), entry_point="vistiff.rl.pamdp:make_env",
                         kwargs={"task": task})


register_all()

__all__ = ["PrimitiveEnv", "TaskEnv", "env_id", "primitive_env_id", "register_all"]
