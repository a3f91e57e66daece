"""Experience collection in worker processes, apart from the learner (``--workers N``).

Each worker owns one primitive environment and an actor-only copy of the policy. It
plays whole training episodes (uniformly random actions until the learner first sends
weights) and sends each one back as arrays; the learner stores them, updates, and
publishes its new actor weights after every episode it takes in. A worker reads the
latest weights when it starts an episode, so an episode may be played by a policy a few
updates old: the price of running simulation and learning on different cores.

Processes are started with ``spawn`` (a forked PyTorch may deadlock) and are stopped by
terminating them: they hold nothing a checkpoint needs. An episode still in flight when
the learner stops is lost; its experience never reached the buffer or the logs.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from vistiff._checks import positive_int
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import VistiffError
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env
from vistiff.rl.sac import HybridPolicy

#: A policy for collection: observation (d,) → (primitive index, params (P,)).
Chooser = Callable[[np.ndarray], tuple[int, np.ndarray]]
#: Called after every call with (obs, k, params, reward, next_obs, terminated) and the
#: call's atomic steps.
OnCall = Callable[[tuple, int], None]
_POLL_S = 1.0
_START_TIMEOUT_S = 120.0


class WorkerError(VistiffError, RuntimeError):
    """A rollout worker failed or stopped answering."""


def usable_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def check_workers(workers: int) -> int:
    """Validate a worker count (≥ 1); warn when it exceeds the usable cores."""
    workers = positive_int("workers", workers)
    cores = usable_cores()
    if workers > cores:
        warnings.warn(f"workers={workers} exceeds the {cores} usable CPU cores; the workers "
                      "and the learner will share them and each runs slower",
                      RuntimeWarning, stacklevel=2)
    return workers


def random_action(rng: np.random.Generator, n: int, p: int) -> tuple[int, np.ndarray]:
    """A uniform primitive index in [0, n) and uniform params (p,) in [−1, 1]."""
    return int(rng.integers(n)), rng.uniform(-1.0, 1.0, p)


def run_training_episode(env: PrimitiveEnv, choose: Chooser, seed: int,
                         on_call: OnCall) -> tuple[float, bool]:
    """Play one episode from ``reset(seed)``; returns its return and whether the task
    succeeded at any atomic step. ``on_call`` sees every transition as it happens."""
    obs, _ = env.reset(seed=seed)
    ret, done = 0.0, False
    while not done:
        k, params = choose(obs)
        before = env.steps
        obs2, r, term, trunc, _ = env.step((k, params))
        on_call((obs, k, params, r, obs2, term), env.steps - before)
        obs, ret, done = obs2, ret + r, term or trunc
    return ret, bool(env.ever_success)


@dataclass
class WorkerEpisode:
    """One training episode played by a worker.

    Attributes
    ----------
    transitions : list of tuple
        (obs (d,), k, params (P,), reward, next_obs (d,), terminated) per call.
    atomic : list of int
        Atomic steps of each call.
    ret : float
        The episode's return.
    success : bool
        Success at any atomic step.
    labels : list of tuple
        The oracle's (k, params (P,)) from each call's state (:mod:`vistiff.rl.labels`);
        empty when the run asks for none.
    """

    transitions: list[tuple]
    atomic: list[int]
    ret: float
    success: bool
    labels: list[tuple] = field(default_factory=list)


def _latest(inbox: Any) -> Any:
    """The newest message waiting (None when there is none)."""
    msg = None
    while True:
        try:
            msg = inbox.get_nowait()
        except queue.Empty:
            return msg


def _play(env: PrimitiveEnv, policy: HybridPolicy | None, rng: np.random.Generator,
          oracle: PrimitiveOracle | None = None) -> WorkerEpisode:
    """One episode with the policy's samples (uniform random actions when None), with
    the ``oracle``'s label of every call's state when one is given."""
    n, p = len(env.names), env.max_params
    steps: list[tuple] = []
    atomic: list[int] = []
    labels: list[tuple] = []

    def on_call(transition: tuple, n_atomic: int) -> None:
        steps.append(transition)
        atomic.append(n_atomic)

    def choose(obs: np.ndarray) -> tuple[int, np.ndarray]:
        if oracle is not None:
            labels.append(oracle(obs))
        return random_action(rng, n, p) if policy is None else policy.act(obs)

    ret, success = run_training_episode(env, choose, int(rng.integers(2**31)), on_call)
    return WorkerEpisode(steps, atomic, ret, success, labels)


def _send(outbox: Any, message: tuple) -> bool:
    """Put ``message`` once there is room; False when the learner has gone (a learner
    killed without closing its workers must not leave them running)."""
    parent = mp.parent_process()
    while True:
        try:
            outbox.put(message, timeout=_POLL_S)
            return True
        except queue.Full:
            if parent is not None and not parent.is_alive():
                return False


def _worker_main(index: int, env_kwargs: dict, dims: tuple[int, int, int, int], seed: int,
                 inbox: Any, outbox: Any, labeller: dict | None) -> None:
    torch.set_num_threads(1)
    try:
        env = make_env(**env_kwargs)
        oracle = None if labeller is None else PrimitiveOracle(env, **labeller)
        policy, acting = HybridPolicy(*dims), False
        rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        while True:
            weights = _latest(inbox)
            if weights is not None:
                policy.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()})
                acting = True
            episode = _play(env, policy if acting else None, rng, oracle)
            if not _send(outbox, ("episode", index, episode)):
                return
    except Exception:  # report any failure to the learner instead of dying silently
        _send(outbox, ("error", index, traceback.format_exc()))


def worker_seed(seed: int, episodes: int, index: int) -> int:
    """The random seed of worker ``index`` started after ``episodes`` episodes: a resumed
    run's workers never replay the episodes of the workers before them."""
    return int(np.random.SeedSequence([seed, episodes, index]).generate_state(1)[0])


class RolloutWorkers:
    """``n`` worker processes playing training episodes (a context manager).

    Parameters
    ----------
    n : int
        Worker processes (≥ 1).
    env_kwargs : dict
        Arguments of :func:`vistiff.rl.pamdp.make_env` for every worker's environment.
    dims : tuple
        (obs_dim, primitives K, params P, hidden width) of the policy.
    seed : int
        Seed of the run; see :func:`worker_seed`.
    episodes : int
        Episodes the run has done so far (a resumed run starts new random streams).
    labeller : dict, optional
        Arguments of :class:`~vistiff.rl.oracle.PrimitiveOracle` (but the environment)
        for an oracle that labels every call (:attr:`WorkerEpisode.labels`); None: none.
    """

    def __init__(self, n: int, env_kwargs: dict, dims: tuple[int, int, int, int], seed: int,
                 episodes: int = 0, labeller: dict | None = None) -> None:
        ctx = mp.get_context("spawn")
        self.outbox = ctx.Queue(maxsize=2 * n)  # bounds how stale a queued episode can be
        self.inboxes = [ctx.Queue() for _ in range(n)]
        self.procs = [ctx.Process(target=_worker_main, daemon=True,
                                  args=(i, env_kwargs, dims, worker_seed(seed, episodes, i),
                                        self.inboxes[i], self.outbox, labeller))
                      for i in range(n)]
        for proc in self.procs:
            proc.start()
        self._started = False

    def publish(self, policy: HybridPolicy) -> None:
        """Send the actor's current weights to every worker."""
        weights = {k: v.detach().numpy().copy() for k, v in policy.state_dict().items()}
        for box in self.inboxes:
            box.put(weights)

    def next_episode(self) -> WorkerEpisode:
        """The next finished episode from any worker (blocks until one arrives)."""
        waited = 0.0
        while True:
            try:
                kind, index, payload = self.outbox.get(timeout=_POLL_S)
            except queue.Empty:
                waited += _POLL_S
                dead = [i for i, p in enumerate(self.procs) if not p.is_alive()]
                if dead:
                    raise WorkerError(f"rollout workers {dead} exited without a report "
                                      f"(exit codes {[self.procs[i].exitcode for i in dead]})"
                                      ) from None
                if not self._started and waited > _START_TIMEOUT_S:
                    raise WorkerError(f"no rollout worker delivered an episode within "
                                      f"{_START_TIMEOUT_S:.0f} s") from None
                continue
            if kind == "error":
                raise WorkerError(f"rollout worker {index} failed:\n{payload}")
            self._started = True
            return payload

    def close(self) -> None:
        """Stop every worker (episodes in flight are dropped)."""
        for proc in self.procs:
            proc.terminate()
        for proc in self.procs:
            proc.join(timeout=10.0)
        for q in (self.outbox, *self.inboxes):
            q.cancel_join_thread()
            q.close()

    def __enter__(self) -> RolloutWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
