"""The checkpoint of a training run: what it holds, how it is written and read back.

A checkpoint (``checkpoint.pt``) holds state dicts, tensors and plain numbers only, so
that loading it never unpickles arbitrary objects: the learner with its optimisers, the
replay buffer, the oracle labels, every random stream, the run's :class:`Counters` and
its log rows. It carries the SHA-256 digest of its contents, so damage is detected.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch

from vistiff.errors import CheckpointError, UncheckedDataWarning
from vistiff.rl._digest import state_digest
from vistiff.rl.config import SACConfig, TrainConfig
from vistiff.rl.labels import LabelBuffer
from vistiff.rl.replay import ReplayBuffer
from vistiff.rl.runlog import EVAL_COLUMNS, TRAIN_COLUMNS, read_run_config
from vistiff.rl.sac import HybridSAC

CHECKPOINT_FORMAT = "vistiff-hrl-checkpoint"
CHECKPOINT_VERSION = 2
#: Version 1 logged fewer train columns; its rows are read with the new ones as NaN.
READABLE_VERSIONS = (1, 2)


@dataclass
class Counters:
    """How far a run has got; a checkpoint stores it as a dict of these fields.

    Attributes
    ----------
    atomic, calls, episodes : int
        Atomic steps, primitive calls and episodes done.
    wall : float
        Wall-clock time spent over all resumes, s, as of the last checkpoint.
    next_eval, next_ckpt : int
        Atomic-step counts at which the next evaluation runs and the next checkpoint is
        written (at the first episode start, resp. end, past them).
    """

    atomic: int = 0
    calls: int = 0
    episodes: int = 0
    wall: float = 0.0
    next_eval: int = 0
    next_ckpt: int = 0

    @classmethod
    def from_dict(cls, d: dict) -> Counters:
        """Read the ``counters`` dict of a checkpoint (any version-1 checkpoint has it)."""
        missing = [f.name for f in fields(cls) if f.name not in d]
        if missing:
            raise CheckpointError(f"checkpoint counters lack {missing}")
        return cls(**{f.name: d[f.name] for f in fields(cls)})


def load_checkpoint(path: Path | str) -> dict:
    """Read a checkpoint safely (``weights_only``), check that it is ours and that its
    contents match their digest (a checkpoint without one loads with an
    :class:`~vistiff.errors.UncheckedDataWarning`)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises many types for damaged or foreign files
        raise CheckpointError(f"{path} is not a readable vistiff checkpoint: "
                              f"{type(exc).__name__}: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a vistiff HRL checkpoint (format "
                              f"{state.get('format') if isinstance(state, dict) else None!r})")
    if state.get("version") not in READABLE_VERSIONS:
        raise CheckpointError(f"{path} has checkpoint version {state.get('version')!r}; this "
                              f"vistiff reads versions {list(READABLE_VERSIONS)}")
    stored = state.pop("digest", None)
    if stored is None:
        warnings.warn(f"{path} was written without a digest (an older vistiff): damage to "
                      "its tensors cannot be detected", UncheckedDataWarning, stacklevel=2)
    elif stored != state_digest(state):
        raise CheckpointError(f"{path} does not match its SHA-256 digest: the checkpoint is "
                              "damaged")
    return state


def save_checkpoint(path: Path, agent: HybridSAC, buffer: ReplayBuffer,
                    rng: np.random.Generator, counters: Counters,
                    rows: dict[str, list[list[float]]],
                    labels: LabelBuffer | None = None) -> None:
    """Write a checkpoint atomically (through ``<path>.tmp``), with the SHA-256 digest of
    its contents (:func:`load_checkpoint` checks it).

    Parameters
    ----------
    path : Path
        Checkpoint file, e.g. ``run/checkpoint.pt``.
    agent, buffer, rng
        The learner, its replay buffer and the training random stream (numpy); the
        torch random state is taken from the process.
    counters : Counters
    rows : dict
        Log rows ``{"train": [[...], ...], "eval": [...]}`` in the columns of
        :data:`~vistiff.rl.runlog.TRAIN_COLUMNS` and :data:`~vistiff.rl.runlog.EVAL_COLUMNS`.
    labels : LabelBuffer, optional
        The run's oracle labels (``oracle_labels`` > 0).
    """
    ckpt = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
            "agent": agent.state_dict(), "buffer": buffer.state_dict(),
            "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
            "counters": asdict(counters),
            "rows": {k: torch.tensor(v, dtype=torch.float64).reshape(-1, len(cols))
                     for (k, v), cols in zip(rows.items(), (TRAIN_COLUMNS, EVAL_COLUMNS),
                                             strict=True)}}
    if labels is not None:
        ckpt["labels"] = labels.state_dict()
    ckpt["digest"] = state_digest(ckpt)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(ckpt, tmp)
    os.replace(tmp, path)


def restore(state: dict, agent: HybridSAC, buffer: ReplayBuffer,
            rng: np.random.Generator, labels: LabelBuffer | None
            ) -> tuple[Counters, dict[str, list[list[float]]]]:
    """Load a checkpoint's ``state`` into the learner, buffers and random streams (numpy's
    ``rng`` and torch's global one); returns its counters and log rows, older versions'
    rows padded with NaN to today's columns."""
    agent.load_state_dict(state["agent"])
    buffer.load_state_dict(state["buffer"])
    if labels is not None and "labels" in state:
        labels.load_state_dict(state["labels"])
    rng.bit_generator.state = state["numpy_rng"]
    torch.set_rng_state(state["torch_rng"])
    width = {"train": len(TRAIN_COLUMNS), "eval": len(EVAL_COLUMNS)}
    rows = {k: [list(r) + [math.nan] * (width[k] - len(r)) for r in v.tolist()]
            for k, v in state["rows"].items()}
    return Counters.from_dict(state["counters"]), rows


def load_agent(run: Path | str) -> tuple[TrainConfig, HybridSAC]:
    """The configuration and learner of a run folder (from its checkpoint)."""
    run = Path(run)
    config = read_run_config(run)
    state = load_checkpoint(run / "checkpoint.pt")
    obs_dim, n, p = (int(v) for v in state["agent"]["dims"])
    agent = HybridSAC(obs_dim, n, p, SACConfig.from_dict(state["agent"]["config"]))
    agent.load_state_dict(state["agent"])
    return config, agent
