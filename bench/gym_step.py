"""What the Gymnasium step adds on top of the controlled physics, and ``gymnasium.vector``.

For each task, ``gymnasium.make("vistiff/<Task>-v0")`` steps with seeded uniform random
actions at the default 20 Hz policy rate (50 physics steps of 1 ms each, the impedance
controller at every one). The env's ``task.step`` is wrapped in a timer for the run, so
one loop gives both levels over exactly the same physics:

* ``overhead_ms``: wall-clock per env step outside ``task.step`` (action mapping,
  Command, observation, reward, checks, info, the Gymnasium wrappers);
* ``ratio_to_task_step``: time in ``task.step`` over time in ``env.step``, i.e. the
  env's steps/s as a share of what ``task.step(50)`` alone runs at for that physics;
* ``ratio_to_raw``: the env's physics steps/s as a share of bare ``mj_step`` on the same
  model afterwards (torques held), the figure issue 37 quotes.

The first two are also given in this thread's CPU time (``time.thread_time``), which a
machine shared with other work does not inflate by descheduling this process. Last,
``warm_overhead_ms`` times ``env.step`` with ``task.step`` made a no-op, best of 20
passes: the overhead with its caches warm (after 50 physics steps they are not), its floor.

Each task runs ``--repeats`` times, interleaved; the medians are reported (the per-step
figures are medians over the repeats of the mean per step). With ``--vector N`` it then
times ``gymnasium.vector.AsyncVectorEnv`` of N ``vistiff/Lift-v0`` processes (one per
core) against one env in this process, env steps summed over the envs.

Usage::

    python bench/gym_step.py [--tasks lift push door] [--steps 400] [--repeats 5]
                             [--vector 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import vistiff
from vistiff.envs import env_id


def _timed_task_step(task: Any) -> list[float]:
    """Shadow ``task.step`` with a copy that adds its wall-clock and CPU time to the
    returned cells ``[wall, cpu]``."""
    spent = [0.0, 0.0]
    step, clock, cpu = task.step, time.perf_counter, time.thread_time

    def timed(n: int = 1) -> None:
        t0, c0 = clock(), cpu()
        step(n)
        spent[0] += clock() - t0
        spent[1] += cpu() - c0

    task.step = timed
    return spent


def _warm_overhead(env: gym.Env, actions: np.ndarray, batches: int = 20) -> float:
    """Best per-step wall-clock, s, of ``env.step`` with ``task.step`` made a no-op: the
    overhead alone, its caches warm, the least a loaded machine inflates it (the minimum
    over ``batches`` passes through ``actions``). Leaves ``task.step`` a no-op."""
    env.unwrapped.task.step = lambda n=1: None
    best, clock = np.inf, time.perf_counter
    for _ in range(batches):
        t0 = clock()
        for action in actions:
            env.step(action)
        best = min(best, (clock() - t0) / len(actions))
    return best


def _raw_rate(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    """Bare ``mj_step`` calls per second from where the env left the state, torques held."""
    step, clock = mujoco.mj_step, time.perf_counter
    t0 = clock()
    for _ in range(steps):
        step(model, data)
    return steps / (clock() - t0)


def measure_env(task: str, steps: int, warmup: int = 20, seed: int = 0) -> dict[str, float]:
    """Time ``steps`` env steps of ``vistiff/<Task>-v0`` with random actions.

    Returns
    -------
    dict
        ``env_steps_per_s``, ``task_step_steps_per_s`` (env steps/s that ``task.step``
        alone would run at), ``overhead_ms`` (per env step), ``ratio_to_task_step``,
        the same two in this thread's CPU time (``overhead_cpu_ms``,
        ``ratio_to_task_step_cpu``: blind to time the OS gives other processes),
        ``warm_overhead_ms`` (see :func:`_warm_overhead`),
        ``raw_mj_step_per_s`` and ``ratio_to_raw``.
    """
    env = gym.make(env_id(task))
    n_physics = env.unwrapped.steps_per_action
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(warmup + steps, *env.action_space.shape))
    env.reset(seed=seed)
    spent = _timed_task_step(env.unwrapped.task)
    wall, busy, clock, cpu = 0.0, 0.0, time.perf_counter, time.thread_time
    for i, action in enumerate(actions):
        if i == warmup:  # the warm-up compiles the controller loop outside the timing
            spent[:], wall, busy = [0.0, 0.0], 0.0, 0.0
        t0, c0 = clock(), cpu()
        _, _, terminated, truncated, _ = env.step(action)
        wall += clock() - t0
        busy += cpu() - c0
        if terminated or truncated:
            env.reset()
    physics, physics_cpu = spent
    raw = _raw_rate(env.unwrapped.task.model, env.unwrapped.task.data, steps * n_physics)
    warm = _warm_overhead(env, actions[:100])
    env.close()
    return {
        "env_steps_per_s": steps / wall,
        "task_step_steps_per_s": steps / physics,
        "overhead_ms": 1e3 * (wall - physics) / steps,
        "ratio_to_task_step": physics / wall,
        "overhead_cpu_ms": 1e3 * (busy - physics_cpu) / steps,
        "ratio_to_task_step_cpu": physics_cpu / busy,
        "warm_overhead_ms": 1e3 * warm,
        "raw_mj_step_per_s": raw,
        "ratio_to_raw": steps * n_physics / wall / raw,
    }


def measure_tasks(tasks: list[str], steps: int, repeats: int) -> dict[str, dict[str, float]]:
    """:func:`measure_env` for every task, ``repeats`` rounds interleaved, medians."""
    runs: dict[str, list[dict[str, float]]] = {t: [] for t in tasks}
    for r in range(repeats):
        for t in tasks:
            runs[t].append(measure_env(t, steps, seed=r))
    return {t: {k: statistics.median(run[k] for run in rs) for k in rs[0]}
            for t, rs in runs.items()}


def _vector_rate(n_envs: int, steps: int, seed: int = 0) -> float:
    """Env steps/s (summed over the envs) of ``AsyncVectorEnv`` with ``n_envs`` Lifts."""
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("vistiff/Lift-v0")] * n_envs)
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    for _ in range(20):
        envs.step(envs.action_space.sample())
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(envs.action_space.sample())
    wall = time.perf_counter() - t0
    envs.close()
    return n_envs * steps / wall


def _single_rate(steps: int, seed: int = 0) -> float:
    """Env steps/s of one ``vistiff/Lift-v0`` in this process, stepped like the vector."""
    env = gym.make("vistiff/Lift-v0")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(20):
        env.step(env.action_space.sample())
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    return steps / wall


def measure_vector(n_envs: int, steps: int, repeats: int) -> dict[str, float]:
    """Medians over ``repeats`` interleaved rounds of one env and of the vector env.

    The vector env autoresets its sub-envs itself (Gymnasium's next-step mode).
    """
    single, vector = [], []
    for _ in range(repeats):
        single.append(_single_rate(steps))
        vector.append(_vector_rate(n_envs, steps))
    one, many = statistics.median(single), statistics.median(vector)
    return {"n_envs": n_envs, "single_env_steps_per_s": one,
            "vector_env_steps_per_s": many, "speedup": many / one}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["lift", "push", "door"],
                        choices=vistiff.tasks.names())
    parser.add_argument("--steps", type=int, default=400, help="timed env steps per run")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds")
    parser.add_argument("--vector", type=int, default=0, metavar="N",
                        help="also time AsyncVectorEnv with N Lift envs (0: skip)")
    parser.add_argument("--json", type=Path, default=None, help="write results to this file")
    args = parser.parse_args(argv)

    results: dict[str, Any] = {"tasks": measure_tasks(args.tasks, args.steps, args.repeats)}
    for task, r in results["tasks"].items():
        print(f"{task:>6}: env {r['env_steps_per_s']:7.1f} steps/s  task.step "
              f"{r['task_step_steps_per_s']:7.1f}/s  overhead {r['overhead_ms']:.3f} ms/step  "
              f"ratio to task.step {r['ratio_to_task_step']:.3f}  to raw mj_step "
              f"{r['ratio_to_raw']:.3f}  | CPU: overhead {r['overhead_cpu_ms']:.3f} ms/step, "
              f"ratio {r['ratio_to_task_step_cpu']:.3f}  | warm, no physics: "
              f"{r['warm_overhead_ms']:.3f} ms/step")
    if args.vector:
        v = measure_vector(args.vector, args.steps, args.repeats)
        results["vector"] = v
        print(f"AsyncVectorEnv x{v['n_envs']}: {v['vector_env_steps_per_s']:.1f} env steps/s, "
              f"1 env {v['single_env_steps_per_s']:.1f}/s ({v['speedup']:.2f}x)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
