"""vistiff: learn when a robot arm should be stiff and when compliant.

>>> import vistiff
>>> task = vistiff.make("empty", seed=0)
>>> task.controller.set_stiffness([500.0, 500.0, 500.0])
>>> task.step(100)
"""

from importlib.metadata import PackageNotFoundError, version

# Importing these registers the Gymnasium environments: the task ones (envs) and the
# primitive ones (rl, which owns the list of tasks with primitives; it needs no torch).
from vistiff import envs, rl  # noqa: F401
from vistiff.command import Command
from vistiff.tasks import make

try:
    __version__ = version("vistiff")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["Command", "__version__", "make"]
