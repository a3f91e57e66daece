"""``python -m vistiff.cli``."""

from vistiff.cli import app

app()
