"""HRL speed: primitive-environment throughput against the bare controlled task, and the
cost of one hybrid-SAC update with MAPLE's and the CPU preset's hyperparameters.

Both are ratios measured in the same run: atomic steps of the PAMDP environment under
random primitive calls, against replaying the Commands and physics steps those calls
sent straight into ``task.step`` (the same states and contacts: what the primitives add
on top of the controller is their Python stage logic, power sampling and affordances),
and a MAPLE update against a CPU-preset update.

Usage::

    python bench/hrl_speed.py [--task lift] [--json out.json] [--runs RUN...]

``--runs`` also splits finished one-process training runs' wall-clock into updates
(their count times one update at the run's own settings, timed here) and the rest.
"""

from __future__ import annotations

import argparse
import csv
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


def update_ms(obs_dim: int, n: int, p: int, preset: dict, repeats: int = 10,
              labels: int = 0) -> float:
    """Milliseconds per hybrid-SAC update with ``preset`` (one thread, a synthetic batch,
    with ``labels`` oracle labels to clone besides, as ``--oracle-labels`` adds)."""
    import torch

    from vistiff.rl.sac import HybridSAC, SACConfig

    torch.set_num_threads(1)
    cfg = SACConfig.from_dict(preset)
    agent, b = HybridSAC(obs_dim, n, p, cfg), cfg.batch_size
    batch = {"obs": torch.randn(b, obs_dim), "k": torch.randint(0, n, (b,)),
             "params": torch.rand(b, p) * 2 - 1, "reward": torch.randn(b),
             "next_obs": torch.randn(b, obs_dim), "done": torch.zeros(b),
             "kept": torch.arange(b) < b // 4}  # a quarter demonstrations (bc_weight)
    if labels:
        batch.update({"label_obs": torch.randn(labels, obs_dim),
                      "label_k": torch.randint(0, n, (labels,)),
                      "label_params": torch.rand(labels, p) * 2 - 1})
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


def run_share(run: Path, repeats: int = 30) -> dict:
    """Where a finished one-process training run spent its wall-clock: its update count
    from its first update to its end times one update of its own SAC configuration,
    timed here, against the wall-clock of that stretch (the rest is simulation, primitives, buffer
    and evaluations). Meaningful for ``workers: 0`` runs, timed under the same load."""
    from vistiff.rl.sac import SACConfig
    from vistiff.rl.train import TrainConfig

    cfg = json.loads((run / "config.json").read_text())
    if cfg.get("workers", 0) != 0:
        raise SystemExit(f"{run}: the share is for one-process runs, it used workers")
    with open(run / "train.csv") as f:
        rows = [r for r in csv.DictReader(f) if float(r["updates"]) > 0]
    first, last = rows[0], rows[-1]
    e = make_env(cfg["task"])
    labels = TrainConfig.from_dict(cfg).labels_per_batch(
        SACConfig.from_dict(cfg["sac"]).batch_size)
    ms = update_ms(e.observation_space.shape[0], len(e.names), e.max_params, cfg["sac"],
                   repeats, labels)
    updates = float(last["updates"]) - float(first["updates"])
    wall = float(last["wall_s"]) - float(first["wall_s"])
    steps = float(last["atomic_steps"]) - float(first["atomic_steps"])
    return {"run": str(run), "task": cfg["task"], "ms_per_update": ms,
            "updates": int(updates), "wall_s": wall, "atomic_steps": int(steps),
            "updates_per_100k_atomic": 1e5 * updates / steps,
            "update_share": updates * ms / 1000 / wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="lift")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--runs", type=Path, nargs="+", default=[],
                    help="one-process run folders: also the share of their wall-clock "
                         "spent in updates, at their own SAC settings")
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
    res["runs"] = [run_share(r) for r in args.runs]
    for r in res["runs"]:
        print(f"{r['run']}: {r['ms_per_update']:.1f} ms per update, "
              f"{r['updates_per_100k_atomic']:.0f} updates per 100k atomic steps, updates "
              f"{100 * r['update_share']:.0f} % of {r['wall_s']:.0f} s, the rest "
              f"{100 * (1 - r['update_share']):.0f} %")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
