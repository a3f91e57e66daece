"""Training and checkpointing of hybrid SAC on the primitive environments.

A run folder holds ``config.json``, ``checkpoint.pt`` (written at episode ends, state
dicts and tensors only: loading never unpickles arbitrary objects), ``train.csv`` (one
row per episode), ``eval.csv`` (one row per evaluation), ``tb/`` (TensorBoard, when the
``tensorboard`` package is installed) and, when done, ``metrics.json`` and
``policy.npz`` (the actor, an ``hrl-policy`` skill file). ``best_policy.npz`` is the
actor as of the latest in-training evaluation that scored at least as well as every
earlier one (model selection on the evaluation seeds, which no test uses). A run resumed
from its checkpoint continues exactly: the learner, optimiser, replay buffer and every
random stream are restored, so it ends with the same parameters as an uninterrupted run.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from vistiff._checks import finite_scalar, known_keys, positive_int
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import InvalidArgumentError, UncheckedDataWarning, VistiffError
from vistiff.rl._digest import state_digest
from vistiff.rl.evaluate import EVAL_SEED, evaluate
from vistiff.rl.labels import LabelBuffer
from vistiff.rl.nstep import NStep
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env, resolve_adaptive
from vistiff.rl.primitives import MOTION_DIMS, NAMES
from vistiff.rl.replay import ReplayBuffer
from vistiff.rl.sac import HybridSAC, SACConfig
from vistiff.rl.spec import TASKS
from vistiff.rl.workers import RolloutWorkers, random_action, run_training_episode
from vistiff.skills import save_skill
from vistiff.tasks.registry import task_class

CHECKPOINT_FORMAT = "vistiff-hrl-checkpoint"
CHECKPOINT_VERSION = 2
#: Version 1 logged fewer train columns; its rows are read with the new ones as NaN.
READABLE_VERSIONS = (1, 2)
TRAIN_COLUMNS = ("episode", "atomic_steps", "calls", "updates", "return", "success",
                 "wall_s", "q_loss", "alpha_s", "alpha_p", "entropy_s", "entropy_p",
                 "q_mean", *(f"n_{name}" for name in NAMES), "demo")
EVAL_COLUMNS = ("atomic_steps", "wall_s", "updates", "success_rate", "mean_return",
                "mean_stiffness", "peak_force", "mean_force", "controller_energy")


#: :func:`vistiff.rl.pamdp.make_env` options a run may set (``env_options``).
ENV_OPTIONS = ("budget", "aff_penalty", "static_stiffness", "coupled_affordance",
               "potential_shaping", "terminate_on_success", "success_bonus")


class CheckpointError(VistiffError, ValueError):
    """A checkpoint is missing, corrupted, or not a vistiff HRL checkpoint."""


class RunExistsError(VistiffError, ValueError):
    """The run folder exists and neither ``resume`` nor ``force`` was given."""


@dataclass
class TrainConfig:
    """What a training run does; stored as ``config.json`` in the run folder.

    Attributes
    ----------
    task : str
        "lift", "door", "push" or "wipe".
    method : {"impedance", "maple"}
    adaptive : bool, optional
        Adaptive stiffness (default: on for impedance).
    steps : int
        Atomic steps to train for (the run stops at the first episode end past it).
    seed : int
    random_steps : int
        Atomic steps of uniformly random actions before the policy acts.
    updates_per_call : int
        Gradient steps per primitive call once the buffer holds a batch.
    n_step : int
        Calls per critic target (:mod:`vistiff.rl.nstep`): each stored transition's
        reward sums the next ``n_step`` calls' rewards, discounted, and its target
        bootstraps from the state after them. 1 (the default, MAPLE's) is one-step SAC.
    eval_every, eval_episodes : int
        Evaluate (deterministic policy, seeds from 10000) every so many atomic steps.
    checkpoint_every : int
        Atomic steps between checkpoints (written at the next episode end).
    buffer_size : int
    threads : int
        torch CPU threads (results are bit-identical only for the same count).
    demo_episodes : int
        Episodes of the primitive oracle (:mod:`vistiff.rl.oracle`) played first, from
        seeds ``DEMO_SEED + i``, each at a stiffness drawn uniformly in the task's range
        (impedance method; ``demo_stiffness`` fixes it). They go through the same
        learning as every episode (buffer, updates, ``train.csv`` rows with ``demo`` = 1)
        and count towards ``steps``. 0 (the default, MAPLE's) learns from its own
        experience only. Their transitions stay in the replay buffer for the whole run.
    demo_fraction : float
        Share of every batch drawn from the demonstrations' transitions once the first
        demonstration has ended (the rest uniformly from the whole buffer), in [0, 1);
        needs ``demo_episodes`` > 0. RLPD (Ball et al. 2023) draws half of each batch
        from its offline data; 0 (the default) samples the buffer uniformly.
    demo_noise : float
        Standard deviation of the noise on the demonstrations' motion parameters ([−1, 1]
        units; :class:`~vistiff.rl.oracle.PrimitiveOracle` ``noise``): the oracle
        corrects its own perturbed calls, so the demonstrations also show recoveries.
        Needs ``demo_episodes`` > 0; 0 (the default) plays the oracle exactly.
    demo_stiffness : float, optional
        N/m, in the task's stiffness range: every demonstration plays the oracle at this
        stiffness instead of a uniform draw (impedance method only; MAPLE's play its
        ``static_stiffness``). None (the default) draws.
    bc_stiffness : bool
        Behaviour cloning (``sac`` ``bc_weight``) copies the demonstrations' stiffness
        parameters too (the default). Off, it copies their primitives and motion
        parameters only and leaves stiffness to the critic: the oracle's stiffness is a
        random draw per episode, not a choice to imitate. Needs ``bc_weight`` > 0.
    oracle_labels : float
        Share of every batch's size of oracle labels cloned in each update, in [0, 1)
        (:mod:`vistiff.rl.labels`, DAgger): the primitive oracle labels every training
        call of the learner from the scene before the call (at ``demo_stiffness``, or
        the top of the task's range), and ``bc_weight`` clones round(share · batch)
        labels drawn uniformly beside the demonstrations, without the Q-filter. Needs
        ``bc_weight`` > 0. 0 (the default) asks the oracle nothing after the
        demonstrations.
    workers : int
        Worker processes collecting experience (:mod:`vistiff.rl.workers`); 0 collects
        in the learner's own process, the only mode in which a resumed run ends
        bit-identical to an uninterrupted one.
    max_wall_s : float, optional
        Also stop at the first episode end past this much wall-clock time (s), counted
        over resumes; the stopping point then depends on the machine.
    sac : dict
        :class:`SACConfig` fields overriding MAPLE's defaults.
    task_options : dict
        Passed to :func:`vistiff.make`.
    env_options : dict
        Passed to :func:`vistiff.rl.pamdp.make_env`: any of ``budget`` (atomic steps per
        episode), ``aff_penalty``, ``static_stiffness`` (N/m, MAPLE's fixed one),
        ``coupled_affordance``, ``potential_shaping``, ``terminate_on_success`` and
        ``success_bonus``.
    """

    task: str
    method: str = "impedance"
    adaptive: bool | None = None
    steps: int = 100_000
    seed: int = 0
    random_steps: int = 3_000
    updates_per_call: int = 1
    n_step: int = 1
    eval_every: int = 10_000
    eval_episodes: int = 10
    checkpoint_every: int = 10_000
    buffer_size: int = 1_000_000
    threads: int = 1
    demo_episodes: int = 0
    demo_fraction: float = 0.0
    demo_noise: float = 0.0
    demo_stiffness: float | None = None
    bc_stiffness: bool = True
    oracle_labels: float = 0.0
    workers: int = 0
    max_wall_s: float | None = None
    sac: dict = field(default_factory=dict)
    task_options: dict = field(default_factory=dict)
    env_options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise InvalidArgumentError(f"task must be one of {list(TASKS)}, got {self.task!r}")
        self.adaptive = resolve_adaptive(self.method, self.adaptive)
        self.steps = positive_int("steps", self.steps)
        self.seed = positive_int("seed", self.seed, zero=True)
        self.random_steps = positive_int("random_steps", self.random_steps, zero=True)
        self.updates_per_call = positive_int("updates_per_call", self.updates_per_call,
                                              zero=True)
        self.n_step = positive_int("n_step", self.n_step)
        self.eval_every = positive_int("eval_every", self.eval_every)
        self.eval_episodes = positive_int("eval_episodes", self.eval_episodes)
        self.checkpoint_every = positive_int("checkpoint_every", self.checkpoint_every)
        self.buffer_size = positive_int("buffer_size", self.buffer_size)
        self.threads = positive_int("threads", self.threads)
        self.workers = positive_int("workers", self.workers, zero=True)
        if self.max_wall_s is not None:
            self.max_wall_s = finite_scalar("max_wall_s", self.max_wall_s, 0.0, low_open=True)
        self._check_demonstrations()
        known_keys("environment", self.env_options, set(ENV_OPTIONS))
        if "static_stiffness" in self.env_options:
            if self.method != "maple":
                raise InvalidArgumentError(
                    f"static_stiffness={self.env_options['static_stiffness']!r} needs "
                    f"method='maple', got method={self.method!r} (impedance picks its own)")
            lo, hi = task_class(self.task).stiffness_range  # checked before any file
            finite_scalar("static_stiffness", self.env_options["static_stiffness"], lo, hi)
        if self.env_options.get("coupled_affordance") is False and self.method != "impedance":
            raise InvalidArgumentError("coupled_affordance=False needs method='impedance': "
                                       "MAPLE's affordance scores position only anyway")

    def _check_demo_stiffness(self) -> None:
        if self.demo_stiffness is None:
            return
        if self.method != "impedance" or self.demo_episodes == 0:
            raise InvalidArgumentError(
                f"demo_stiffness={self.demo_stiffness!r} needs method 'impedance' and "
                f"demo_episodes > 0, got method {self.method!r} and demo_episodes "
                f"{self.demo_episodes}: MAPLE's demonstrations play its static_stiffness")
        lo, hi = task_class(self.task).stiffness_range
        self.demo_stiffness = finite_scalar("demo_stiffness", self.demo_stiffness, lo, hi)

    def _check_demonstrations(self) -> None:
        """Demonstration settings: counts and fractions in range, and none of them
        set while there are no demonstrations to apply them to."""
        self.demo_episodes = positive_int("demo_episodes", self.demo_episodes, zero=True)
        self.demo_fraction = finite_scalar("demo_fraction", self.demo_fraction, 0.0, 1.0)
        self.demo_noise = finite_scalar("demo_noise", self.demo_noise, 0.0)
        if self.demo_fraction == 1.0:
            raise InvalidArgumentError("demo_fraction must be below 1, got 1.0: the run "
                                       "would never learn from its own experience")
        for name in ("demo_fraction", "demo_noise"):
            if getattr(self, name) > 0 and self.demo_episodes == 0:
                raise InvalidArgumentError(f"{name}={getattr(self, name)!r} needs "
                                           "demo_episodes > 0: there are no demonstrations")
        self._check_demo_stiffness()
        bc_weight = SACConfig.from_dict(self.sac).bc_weight
        if bc_weight > 0 and self.demo_episodes == 0:
            raise InvalidArgumentError(f"sac bc_weight={self.sac['bc_weight']!r} needs "
                                       "demo_episodes > 0: there is nothing to clone")
        if not isinstance(self.bc_stiffness, bool):
            raise InvalidArgumentError(f"bc_stiffness must be a bool, got {self.bc_stiffness!r}")
        self.oracle_labels = finite_scalar("oracle_labels", self.oracle_labels, 0.0, 1.0)
        if self.oracle_labels == 1.0:
            raise InvalidArgumentError("oracle_labels must be below 1, got 1.0: a share of "
                                       "the batch's size, in [0, 1)")
        if self.oracle_labels > 0 and bc_weight == 0:
            raise InvalidArgumentError(f"oracle_labels={self.oracle_labels!r} needs sac "
                                       "bc_weight > 0 (--bc-weight): the labels are cloned")
        if not self.bc_stiffness and bc_weight == 0:
            raise InvalidArgumentError("bc_stiffness=False only acts on behaviour cloning, "
                                       "which is off: set sac bc_weight > 0 (--bc-weight)")

    def labels_per_batch(self, batch_size: int) -> int:
        """Oracle labels cloned in each update of ``batch_size`` transitions: round(share ·
        batch), at least one while ``oracle_labels`` > 0; 0 without labels."""
        return max(1, round(self.oracle_labels * batch_size)) if self.oracle_labels else 0

    def env_kwargs(self) -> dict:
        """Arguments of :func:`vistiff.rl.pamdp.make_env` for this run's environment."""
        return {"task": self.task, "method": self.method, "adaptive": self.adaptive,
                **self.env_options, **self.task_options}

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Build from a dict (e.g. ``config.json``), rejecting unknown keys."""
        return cls(**known_keys("training", d, {f.name for f in fields(cls)}))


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


def load_agent(run: Path | str) -> tuple[TrainConfig, HybridSAC]:
    """The configuration and learner of a run folder (from its checkpoint)."""
    run = Path(run)
    config = read_run_config(run)
    state = load_checkpoint(run / "checkpoint.pt")
    obs_dim, n, p = (int(v) for v in state["agent"]["dims"])
    agent = HybridSAC(obs_dim, n, p, SACConfig.from_dict(state["agent"]["config"]))
    agent.load_state_dict(state["agent"])
    return config, agent


class _Logs:
    """CSV (and optional TensorBoard) logs whose rows also live in the checkpoint."""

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

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def _prepare_run(out: Path, resume: bool, force: bool) -> None:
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


def _open_run(out: Path, config: TrainConfig | None, resume: bool, force: bool,
              steps: int | None, max_wall_s: float | None
              ) -> tuple[TrainConfig, dict | None]:
    """Prepare the run folder; the configuration and, on resume, the checkpoint state."""
    if not resume and config is None:  # checked before --force may empty the folder
        raise InvalidArgumentError("config is needed to start a new run")
    if not resume and (steps, max_wall_s) != (None, None):
        raise InvalidArgumentError("steps and max_wall_s extend a resumed run; a new run "
                                   "takes them from its config")
    _prepare_run(out, resume, force)
    state = None
    if resume:
        state = load_checkpoint(out / "checkpoint.pt")
        config = read_run_config(out)
        if steps is not None:
            config.steps = positive_int("steps", steps)
        if max_wall_s is not None:
            config.max_wall_s = finite_scalar("max_wall_s", max_wall_s, 0.0, low_open=True)
    (out / "config.json").write_text(json.dumps(asdict(config), indent=2) + "\n")
    return config, state


def _learner(env: PrimitiveEnv, config: TrainConfig, state: dict | None
             ) -> tuple[HybridSAC, ReplayBuffer, np.random.Generator]:
    """A fresh learner, replay buffer and random stream for ``env``."""
    obs_dim, p = env.observation_space.shape[0], env.max_params
    agent = HybridSAC(obs_dim, len(env.names), p, SACConfig.from_dict(config.sac),
                      seed=config.seed,
                      clone_mask=None if config.bc_stiffness else _motion_mask(env))
    # Calls never outnumber atomic steps; a resumed buffer keeps at least what it holds.
    stored = 0 if state is None else int(state["buffer"]["size"])
    buffer = ReplayBuffer(max(min(config.buffer_size, config.steps), stored), obs_dim, p)
    return agent, buffer, np.random.default_rng(config.seed)


def _motion_mask(env: PrimitiveEnv) -> np.ndarray:
    """(K, P) bool: each primitive's motion parameters, the leading ones before its
    stiffness parameters (:data:`vistiff.rl.primitives.MOTION_DIMS`)."""
    mask = np.zeros((len(env.names), env.max_params), dtype=bool)
    for i, name in enumerate(env.names):
        mask[i, :MOTION_DIMS[name]] = True
    return mask


def _restore(state: dict, agent: HybridSAC, buffer: ReplayBuffer,
             rng: np.random.Generator, labels: LabelBuffer | None
             ) -> tuple[Counters, dict[str, list[list[float]]]]:
    """Load a checkpoint into the learner, buffers and random streams; its counters and
    log rows."""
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
        :data:`TRAIN_COLUMNS` and :data:`EVAL_COLUMNS`.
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


def _checkpoint(out: Path, learning: _Learning, rows: dict[str, list[list[float]]],
                t_start: float) -> None:
    """Count the wall-clock time up to now and write ``out/checkpoint.pt``."""
    learning.counters.wall = time.perf_counter() - t_start
    save_checkpoint(out / "checkpoint.pt", learning.agent, learning.buffer, learning.rng,
                    learning.counters, rows, learning.labels)


def save_policy(path: Path, agent: HybridSAC, config: TrainConfig) -> Path:
    """Write the actor as an ``hrl-policy`` skill file (``docs/skills.md``), with what
    :func:`vistiff.backends.policy.play_run` needs to rebuild its environment."""
    return save_skill(path, agent, task=config.task, method=config.method,
                      adaptive=resolve_adaptive(config.method, config.adaptive),
                      task_options=config.task_options, env_options=config.env_options)


def _write_summary(out: Path, final: dict, counters: Counters, updates: int) -> dict:
    """The final evaluation (without its episodes) and the run's totals, also written to
    ``out/metrics.json``."""
    summary = {k: v for k, v in final.items() if k != "episodes"}
    summary.update({"atomic_steps": counters.atomic, "calls": counters.calls,
                    "updates": updates, "wall_s": counters.wall})
    (out / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _evaluate(env: PrimitiveEnv, agent: HybridSAC, episodes: int, counters: Counters,
              logs: _Logs, t_start: float) -> dict:
    """Evaluate the deterministic policy on seeds from :data:`EVAL_SEED` and log it."""
    res = evaluate(env, lambda o: agent.act(o, deterministic=True), episodes, seed=EVAL_SEED)
    logs.add("eval", {**res, "atomic_steps": counters.atomic, "updates": agent.updates,
                      "wall_s": time.perf_counter() - t_start})
    return res


def _keep_best(out: Path, agent: HybridSAC, config: TrainConfig,
               evals: list[list[float]]) -> None:
    """Write ``best_policy.npz`` when the latest evaluation (last of ``evals``, rows in
    :data:`EVAL_COLUMNS`) scored at least the best success of the earlier ones."""
    col = EVAL_COLUMNS.index("success_rate")
    if all(evals[-1][col] >= row[col] for row in evals[:-1]):
        save_policy(out / "best_policy.npz", agent, config)


@dataclass
class _Learning:
    """The learner's side of a run: what each call of experience goes through."""

    agent: HybridSAC
    buffer: ReplayBuffer
    rng: np.random.Generator
    config: TrainConfig
    counters: Counters
    labels: LabelBuffer | None = None
    stats: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.returns = NStep(self.config.n_step, self.agent.config.gamma)

    def _batch(self) -> dict[str, torch.Tensor]:
        """A batch of the buffer, with its share of oracle labels once there are any."""
        size = self.agent.config.batch_size
        batch = self.buffer.sample(size, self.rng, self.config.demo_fraction)
        if self.labels is not None and len(self.labels):
            batch.update(self.labels.sample(self.config.labels_per_batch(size), self.rng))
        return batch

    def learn(self, transition: tuple, atomic: int) -> None:
        """Store one call's transition (as an n-step one once it is complete), count it,
        and update ``updates_per_call`` times once the buffer holds a batch (keeping the
        last update's stats)."""
        self.counters.atomic += atomic
        self.counters.calls += 1
        for complete in self.returns.add(*transition):
            self.buffer.add(*complete)
        batch = self.agent.config.batch_size
        if len(self.buffer) >= batch:
            if self.agent.updates == 0 and self.agent.config.normalize_obs:
                self.agent.fit_obs_normalization(self.buffer.obs[:len(self.buffer)])
            for _ in range(self.config.updates_per_call):
                self.stats = self.agent.update(self._batch())

    def episode_row(self, ret: float, success: bool, primitives: list[int],
                    names: tuple[str, ...]) -> dict[str, float]:
        """Count the finished episode and store its calls still waiting for their n-step
        returns; its ``train.csv`` row (primitive counts by name)."""
        for complete in self.returns.flush():
            self.buffer.add(*complete)
        self.counters.episodes += 1
        used = Counter(names[k] for k in primitives)
        return {"return": ret, "success": float(success), **self.stats,
                **{f"n_{name}": used.get(name, 0) for name in NAMES}}


def _train_episode(env: PrimitiveEnv, learning: _Learning,
                   oracle: PrimitiveOracle | None) -> dict[str, float]:
    """One training episode in this process: act (uniformly at random for the first
    ``random_steps``), store, update after every call; with an ``oracle``, store its
    label of every call's state first. Returns the episode's log row."""
    n, p, counters, primitives = len(env.names), env.max_params, learning.counters, []

    def choose(obs: np.ndarray) -> tuple[int, np.ndarray]:
        if oracle is not None:
            learning.labels.add(obs, *oracle(obs))
        if counters.atomic < learning.config.random_steps:
            return random_action(learning.rng, n, p)
        return learning.agent.act(obs)

    def on_call(transition: tuple, atomic: int) -> None:
        primitives.append(transition[1])
        learning.learn(transition, atomic)

    ret, success = run_training_episode(env, choose, int(learning.rng.integers(2**31)),
                                        on_call)
    return learning.episode_row(ret, success, primitives, env.names)


#: First seed of the oracle's demonstration episodes (apart from training's random
#: seeds, evaluation's 10000 on and the 50-episode evaluations' 50000 on).
DEMO_SEED = 70_000


def _demo_episodes(env: PrimitiveEnv, learning: _Learning, done: int
                   ) -> Iterator[dict[str, float]]:
    """Play the oracle episodes after the first ``done`` ones in this process, learning
    from each call; yields each one's log row. The stiffness draws have their own random
    stream, so a run's training stream is the same with or without demonstrations (and
    with or without ``demo_stiffness``)."""
    lib, config = env.library, learning.config
    draws = np.random.default_rng([config.seed, DEMO_SEED])
    ks = draws.uniform(lib.k_min, lib.k_max, config.demo_episodes)
    if config.demo_stiffness is not None:
        ks[:] = config.demo_stiffness
    primitives: list[int] = []

    def on_call(transition: tuple, atomic: int) -> None:
        primitives.append(transition[1])
        learning.learn(transition, atomic)

    for i in range(done, config.demo_episodes):
        primitives.clear()
        # one noise stream per episode, so that a resume inside the demonstrations is exact
        oracle = PrimitiveOracle(env, float(ks[i]), noise=config.demo_noise,
                                 seed=[config.seed, DEMO_SEED, i])
        ret, success = run_training_episode(env, oracle, DEMO_SEED + i, on_call)
        row = learning.episode_row(ret, success, primitives, env.names)
        learning.buffer.keep()  # after the row: it stores the episode's last n-step calls
        yield {**row, "demo": 1.0}


def _ingest_episode(workers: RolloutWorkers, learning: _Learning,
                    names: tuple[str, ...]) -> dict[str, float]:
    """Take the next episode a worker finished, learn from its calls in order, send the
    workers the new weights once random acting is over; returns its log row."""
    ep = workers.next_episode()
    labels = ep.labels or [None] * len(ep.transitions)
    for transition, atomic, label in zip(ep.transitions, ep.atomic, labels, strict=True):
        if label is not None:
            learning.labels.add(transition[0], *label)
        learning.learn(transition, atomic)
    if learning.counters.atomic >= learning.config.random_steps:
        workers.publish(learning.agent.policy)
    return learning.episode_row(ep.ret, ep.success, [t[1] for t in ep.transitions], names)


def _out_of_time(config: TrainConfig, t_start: float) -> bool:
    return config.max_wall_s is not None and time.perf_counter() - t_start >= config.max_wall_s


def _progress_bar(show: bool) -> Progress:
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} atomic steps"),
                    TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                    disable=not show, transient=True)


@contextmanager
def _episode_source(env: PrimitiveEnv, learning: _Learning
                    ) -> Iterator[Callable[[], dict[str, float]]]:
    """A function that runs (in this process) or takes in (from the workers) one training
    episode, learns from it and returns its log row."""
    config, agent = learning.config, learning.agent
    labelling = learning.labels is not None
    if config.workers == 0:
        oracle = PrimitiveOracle(env, config.demo_stiffness) if labelling else None
        yield lambda: _train_episode(env, learning, oracle)
        return
    env_kwargs = config.env_kwargs()
    dims = (agent.obs_dim, agent.n, agent.p, agent.config.hidden)
    with RolloutWorkers(config.workers, env_kwargs, dims, config.seed,
                        learning.counters.episodes,
                        {"stiffness": config.demo_stiffness} if labelling else None
                        ) as workers:
        if learning.counters.atomic >= config.random_steps:
            workers.publish(agent.policy)
        yield lambda: _ingest_episode(workers, learning, env.names)


#: Called with the run folder and a progress dict after every checkpoint.
OnCheckpoint = Callable[[Path, dict], None]


def train(out: Path | str, config: TrainConfig | None = None, resume: bool = False,
          force: bool = False, steps: int | None = None, show_progress: bool = True,
          on_checkpoint: OnCheckpoint | None = None, max_wall_s: float | None = None
          ) -> dict:
    """Train (or resume) a run in folder ``out``.

    Parameters
    ----------
    out : path
        Run folder.
    config : TrainConfig
        Needed for a new run; on resume the folder's ``config.json`` is used.
    resume : bool
        Continue from ``out/checkpoint.pt``.
    force : bool
        Overwrite an existing run folder.
    steps : int, optional
        On resume: a new total of atomic steps (to extend a finished run).
    show_progress : bool
        Show a rich progress bar.
    on_checkpoint : callable, optional
        ``f(out, progress)`` after every checkpoint, ``progress`` holding
        ``atomic_steps``, ``episodes``, ``wall_s``, ``success_rate`` (of the last
        evaluation, NaN before one) and ``done`` (True once, after ``metrics.json`` and
        ``policy.npz`` are written). Ray Tune's trials report through it.
    max_wall_s : float, optional
        On resume: a new wall-clock limit, s over the whole run (to extend a run that
        stopped at its ``max_wall_s``).

    Returns
    -------
    dict
        The final evaluation (see :func:`vistiff.rl.evaluate.evaluate`, without the
        per-episode list), plus ``atomic_steps``, ``calls``, ``updates``, ``wall_s``.
    """
    out = Path(out)
    # A new run's environment options are checked by building it, before any file is written.
    env = make_env(**config.env_kwargs()) if config is not None and not resume else None
    config, state = _open_run(out, config, resume, force, steps, max_wall_s)
    torch.set_num_threads(config.threads)
    env, eval_env = env or make_env(**config.env_kwargs()), make_env(**config.env_kwargs())
    agent, buffer, rng = _learner(env, config, state)
    labels = (LabelBuffer(buffer.capacity, agent.obs_dim, agent.p)
              if config.oracle_labels > 0 else None)
    counters, rows = Counters(next_ckpt=config.checkpoint_every), {"train": [], "eval": []}
    if state is not None:
        counters, rows = _restore(state, agent, buffer, rng, labels)
    logs = _Logs(out, rows, counters.atomic)
    t_start = time.perf_counter() - counters.wall
    learning = _Learning(agent, buffer, rng, config, counters, labels)
    demo_col = TRAIN_COLUMNS.index("demo")
    demos = _demo_episodes(env, learning, sum(r[demo_col] == 1.0 for r in rows["train"]))
    try:
        with _progress_bar(show_progress) as bar, _episode_source(env, learning
                                                                  ) as next_episode:
            job = bar.add_task(f"{config.task} {config.method}", total=config.steps,
                               completed=counters.atomic, info="")
            while counters.atomic < config.steps and not _out_of_time(config, t_start):
                if counters.atomic >= counters.next_eval:
                    _evaluate(eval_env, agent, config.eval_episodes, counters, logs, t_start)
                    _keep_best(out, agent, config, rows["eval"])
                    counters.next_eval += config.eval_every
                row = next(demos, None)
                if row is None:
                    row = {**next_episode(), "demo": 0.0}
                logs.add("train", {**row, "episode": counters.episodes,
                                   "atomic_steps": counters.atomic, "calls": counters.calls,
                                   "updates": agent.updates,
                                   "wall_s": time.perf_counter() - t_start})
                bar.update(job, completed=min(counters.atomic, config.steps),
                           info=f"return {row['return']:7.1f}")
                if counters.atomic >= counters.next_ckpt:
                    _checkpoint(out, learning, rows, t_start)
                    counters.next_ckpt += config.checkpoint_every
                    _announce(on_checkpoint, out, counters, rows, False)
        final = _evaluate(eval_env, agent, config.eval_episodes, counters, logs, t_start)
        _keep_best(out, agent, config, rows["eval"])
        _checkpoint(out, learning, rows, t_start)
        save_policy(out / "policy.npz", agent, config)
    finally:
        logs.close()
    summary = _write_summary(out, final, counters, agent.updates)
    _announce(on_checkpoint, out, counters, rows, True)
    return summary


def _announce(on_checkpoint: OnCheckpoint | None, out: Path, counters: Counters,
              rows: dict[str, list[list[float]]], done: bool) -> None:
    if on_checkpoint is None:
        return
    last = rows["eval"][-1][EVAL_COLUMNS.index("success_rate")] if rows["eval"] else math.nan
    on_checkpoint(out, {"atomic_steps": counters.atomic, "episodes": counters.episodes,
                        "wall_s": counters.wall, "success_rate": last, "done": done})
