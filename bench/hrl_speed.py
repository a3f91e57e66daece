"""HRL speed: primitive-environment throughput against the bare controlled task, and the
cost of one hybrid-SAC update with MAPLE's and the CPU preset's hyperparameters.

Both are ratios measured in the same run: atomic steps of the PAMDP environment under
random primitive calls, against replaying the Commands and physics steps those calls
sent straight into ``task.step`` (the same states and contacts: what the primitives add
on top of the controller is their Python stage logic, power sampling and affordances),
and a MAPLE update against a CPU-preset update.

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
from vistiff.rl.primitives import TaskDrive


class _Recorder(TaskDrive):
    """The task's own drive, logging every Command and physics step it passes on."""

    def __init__(self, task) -> None:
        super().__init__(task)
        self.log: list[tuple[str, object]] = []

    def command(self, cmd) -> None:
        self.log.append(("command", cmd))
        super().command(cmd)

    def step(self, n: int) -> None:
        self.log.append(("step", n))
        super().step(n)


def _episode(env, seed: int) -> int:
    """One episode of uniformly random primitive calls; its atomic steps."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    done = False
    while not done:
        action = (int(rng.integers(len(env.names))), rng.uniform(-1, 1, env.max_params))
        *_, term, trunc, _ = env.step(action)
        done = term or trunc
    return env.steps


def _replay(env, seed: int, log: list) -> float:
    """Reset to ``seed`` and send ``log`` straight to the task; the seconds it took."""
    t = env.task
    env.reset(seed=seed)
    start = time.perf_counter()
    for kind, arg in log:
        if kind == "command":
            t.controller.command(arg)
        else:
            t.step(arg)
    return time.perf_counter() - start


def env_throughput(task: str, episodes: int) -> dict:
    """Atomic steps per second of random primitive calls, against replaying the very
    Commands and physics steps they sent straight into ``task.step`` (same states, same
    contacts: the difference is what the primitives add). Each episode is timed and then
    replayed at once, so that drifts of the machine's speed hit both sides alike; the
    primitive side also pays for the logging."""
    env = make_env(task, seed=0)
    _episode(env, 2**31 - 1)  # compile and warm up before timing
    lib, t = env.library, env.task
    steps, prim_s, bare_s = 0, 0.0, 0.0
    for ep in range(episodes):
        lib.drive = _Recorder(t)
        start = time.perf_counter()
        steps += _episode(env, ep)
        prim_s += time.perf_counter() - start
        final = t.data.qpos.copy()
        bare_s += _replay(env, ep, lib.drive.log)
        # The replay went through the same states: like is compared with like.
        np.testing.assert_allclose(t.data.qpos, final, atol=1e-9)
    prim, bare = steps / prim_s, steps / bare_s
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
             "next_obs": torch.randn(b, obs_dim), "done": torch.zeros(b),
             "kept": torch.arange(b) < b // 4}  # a quarter demonstrations (bc_weight)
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
