"""Roll out a primitive policy and summarise what it did.

Besides the task's episode meter, every episode is scored on the force metrics of
:mod:`vistiff.rl.forces` (impact, unintended contact, object force beyond need), sampled
at the logic rate from the primitives' drive, and can be disturbed once
(:mod:`vistiff.rl.disturb`).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from vistiff._checks import positive_int
from vistiff.command import Command
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import InvalidArgumentError
from vistiff.rl.disturb import Disturbance, Disturber
from vistiff.rl.forces import (
    METRIC_KEYS,
    ForceProbe,
    episode_metrics,
    object_need,
    window_metrics,
)
from vistiff.rl.primitives import impedance_library

#: A policy maps an observation to (primitive index, params (P,)).
Policy = Callable[[np.ndarray], tuple[int, np.ndarray]]
#: Seed of the first evaluation episode (training episodes draw theirs from the run's
#: own random stream).
EVAL_SEED = 10_000
FRESH_SEED = 50_000  #: First seed of the 50-episode fresh evaluations no run trains on.


def random_policy(env: PrimitiveEnv, seed: int = 0) -> Policy:
    """Uniform primitive and uniform parameters in [−1, 1]."""
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray) -> tuple[int, np.ndarray]:
        return int(rng.integers(len(env.names))), rng.uniform(-1.0, 1.0, env.max_params)

    return act


#: Force keys of an episode summary that :func:`evaluate` averages (see
#: :func:`vistiff.rl.forces.episode_metrics`).
FORCE_KEYS = METRIC_KEYS
#: The same while a disturbance acts (:func:`vistiff.rl.forces.window_metrics`).
DISTURBED_KEYS = ("disturbed_peak_force", "disturbed_mean_force",
                  *(f"disturbed_{k}" for k in FORCE_KEYS))


class TickDrive:
    """A primitives' drive that calls ``on_tick()`` after every logic period it steps.

    Parameters
    ----------
    inner : Drive
        The drive Commands go to (:class:`vistiff.rl.primitives.TaskDrive` or a backend's).
    every : int
        Physics steps per logic period.
    on_tick : callable
        Called with no argument after each period.
    """

    def __init__(self, inner: Any, every: int, on_tick: Callable[[], None]) -> None:
        self.inner, self.every, self.on_tick = inner, every, on_tick

    def reset(self) -> None:
        """Reset the inner drive."""
        self.inner.reset()

    def command(self, cmd: Command) -> None:
        """Hand ``cmd`` to the inner drive."""
        self.inner.command(cmd)

    def step(self, n: int) -> None:
        """Step ``n`` physics steps, a logic period at a time."""
        while n > 0:
            k = min(n, self.every)
            self.inner.step(k)
            n -= k
            self.on_tick()

    @property
    def target(self) -> np.ndarray:
        """The inner drive's target position (3,), m."""
        return self.inner.target

    @property
    def stiffness(self) -> np.ndarray:
        """The inner drive's commanded stiffness (6, 6)."""
        return self.inner.stiffness


@contextmanager
def _ticking(env: PrimitiveEnv, on_tick: Callable[[], None] | None) -> Iterator[None]:
    """Route ``env``'s primitives through a :class:`TickDrive` while inside."""
    if on_tick is None:
        yield
        return
    library = impedance_library(env)
    inner = library.drive
    library.drive = TickDrive(inner, env.task.logic_every, on_tick)
    try:
        yield
    finally:
        library.drive = inner


def _rollout(env: PrimitiveEnv, policy: Policy, obs: np.ndarray
             ) -> tuple[float, list[np.ndarray], list[str]]:
    """Act until the episode ends: return, per atomic step stiffness (3,) and primitive."""
    ret, done = 0.0, False
    k_steps: list[np.ndarray] = []
    names: list[str] = []
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        n, trace = info["atomic_steps"], info["stiffness_trace"]
        held = np.diag(env.task.controller.stiffness)[:3]
        k_steps.extend(trace if trace.shape[0] else np.tile(held, (n, 1)))
        names.extend([info["primitive"]] * n)
        ret += r
        done = term or trunc
    return ret, k_steps, names


def _probed_rollout(env: PrimitiveEnv, policy: Policy, obs: np.ndarray, seed: int,
                    disturbance: Disturbance | None
                    ) -> tuple[float, list[np.ndarray], list[str], dict]:
    """:func:`_rollout` with the force probe and the disturbance; their summary."""
    probe = ForceProbe(env.task)
    disturber = None if disturbance is None else Disturber(disturbance)

    def on_tick() -> None:
        probe.sample()
        if disturber is not None:
            disturber.tick(env.task)

    applied: dict = {}
    if disturber is not None:
        disturber.begin(env, seed)
        env.observers.append(disturber)
    try:
        with _ticking(env, on_tick):
            ret, k_steps, names = _rollout(env, policy, obs)
    finally:
        if disturber is not None:
            env.observers.remove(disturber)
            applied = disturber.end(env)
    trace, need = probe.trace(), object_need(env.task)
    forces = episode_metrics(trace, need)
    if disturber is not None:
        onset = applied["disturbance_time"] if applied["disturbed"] else None
        forces |= window_metrics(trace, need, onset) | applied
    return ret, k_steps, names, forces


def run_episode(env: PrimitiveEnv, policy: Policy, seed: int, forces: bool = True,
                disturbance: Disturbance | None = None) -> dict:
    """One episode from ``reset(seed)``; returns its summary (see :func:`evaluate`: ``success``
    holds at the episode's end, ``ever_success`` at any atomic step) plus,
    per atomic step, ``stiffness_steps`` (T, 3) N/m (open and close hold the commanded
    one) and ``primitive_steps`` (the primitive running).

    With ``forces`` (default) the summary adds the force metrics :data:`FORCE_KEYS`;
    with a ``disturbance`` (which needs ``forces``), what was applied (``disturbed``,
    ``disturbance_time``, …) and :data:`DISTURBED_KEYS`. Without either, nothing but the
    task's meter watches the episode.
    """
    if disturbance is not None and not forces:
        raise ValueError("disturbance needs forces=True: its metrics are force metrics")
    if disturbance is not None and getattr(env.library, "drive", None) is None:
        raise InvalidArgumentError(f"a disturbance acts through the primitives' drive, and "
                                   f"env.library ({type(env.library).__name__}) has none")
    obs, _ = env.reset(seed=seed)
    probed: dict = {}
    if forces and getattr(env.library, "drive", None) is not None:
        ret, k_steps, names, probed = _probed_rollout(env, policy, obs, seed, disturbance)
    else:
        ret, k_steps, names = _rollout(env, policy, obs)
    m = env.task.metrics()
    log = env.episode_log
    steps = np.array([e["atomic_steps"] for e in log], dtype=np.float64)
    ks = [(e["stiffness"], n) for e, n in zip(log, steps, strict=True)
          if e["stiffness"] is not None and n > 0]
    mean_k = (float(sum(k.mean() * n for k, n in ks) / sum(n for _, n in ks)) if ks
              else float("nan"))
    return {
        "success": bool(env.task.success()), "ever_success": bool(env.ever_success),
        "return": ret,
        "sequence": [e["primitive"] for e in log],
        "primitive_success": [bool(e["primitive_success"]) for e in log],
        "affordance": [float(e["affordance"]) for e in log],
        "mean_stiffness": mean_k,
        "peak_force": m["peak_force"], "mean_force": m["mean_force"],
        "peak_object_force": m["peak_object_force"],
        "controller_energy": m["controller_energy"],
        "stiffness_steps": np.array(k_steps).reshape(-1, 3), "primitive_steps": names,
        **probed,
    }


def evaluate(env: PrimitiveEnv, policy: Policy, episodes: int, seed: int = EVAL_SEED,
             forces: bool = True, disturbance: Disturbance | None = None) -> dict:
    """Run ``episodes`` episodes with seeds ``seed, seed + 1, …``.

    Returns
    -------
    dict
        ``success_rate`` (the task's success holds at the end of the episode: a cube lifted
        and still held, not one tossed through the success height),
        ``success_rate_any_step`` (success at any atomic step), ``mean_return``,
        ``primitive_usage`` (share of calls per primitive), ``mean_stiffness`` (N/m,
        atomic-step weighted over stiffness-carrying calls), ``peak_force`` and
        ``mean_force`` (N, F/T sensor, mean over episodes), ``peak_object_force`` (N),
        ``controller_energy`` (J), ``mean_calls`` and ``episodes`` (the per-episode
        summaries). With ``forces`` (default), the means over episodes of the force
        metrics :data:`FORCE_KEYS` (N, s; ``impact_force`` is each episode's largest
        impact; the excess-force means skip the episodes, or tasks, without one). With a
        ``disturbance``: ``disturbance`` (what was asked), ``disturbed_rate`` (share of
        episodes it was applied in before they ended) and the means of
        :data:`DISTURBED_KEYS` over those episodes.
    """
    eps = [run_episode(env, policy, seed + i, forces, disturbance)
           for i in range(positive_int("episodes", episodes))]
    usage = Counter(name for e in eps for name in e["sequence"])
    total = sum(usage.values())

    def mean(key: str) -> float:
        vals = [e[key] for e in eps if np.isfinite(e[key])]
        return float(np.mean(vals)) if vals else float("nan")

    return {
        "success_rate": float(np.mean([e["success"] for e in eps])),
        "success_rate_any_step": float(np.mean([e["ever_success"] for e in eps])),
        "mean_return": mean("return"),
        "primitive_usage": {n: usage.get(n, 0) / total for n in env.names},
        "mean_stiffness": mean("mean_stiffness"),
        "peak_force": mean("peak_force"), "mean_force": mean("mean_force"),
        "peak_object_force": mean("peak_object_force"),
        "controller_energy": mean("controller_energy"),
        "mean_calls": float(np.mean([len(e["sequence"]) for e in eps])),
        **{k: mean(k) for k in FORCE_KEYS if k in eps[0]},
        **({} if disturbance is None else {
            "disturbance": disturbance.as_dict(),
            "disturbed_rate": float(np.mean([e["disturbed"] for e in eps])),
            **{k: mean(k) for k in DISTURBED_KEYS}}),
        "episodes": eps,
    }
