"""Do the primitives still solve their tasks when every Command goes through the safety
layer, as on a robot?

The primitive oracle (``vistiff.rl.oracle``) plays each HRL task twice on the same
episode seeds: once commanding the controller directly (as in training), once through
``vistiff.backends.policy.SafetyDrive`` (the Panda's default ``SafetyLimits``, re-filtered
at 1 kHz, as ``vistiff play`` does). A task whose primitives press below the table top
(wipe) is also played with the box's floor lowered to its primitive workspace.

    python bench/oracle_through_safety.py --episodes 20 --out bench-out/oracle-safety

writes ``metrics.json`` and ``report.md`` (the table, computed from it).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from vistiff.backends import SafetyLimits
from vistiff.backends.policy import through_backend
from vistiff.rl.evaluate import evaluate
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env
from vistiff.rl.spec import TASKS, spec_for

SEED = 20_000
KEYS = ("success_rate", "success_rate_any_step", "peak_force", "peak_object_force",
        "mean_force", "controller_energy")


def measure(task: str, episodes: int, method: str, safety: bool,
            limits: SafetyLimits | None = None) -> dict:
    """The oracle's figures on ``task``, directly or through the safety layer."""
    env = make_env(task, method=method)
    layer = through_backend(env, limits) if safety else None
    t0 = time.perf_counter()
    res = evaluate(env, PrimitiveOracle(env), episodes, seed=SEED)
    out = {k: res[k] for k in KEYS if k in res}
    out["wall_s"] = time.perf_counter() - t0
    out["limits"] = {} if layer is None else {k: v for k, v in layer.counts.items() if v}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--method", default="impedance")
    parser.add_argument("--out", type=Path, default=Path("bench-out/oracle-safety"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = {task: {"direct": measure(task, args.episodes, args.method, False),
                   "safety": measure(task, args.episodes, args.method, True)} for task in TASKS}
    for task in TASKS:
        floor = spec_for(task).workspace_low[2]
        if floor < SafetyLimits().workspace_min[2]:
            # Pressing needs targets below the surface: the cell's box lowered to the
            # primitives' own workspace floor.
            low = (*SafetyLimits().workspace_min[:2], floor)
            rows[f"{task}, box floor at {floor:g} m"] = {
                "direct": rows[task]["direct"],
                "safety": measure(task, args.episodes, args.method, True,
                                  SafetyLimits(workspace_min=low))}
    (args.out / "metrics.json").write_text(json.dumps(rows, indent=2))
    lines = [f"# The primitive oracle ({args.method}) through the safety layer\n",
             f"{args.episodes} episodes from seed {SEED}, the same seeds both ways.\n",
             "Peak force: each episode's peak F/T force at the wrist, averaged over the "
             "episodes.\n",
             "| task | success direct | success through the layer | peak force direct (N) | "
             "through the layer (N) | limits that acted (ticks) |",
             "|---|---|---|---|---|---|"]
    for task, r in rows.items():
        d, s = r["direct"], r["safety"]
        acted = ", ".join(f"{k} {v}" for k, v in s["limits"].items()) or "none"
        lines.append(f"| {task} | {100 * d['success_rate']:.0f} % | "
                     f"{100 * s['success_rate']:.0f} % | {d['peak_force']:.1f} | "
                     f"{s['peak_force']:.1f} | {acted} |")
    report = "\n".join(lines) + "\n"
    (args.out / "report.md").write_text(report)
    print(report)


if __name__ == "__main__":
    main()
