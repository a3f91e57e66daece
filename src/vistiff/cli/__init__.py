"""The ``vistiff`` command line: one module per command group, on one Typer ``app``.

``vistiff.cli:app`` is the console script; ``python -m vistiff.cli`` runs it too. The
modules register their commands on ``app`` when imported, in the order ``--help`` lists
them.
"""

# isort: off
from vistiff.cli._app import app, unwrap_help
from vistiff.cli import demo, teach, experiment, play, expert, view, train  # noqa: F401
from vistiff.cli import robot, data, runs  # noqa: F401
# isort: on

unwrap_help(app)

__all__ = ["app"]
