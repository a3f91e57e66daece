"""Policies trained with vistiff and shipped with it (``vistiff eval --pretrained TASK``).

Each is the actor of one training run, saved as an ``hrl-policy`` skill file named
``<task>-<method>.npz`` in this folder. ``provenance.json`` says where each came from:
the command that trained it, the commit, the seed, and its evaluation on fresh seeds.
Loading one needs PyTorch (``vistiff[rl]``); listing them does not.
"""

from __future__ import annotations

import json
from pathlib import Path

from vistiff.errors import VistiffError

#: The folder holding the shipped policies and their ``provenance.json``.
FOLDER = Path(__file__).resolve().parent


class UnknownPretrainedError(VistiffError, ValueError):
    """No policy ships for that task and method."""


def provenance() -> dict[str, dict]:
    """Every shipped policy's record, keyed ``<task>-<method>``: ``command``, ``commit``,
    ``seed``, ``file`` and ``evaluation`` (success rates and episodes on fresh seeds)."""
    path = FOLDER / "provenance.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def available() -> list[tuple[str, str]]:
    """The (task, method) pairs a policy ships for, sorted."""
    return sorted((task, method) for task, method in
                  (key.split("-", 1) for key in provenance()))


def pretrained_policy(task: str, method: str = "impedance") -> Path:
    """The file of the policy shipped for ``task`` and ``method``.

    Raises
    ------
    UnknownPretrainedError
        When none ships for them; the message lists the ones that do.
    """
    record = provenance().get(f"{task}-{method}")
    if record is None:
        there = ", ".join(f"{t} ({m})" for t, m in available()) or "none"
        raise UnknownPretrainedError(f"no pretrained policy ships for task {task!r} with "
                                     f"method {method!r}; there are: {there}")
    return FOLDER / record["file"]
