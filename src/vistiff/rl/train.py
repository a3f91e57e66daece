"""The training loop of hybrid SAC on the primitive environments.

:func:`train` reads top to bottom: open the run folder, build the environments and the
learner (or restore them from the checkpoint), then, until the step or time budget is
spent, evaluate when due, play or take in one episode (the oracle's demonstrations
first), learn from each of its calls, log it and checkpoint when due; finally evaluate,
checkpoint and save the policy. The configuration is :mod:`vistiff.rl.config`, the
checkpoint :mod:`vistiff.rl.checkpoint`, the run folder and its logs
:mod:`vistiff.rl.runlog`. ``best_policy.npz`` is the actor as of the latest in-training
evaluation that scored at least as well as every earlier one (model selection on the
evaluation seeds, which no test uses). A run resumed from its checkpoint continues
exactly: the learner, optimiser, replay buffer and every random stream are restored, so
it ends with the same parameters as an uninterrupted run.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from vistiff._checks import finite_scalar, positive_int
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import CheckpointError, InvalidArgumentError, RunExistsError
from vistiff.rl.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    READABLE_VERSIONS,
    Counters,
    load_agent,
    load_checkpoint,
    restore,
    save_checkpoint,
)
from vistiff.rl.config import ENV_OPTIONS, TrainConfig
from vistiff.rl.evaluate import EVAL_SEED, evaluate
from vistiff.rl.labels import LabelBuffer
from vistiff.rl.nstep import NStep
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env, resolve_adaptive
from vistiff.rl.primitives import MOTION_DIMS, NAMES, impedance_library
from vistiff.rl.replay import ReplayBuffer
from vistiff.rl.runlog import (
    EVAL_COLUMNS,
    TRAIN_COLUMNS,
    RunLog,
    prepare_folder,
    read_run_config,
    write_config,
    write_summary,
)
from vistiff.rl.sac import HybridSAC
from vistiff.rl.workers import RolloutWorkers, random_action, run_training_episode
from vistiff.skills import save_skill

# Names that lived here before the split; their homes are the modules named above.
__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "DEMO_SEED", "ENV_OPTIONS",
           "EVAL_COLUMNS", "READABLE_VERSIONS", "TRAIN_COLUMNS", "CheckpointError",
           "Counters", "OnCheckpoint", "RunExistsError", "TrainConfig", "load_agent",
           "load_checkpoint", "read_run_config", "save_checkpoint", "save_policy", "train"]


def _open_run(out: Path, config: TrainConfig | None, resume: bool, force: bool,
              steps: int | None, max_wall_s: float | None
              ) -> tuple[TrainConfig, dict | None]:
    """Prepare the run folder; the configuration and, on resume, the checkpoint state."""
    if not resume and config is None:  # checked before --force may empty the folder
        raise InvalidArgumentError("config is needed to start a new run")
    if not resume and (steps, max_wall_s) != (None, None):
        raise InvalidArgumentError("steps and max_wall_s extend a resumed run; a new run "
                                   "takes them from its config")
    prepare_folder(out, resume, force)
    state = None
    if resume:
        state = load_checkpoint(out / "checkpoint.pt")
        config = read_run_config(out)
        if steps is not None:
            config.steps = positive_int("steps", steps)
        if max_wall_s is not None:
            config.max_wall_s = finite_scalar("max_wall_s", max_wall_s, 0.0, low_open=True)
    assert config is not None  # a new run's was checked above, a resumed one's read
    write_config(out, config)
    return config, state


def _learner(env: PrimitiveEnv, config: TrainConfig, state: dict | None
             ) -> tuple[HybridSAC, ReplayBuffer, np.random.Generator]:
    """A fresh learner, replay buffer and random stream for ``env``."""
    shape = env.observation_space.shape
    assert shape is not None  # a Box of (obs_dim,)
    obs_dim, p = shape[0], env.max_params
    agent = HybridSAC(obs_dim, len(env.names), p, config.sac,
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
                      task_options=config.task_options.to_kwargs(),
                      env_options=asdict(config.env_options))


def _evaluate(env: PrimitiveEnv, agent: HybridSAC, episodes: int, counters: Counters,
              logs: RunLog, t_start: float, forces: bool = False) -> dict:
    """Evaluate the deterministic policy on seeds from :data:`EVAL_SEED` and log it; the
    force metrics of compliance (:mod:`vistiff.rl.forces`) only with ``forces``, as the
    log has no columns for them."""
    res = evaluate(env, lambda o: agent.act(o, deterministic=True), episodes, seed=EVAL_SEED,
                   forces=forces)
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
        if oracle is not None and learning.labels is not None:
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
    lib, config = impedance_library(env), learning.config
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
    labels: list[tuple | None] = list(ep.labels) if ep.labels else [None] * len(ep.transitions)
    for transition, atomic, label in zip(ep.transitions, ep.atomic, labels, strict=True):
        if label is not None and learning.labels is not None:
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
    env_kwargs = config.train_env_kwargs()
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
    env = make_env(**config.train_env_kwargs()) if config is not None and not resume else None
    config, state = _open_run(out, config, resume, force, steps, max_wall_s)
    torch.set_num_threads(config.threads)
    env, eval_env = env or make_env(**config.train_env_kwargs()), make_env(**config.env_kwargs())
    learning, rows = _start(env, config, state)
    agent, counters = learning.agent, learning.counters
    log = RunLog(out, rows, counters.atomic)
    t_start = time.perf_counter() - counters.wall
    demos = _demo_episodes(env, learning, _demos_done(rows["train"]))
    try:
        with _progress_bar(show_progress) as bar, _episode_source(env, learning
                                                                  ) as next_episode:
            job = bar.add_task(f"{config.task} {config.method}", total=config.steps,
                               completed=counters.atomic, info="")
            while counters.atomic < config.steps and not _out_of_time(config, t_start):
                if counters.atomic >= counters.next_eval:
                    _evaluate(eval_env, agent, config.eval_episodes, counters, log, t_start)
                    _keep_best(out, agent, config, rows["eval"])
                    counters.next_eval += config.eval_every
                row = next(demos, None)
                if row is None:
                    row = {**next_episode(), "demo": 0.0}
                log.add("train", {**row, "episode": counters.episodes,
                                  "atomic_steps": counters.atomic, "calls": counters.calls,
                                  "updates": agent.updates,
                                  "wall_s": time.perf_counter() - t_start})
                bar.update(job, completed=min(counters.atomic, config.steps),
                           info=f"return {row['return']:7.1f}")
                if counters.atomic >= counters.next_ckpt:
                    _checkpoint(out, learning, rows, t_start)
                    counters.next_ckpt += config.checkpoint_every
                    _announce(on_checkpoint, out, counters, log, False)
        final = _evaluate(eval_env, agent, config.eval_episodes, counters, log, t_start,
                          forces=True)  # for metrics.json
        _keep_best(out, agent, config, rows["eval"])
        _checkpoint(out, learning, rows, t_start)
        save_policy(out / "policy.npz", agent, config)
    finally:
        log.close()
    summary = write_summary(out, final, counters.atomic, counters.calls, agent.updates,
                            counters.wall)
    _announce(on_checkpoint, out, counters, log, True)
    return summary


def _start(env: PrimitiveEnv, config: TrainConfig, state: dict | None
           ) -> tuple[_Learning, dict[str, list[list[float]]]]:
    """The learner's side of a new run, or of a resumed one restored from ``state``; the
    log rows so far."""
    agent, buffer, rng = _learner(env, config, state)
    labels = (LabelBuffer(buffer.capacity, agent.obs_dim, agent.p)
              if config.oracle_labels > 0 else None)
    counters = Counters(next_ckpt=config.checkpoint_every)
    rows: dict[str, list[list[float]]] = {"train": [], "eval": []}
    if state is not None:
        counters, rows = restore(state, agent, buffer, rng, labels)
    return _Learning(agent, buffer, rng, config, counters, labels), rows


def _demos_done(train_rows: list[list[float]]) -> int:
    """Demonstration episodes already played (rows of ``train.csv`` with ``demo`` = 1)."""
    col = TRAIN_COLUMNS.index("demo")
    return sum(r[col] == 1.0 for r in train_rows)


def _announce(on_checkpoint: OnCheckpoint | None, out: Path, counters: Counters,
              log: RunLog, done: bool) -> None:
    if on_checkpoint is None:
        return
    on_checkpoint(out, {"atomic_steps": counters.atomic, "episodes": counters.episodes,
                        "wall_s": counters.wall, "success_rate": log.last_success(),
                        "done": done})
