"""The run folder of a training run and its logs.

A run folder holds ``config.json`` (the :class:`~vistiff.rl.config.TrainConfig`),
``checkpoint.pt`` (:mod:`vistiff.rl.checkpoint`), ``train.csv`` (one row per episode,
:data:`TRAIN_COLUMNS`), ``eval.csv`` (one row per evaluation, :data:`EVAL_COLUMNS`),
``tb/`` (TensorBoard, when the ``tensorboard`` package is installed) and, when done,
``metrics.json``, ``policy.npz`` and ``best_policy.npz``.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

from vistiff.errors import CheckpointError, InvalidArgumentError, RunExistsError
from vistiff.rl.config import TrainConfig
from vistiff.rl.primitives import NAMES

TRAIN_COLUMNS = ("episode", "atomic_steps", "calls", "updates", "return", "success",
                 "wall_s", "q_loss", "alpha_s", "alpha_p", "entropy_s", "entropy_p",
                 "q_mean", *(f"n_{name}" for name in NAMES), "demo")
EVAL_COLUMNS = ("atomic_steps", "wall_s", "updates", "success_rate", "mean_return",
                "mean_stiffness", "peak_force", "mean_force", "controller_energy")


class RunLog:
    """CSV (and optional TensorBoard) logs whose rows also live in the checkpoint.

    Parameters
    ----------
    run : Path
        The run folder; ``train.csv`` and ``eval.csv`` are rewritten from ``rows``.
    rows : dict
        ``{"train": [...], "eval": [...]}``: the rows so far (a resumed run's), extended
        in place by :meth:`add`.
    purge_step : int
        Atomic steps at the checkpoint resumed from: TensorBoard drops later events.
    """

    def __init__(self, run: Path, rows: dict[str, list[list[float]]], purge_step: int) -> None:
        self.run, self.rows = run, rows
        for name, cols in (("train", TRAIN_COLUMNS), ("eval", EVAL_COLUMNS)):
            with open(run / f"{name}.csv", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(cols)
                w.writerows(rows[name])
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # tensorboard is optional
            self.tb = None
        else:
            self.tb = SummaryWriter(str(run / "tb"), purge_step=purge_step or None)

    def add(self, name: str, row: dict[str, float]) -> None:
        """Append ``row`` (missing columns NaN) to log ``name`` ("train" or "eval")."""
        cols = TRAIN_COLUMNS if name == "train" else EVAL_COLUMNS
        values = [float(row.get(c, math.nan)) for c in cols]
        self.rows[name].append(values)
        with open(self.run / f"{name}.csv", "a", newline="") as f:
            csv.writer(f).writerow(values)
        if self.tb is not None:
            step = int(row["atomic_steps"])
            for c, v in zip(cols, values, strict=True):
                if c not in ("atomic_steps", "episode") and math.isfinite(v):
                    self.tb.add_scalar(f"{name}/{c}", v, step)

    def last_success(self) -> float:
        """Success rate of the latest evaluation (NaN before the first)."""
        rows = self.rows["eval"]
        return rows[-1][EVAL_COLUMNS.index("success_rate")] if rows else math.nan

    def close(self) -> None:
        """Flush and close TensorBoard's writer."""
        if self.tb is not None:
            self.tb.close()


def prepare_folder(out: Path, resume: bool, force: bool) -> None:
    """Check (resume) or create (new run, emptied with ``force``) the run folder."""
    if resume and force:
        raise InvalidArgumentError("resume and force exclude each other")
    if resume:
        if not (out / "checkpoint.pt").is_file():
            raise CheckpointError(f"cannot resume: no checkpoint in {out}")
        return
    if out.exists() and any(out.iterdir()):
        if not force:
            raise RunExistsError(f"run folder {out} exists and is not empty; pass resume=True "
                                 "(--resume) to continue it or force=True (--force) to "
                                 "overwrite it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def read_run_config(run: Path | str) -> TrainConfig:
    """The configuration a run folder was started with (its ``config.json``).

    Raises
    ------
    CheckpointError
        When ``run`` has no readable ``config.json``.
    """
    run = Path(run)
    cfg_path = run / "config.json"
    if not cfg_path.is_file():
        raise CheckpointError(f"{run} is not a training run: no config.json")
    try:
        return TrainConfig.from_dict(json.loads(cfg_path.read_text()))
    except (json.JSONDecodeError, TypeError) as exc:
        raise CheckpointError(f"{cfg_path} is not a valid run configuration: {exc}") from None


def write_config(run: Path, config: TrainConfig) -> None:
    """Write ``run/config.json``: every field of ``config``."""
    (run / "config.json").write_text(json.dumps(config.to_dict(), indent=2) + "\n")


def write_summary(out: Path, final: dict, atomic: int, calls: int, updates: int,
                  wall: float) -> dict:
    """The final evaluation (without its episodes) and the run's totals (atomic steps,
    calls, updates, wall-clock s), also written to ``out/metrics.json``."""
    summary = {k: v for k, v in final.items() if k != "episodes"}
    summary.update({"atomic_steps": atomic, "calls": calls, "updates": updates,
                    "wall_s": wall})
    (out / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
