"""Gymnasium environments: ``gymnasium.make("vistiff/<Task>-v0")`` for every task.

Importing :mod:`vistiff` registers them.
"""

from __future__ import annotations

import gymnasium as gym

from vistiff.envs.task_env import TaskEnv
from vistiff.tasks import names


def env_id(task: str) -> str:
    """The Gymnasium id of a task, e.g. ``"lift"`` → ``"vistiff/Lift-v0"``."""
    return f"vistiff/{task.capitalize()}-v0"


def register_all() -> None:
    """Register every task (idempotent)."""
    for task in names():
        if env_id(task) not in gym.registry:
            gym.register(id=env_id(task), entry_point="vistiff.envs.task_env:TaskEnv",
                         kwargs={"task": task})


register_all()

__all__ = ["TaskEnv", "env_id", "register_all"]
