"""HRL training throughput with env worker processes (``--workers``) against one process.

The same training configuration runs once per worker count, from scratch; the timed
stretch is from the first ``train.csv`` row past the random phase (updates running) to
the end, so each figure is wall-clock per 100k atomic steps of real training. In one
process it also measures where the time goes: hybrid-SAC updates (their count times
the measured cost of one update) against everything else (simulation, primitives,
buffer). Ratios are against the single process, measured in the same run.

    python bench/hrl_workers.py --task lift --steps 20000 --workers 0 1 2 \
        --out bench-out/hrl-workers

writes ``metrics.json`` and ``report.md`` (computed from it).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import time
from pathlib import Path

import numpy as np
from hrl_speed import update_ms

from vistiff.rl.pamdp import make_env
from vistiff.rl.sac import SAC_PRESETS
from vistiff.rl.train import TrainConfig, train


def _rows(run: Path) -> list[dict[str, float]]:
    with open(run / "train.csv") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def measure(task: str, steps: int, workers: int, preset: dict, upc: int, out: Path) -> dict:
    """Train once; wall-clock per 100k atomic steps after the random phase."""
    run = out / f"workers{workers}"
    shutil.rmtree(run, ignore_errors=True)
    random_steps = min(3000, steps // 4)
    cfg = TrainConfig(task=task, steps=steps, seed=0, random_steps=random_steps,
                      updates_per_call=upc, eval_every=10**9, eval_episodes=1,
                      checkpoint_every=10**9, workers=workers, sac=dict(preset))
    t0 = time.perf_counter()
    train(run, cfg, show_progress=False)
    total = time.perf_counter() - t0
    rows = [r for r in _rows(run) if r["atomic_steps"] > random_steps and r["updates"] > 0]
    first, last = rows[0], rows[-1]
    per_100k = (last["wall_s"] - first["wall_s"]) / (last["atomic_steps"]
                                                     - first["atomic_steps"]) * 1e5
    return {"workers": workers, "wall_s": total, "s_per_100k_atomic": per_100k,
            "updates": int(last["updates"] - first["updates"]),
            "timed_wall_s": last["wall_s"] - first["wall_s"],
            "timed_atomic_steps": int(last["atomic_steps"] - first["atomic_steps"])}


def report(m: dict) -> str:
    base = next(r for r in m["runs"] if r["workers"] == 0)
    lines = [f"# HRL training throughput ({m['task']}, preset {m['preset_name']}, "
             f"{m['updates_per_call']} update(s) per call)", "",
             "| workers | s per 100k atomic steps | speed-up over one process |",
             "|---|---|---|"]
    for r in m["runs"]:
        lines.append(f"| {r['workers'] or 'none (one process)'} | "
                     f"{r['s_per_100k_atomic']:.0f} | "
                     f"{base['s_per_100k_atomic'] / r['s_per_100k_atomic']:.2f}x |")
    share = m["update_share_one_process"]
    lines += ["", f"One SAC update takes {m['update_ms']:.1f} ms; in one process, updates "
              f"take {100 * share:.0f} % of the timed wall-clock and everything else "
              f"(simulation, primitives, buffer) {100 * (1 - share):.0f} %."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="lift")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--preset", default="cpu", choices=sorted(SAC_PRESETS))
    ap.add_argument("--critic-layer-norm", action="store_true",
                    help="LayerNorm critics over the preset (the preset that reached the "
                         "lift target: vistiff with them)")
    ap.add_argument("--updates-per-call", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("bench-out/hrl-workers"))
    args = ap.parse_args()
    if 0 not in args.workers:
        ap.error("--workers must include 0, the single-process baseline")
    args.out.mkdir(parents=True, exist_ok=True)
    preset = {**SAC_PRESETS[args.preset], "critic_layer_norm": args.critic_layer_norm}
    runs = [measure(args.task, args.steps, w, preset, args.updates_per_call, args.out)
            for w in args.workers]
    env = make_env(args.task)
    ms = update_ms(env.observation_space.shape[0], len(env.names), env.max_params, preset,
                   repeats=30)
    base = next(r for r in runs if r["workers"] == 0)
    name = args.preset + (" + LayerNorm critics" if args.critic_layer_norm else "")
    m = {"task": args.task, "steps": args.steps, "preset_name": name,
         "preset": preset, "updates_per_call": args.updates_per_call, "update_ms": ms,
         "update_share_one_process": float(np.clip(
             base["updates"] * ms / 1000 / base["timed_wall_s"], 0.0, 1.0)),
         "runs": runs}
    (args.out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    (args.out / "report.md").write_text(report(m))
    print(report(m))


if __name__ == "__main__":
    main()
