"""Tasks: scenes around the Panda, their success tests and metrics; the registry."""

from vistiff.tasks import (  # noqa: F401  (registers the tasks)
    cut,
    door,
    empty,
    groove,
    lift,
    press,
    push,
    screw,
    wipe,
)
from vistiff.tasks.base import Task
from vistiff.tasks.mismatch import PlantMismatch
from vistiff.tasks.physics import Physics
from vistiff.tasks.registry import make, names, register

__all__ = ["Physics", "PlantMismatch", "Task", "make", "names", "register"]
