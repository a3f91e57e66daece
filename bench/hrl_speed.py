"""HRL speed: primitive-environment throughput against the bare controlled task, and the
cost of one hybrid-SAC update with MAPLE's and the CPU preset's hyperparameters.

Both are ratios measured in the same run: atomic steps of the PAMDP environment
against ``task.step(50)`` chunks of the same task (what the primitives add on top of the
controller: Python stage logic, power sampling, affordances), and a MAPLE update
against a CPU-preset update.

Usage::

    python bench/hrl_speed.py [--task lift] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from vistiff.rl.pamdp import make_env


def env_throughput(task: str, episodes: int) -> dict:
    """Atomic steps per second: random primitive calls vs. bare 50-step chunks."""
    env = make_env(task, seed=0)
    rng = np.random.default_rng(0)

    def episode(seed: int) -> int:
        env.reset(seed=seed)
        done = False
        while not done:
            action = (int(rng.integers(len(env.names))), rng.uniform(-1, 1, env.max_params))
            *_, term, trunc, _ = env.step(action)
            done = term or trunc
        return env.steps

    episode(2**31 - 1)  # compile and warm up before timing
    start, steps = time.perf_counter(), 0
    for ep in range(episodes):
        steps += episode(ep)
    prim = steps / (time.perf_counter() - start)
    t = env.task
    t.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        t.step(50)
    bare = steps / (time.perf_counter() - start)
    return {"task": task, "primitive_atomic_steps_per_s": prim,
            "bare_atomic_steps_per_s": bare, "ratio": prim / bare}


def update_ms(obs_dim: int, n: int, p: int, preset: dict, repeats: int = 10) -> float:
    """Milliseconds per hybrid-SAC update with ``preset`` (one thread, a synthetic batch)."""
    import torch

    from vistiff.rl.sac import HybridSAC, SACConfig

    torch.set_num_threads(1)
    cfg = SACConfig.from_dict(preset)
    agent, b = HybridSAC(obs_dim, n, p, cfg), cfg.batch_size
    batch = {"obs": torch.randn(b, obs_dim), "k": torch.randint(0, n, (b,)),
             "params": torch.rand(b, p) * 2 - 1, "reward": torch.randn(b),
             "next_obs": torch.randn(b, obs_dim), "done": torch.zeros(b)}
    agent.update(batch)
    start = time.perf_counter()
    for _ in range(repeats):
        agent.update(batch)
    return 1000 * (time.perf_counter() - start) / repeats


def update_cost(obs_dim: int, n: int, p: int, repeats: int = 10) -> dict:
    """Milliseconds per hybrid-SAC update for the MAPLE and CPU presets (one thread)."""
    from vistiff.rl.sac import SAC_PRESETS

    out = {f"{preset}_ms_per_update": update_ms(obs_dim, n, p, SAC_PRESETS[preset], repeats)
           for preset in ("maple", "cpu")}
    out["maple_over_cpu"] = out["maple_ms_per_update"] / out["cpu_ms_per_update"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="lift")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    env = env_throughput(args.task, args.episodes)
    e = make_env(args.task)
    res = {"env": env, "sac": update_cost(e.observation_space.shape[0], len(e.names),
                                          e.max_params)}
    print(f"{args.task}: primitives {env['primitive_atomic_steps_per_s']:.0f} atomic steps/s, "
          f"bare controlled task {env['bare_atomic_steps_per_s']:.0f}/s, "
          f"ratio {env['ratio']:.2f}")
    s = res["sac"]
    print(f"hybrid SAC update: MAPLE {s['maple_ms_per_update']:.1f} ms, CPU preset "
          f"{s['cpu_ms_per_update']:.1f} ms ({s['maple_over_cpu']:.1f}x)")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
