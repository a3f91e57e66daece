"""Roll out a primitive policy and summarise what it did."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from vistiff._checks import positive_int
from vistiff.envs.primitive_env import PrimitiveEnv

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


def run_episode(env: PrimitiveEnv, policy: Policy, seed: int) -> dict:
    """One episode from ``reset(seed)``; returns its summary (see :func:`evaluate`: ``success``
    holds at the episode's end, ``ever_success`` at any atomic step) plus,
    per atomic step, ``stiffness_steps`` (T, 3) N/m (open and close hold the commanded
    one) and ``primitive_steps`` (the primitive running)."""
    obs, _ = env.reset(seed=seed)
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
    }


def evaluate(env: PrimitiveEnv, policy: Policy, episodes: int, seed: int = EVAL_SEED) -> dict:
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
        summaries).
    """
    eps = [run_episode(env, policy, seed + i)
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
        "episodes": eps,
    }
