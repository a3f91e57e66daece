"""Policies on plants that are not the model, in vistiff: the plant's share of a transfer.

franky-sim differs from vistiff's Panda in its plant (the FR3's joint friction and
inertias) and in what it measures and how it moves (no F/T reading, the Hand's speed, a
tracker). Here only the plant changes: each policy plays the same fresh seeds on

* ``model``: the plant the policy trained on (vistiff's Panda);
* ``friction 1.14 Nm``: the model plus franky-sim's FR3 joint friction (``frictionloss``
  1.14 Nm) on every arm joint;
* ``default mismatch``: ``vistiff.tasks.mismatch.DEFAULT`` (links 10 % heavier, 0.5 kg
  payload, 0.3 Nm friction, 1 ms latency, 0.5 N F/T noise, 1 N F/T bias),

the controller on the nominal model throughout, no safety layer (as ``vistiff eval``).

    python bench/plant_robustness.py --policy lift/impedance=shipped \\
        --policy lift/impedance-randomised=RUN/policy.npz --episodes 50 --out OUT

writes ``OUT/metrics.json`` (per policy and plant: success, its Wilson 95 % interval,
peak object force) and ``OUT/report.md``; ``--resume`` keeps rows already in OUT.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

from scipy.stats import binomtest

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.evaluate import evaluate
from vistiff.rl.pretrained import pretrained_policy
from vistiff.tasks.mismatch import DEFAULT, PlantMismatch

SEED = 50_000
PLANTS: dict[str, PlantMismatch | None] = {
    "model": None,
    "friction 1.14 Nm": PlantMismatch(joint_friction_nm=1.14),
    "default mismatch": DEFAULT,
}


def source_of(spec: str) -> tuple[str, Path]:
    """``TASK/NAME=FILE`` (``FILE`` = ``shipped``: the shipped TASK-NAME policy)."""
    key, sep, file = spec.partition("=")
    task, _, name = key.partition("/")
    if not (sep and task and name and file) or "/" in name:
        raise SystemExit(f"--policy {spec!r}: give TASK/NAME=FILE or TASK/METHOD=shipped")
    path = pretrained_policy(task, name) if file == "shipped" else Path(file)
    if load_policy(path)[0]["task"] != task:
        raise SystemExit(f"--policy {spec!r}: {path} is not a {task} policy")
    return key, path


def measure(path: Path, plant: PlantMismatch | None, episodes: int) -> dict:
    """Success and peak object force of the policy at ``path`` on ``plant``."""
    settings, agent = load_policy(path)
    res = evaluate(policy_env(settings, plant=plant),
                   lambda o: agent.act(o, deterministic=True), episodes, seed=SEED)
    k = round(res["success_rate"] * episodes)
    ci = binomtest(k, episodes).proportion_ci(0.95, method="wilson")
    return {"success_rate": res["success_rate"], "low": ci.low, "high": ci.high,
            "peak_object_force": res["peak_object_force"], "policy": str(path)}


def report(metrics: dict) -> str:
    """The table of ``metrics.json``."""
    lines = ["# Policies on plants that are not the model", "",
             f"{metrics['episodes']} episodes per row from seed {SEED}, deterministic "
             "policy, no safety layer. Success with its Wilson 95 % interval; peak object "
             "force: mean over episodes of each episode's peak, N.", "",
             "| task/policy | plant | success % | 95 % interval | peak object force N |",
             "|---|---|---|---|---|"]
    for key, rows in metrics["rows"].items():
        for plant in PLANTS:
            r = rows.get(plant)
            if r is not None:
                lines.append(f"| {key} | {plant} | {100 * r['success_rate']:.0f} | "
                             f"[{100 * r['low']:.0f}, {100 * r['high']:.0f}] | "
                             f"{r['peak_object_force']:.1f} |")
    lines += ["", f"Commit {metrics['commit']}; {metrics['wall_s']:.0f} s of wall clock."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", required=True, metavar="TASK/NAME=FILE")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--out", type=Path, default=Path("bench-out/plant-robustness"))
    parser.add_argument("--resume", action="store_true")
    args = parser.parse_args()
    sources = dict(source_of(s) for s in args.policy)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, check=False).stdout.strip() or "unknown"
    metrics: dict = {"episodes": args.episodes, "rows": {}, "wall_s": 0.0}
    out = args.out / "metrics.json"
    if args.resume and out.exists():
        metrics = json.loads(out.read_text())
        if metrics["episodes"] != args.episodes:
            raise SystemExit(f"{out} ran {metrics['episodes']} episodes: resume with those")
    metrics["commit"] = commit
    args.out.mkdir(parents=True, exist_ok=True)
    for key, path in sources.items():
        for plant_name, plant in PLANTS.items():
            done = metrics["rows"].get(key, {}).get(plant_name)
            if done is not None and done["policy"] == str(path):
                continue
            print(f"{key} on {plant_name} …", flush=True)
            start = time.perf_counter()
            metrics["rows"].setdefault(key, {})[plant_name] = measure(path, plant,
                                                                      args.episodes)
            metrics["wall_s"] += time.perf_counter() - start
            out.write_text(json.dumps(metrics, indent=2, default=float) + "\n")
    (args.out / "report.md").write_text(report(metrics))
    print(report(metrics))


if __name__ == "__main__":
    main()
