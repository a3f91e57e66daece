"""vistiff: learn when a robot arm should be stiff and when compliant.

>>> import vistiff
>>> task = vistiff.make("empty", seed=0)
>>> task.controller.set_stiffness([500.0, 500.0, 500.0])
>>> task.step(100)
"""

from importlib.metadata import PackageNotFoundError, version

from vistiff import envs  # noqa: F401  (registers the Gymnasium environments)
from vistiff.command import Command
from vistiff.tasks import make

try:
    __version__ = version("vistiff")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["Command", "__version__", "make"]
