"""Ship a trained run's actor as a pretrained policy of vistiff, with its provenance.

Copies ``RUN/policy.npz`` to ``src/vistiff/rl/pretrained/<task>-<method>.npz`` and
records in ``provenance.json`` the command, the commit it was trained at, the seed, the
run's configuration and training figures, and the deterministic policy's evaluation on
``episodes`` episodes from ``seed`` (by default the 50 fresh seeds from
:data:`vistiff.rl.evaluate.FRESH_SEED`, which no training run uses). An existing entry
for the same task and method is replaced.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from vistiff._checks import positive_int
from vistiff.errors import InvalidArgumentError, VistiffError
from vistiff.rl.evaluate import FRESH_SEED

#: The evaluation figures kept in ``provenance.json``.
KEYS = ("success_rate", "success_rate_any_step", "mean_return", "mean_force", "peak_force",
        "peak_object_force", "controller_energy", "mean_stiffness", "mean_calls")
#: The training figures of ``metrics.json`` kept in ``provenance.json``.
TRAINING_KEYS = ("atomic_steps", "updates", "wall_s")


def head_commit() -> str:
    """The commit checked out where this package lives (``git rev-parse HEAD``).

    Raises
    ------
    VistiffError
        Where that is no git checkout (an installed package): pass the commit instead.
    """
    where = Path(__file__).resolve().parent
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=where).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        raise VistiffError(f"{where} is not in a git checkout: name the commit the run was "
                           "trained at (--commit)") from None


def evaluate_run(run: Path, episodes: int = 50, seed: int = FRESH_SEED) -> tuple[dict, dict]:
    """The policy's settings (:func:`vistiff.backends.policy.load_policy`) and its
    deterministic evaluation (:func:`vistiff.rl.evaluate.evaluate`) on ``episodes``
    episodes from ``seed``. Needs PyTorch."""
    from vistiff.backends.policy import load_policy, policy_env
    from vistiff.rl.evaluate import evaluate

    positive_int("episodes", episodes)
    positive_int("seed", seed, zero=True)
    settings, agent = load_policy(run / "policy.npz")
    res = evaluate(policy_env(settings), lambda o: agent.act(o, deterministic=True),
                   episodes, seed=seed)
    return settings, res


def record(run: Path, settings: dict, res: dict, command: str, commit: str, episodes: int,
           seed: int) -> dict:
    """The ``provenance.json`` entry of the run's policy (``res``: its evaluation on
    ``episodes`` episodes from ``seed``)."""
    if not command.strip():
        raise InvalidArgumentError(f"command must be the command that trained {run}, got "
                                   f"{command!r}")
    config = json.loads((run / "config.json").read_text())
    trained = json.loads((run / "metrics.json").read_text())
    key = f"{settings['task']}-{settings['method']}"
    return {"file": f"{key}.npz", "command": command, "commit": commit,
            "seed": config["seed"], "config": config,
            "training": {k: trained[k] for k in TRAINING_KEYS},
            "evaluation": {"episodes": episodes, "seed": seed, **{k: res[k] for k in KEYS}}}


def ship(run: Path, entry: dict, folder: Path) -> Path:
    """Copy ``run/policy.npz`` into ``folder`` as ``entry["file"]`` and put ``entry`` in
    ``folder/provenance.json`` (replacing the entry of the same task and method); returns
    the policy's new path."""
    key = entry["file"].removesuffix(".npz")
    target = folder / entry["file"]
    shutil.copyfile(run / "policy.npz", target)
    path = folder / "provenance.json"
    records = json.loads(path.read_text()) if path.is_file() else {}
    records[key] = entry
    path.write_text(json.dumps(records, indent=2, sort_keys=True) + "\n")
    return target
