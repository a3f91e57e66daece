"""Behaviour snapshot for refactors: write one before a change, compare after it.

The snapshot holds the quick experiments' ``metrics.json`` (groove, screw, force, cut),
every task's joint trajectory under its expert at 1 kHz (controller and physics), every
Gymnasium environment's observations and rewards under seeded random actions, and two
short training runs (plain SAC; demonstrations with cloning, labels, n-step returns and
an averaged actor). A refactor that keeps behaviour compares equal to machine precision.

    python scripts/golden.py write before.json
    python scripts/golden.py compare before.json          # exits 1 on a difference
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

#: Quick experiments, each run through the CLI as a user would.
EXPERIMENTS = ("groove", "screw", "force", "cut")
#: 1 kHz ticks of each task under its expert.
TICKS = 1500
#: Gymnasium steps per environment (primitive environments: calls).
ENV_STEPS = 12
#: Relative tolerance of the comparison (floating-point reassociation only).
RTOL = 1e-9


def _experiments(work: Path) -> dict:
    out = {}
    for name in EXPERIMENTS:
        run = work / name
        subprocess.run([sys.executable, "-m", "vistiff.cli", "experiment", name, "--quick",
                        "--out", str(run)], check=True, capture_output=True)
        out[name] = json.loads((run / "metrics.json").read_text())
    return out


def _tasks() -> dict:
    import vistiff
    from vistiff.tasks.registry import names

    out = {}
    for name in names():
        task = vistiff.make(name, seed=0)
        try:
            expert = task.expert()
        except NotImplementedError:
            continue
        rows = []
        for i in range(TICKS):
            if i % task.logic_every == 0:
                task.controller.command(expert(task))
            task.step()
            if i % 100 == 99:
                rows.append(task.data.qpos.tolist())
        out[name] = {"qpos": rows, "metrics": task.metrics()}
    return out


def _envs() -> dict:
    import gymnasium as gym

    import vistiff  # noqa: F401  (registers the ids)

    out = {}
    for env_id in sorted(k for k in gym.registry if k.startswith("vistiff/")):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        env.action_space.seed(0)
        flat = lambda o: gym.spaces.flatten(env.observation_space, o).astype(float).tolist()  # noqa: E731,B023
        trace, rewards = [flat(obs)], []
        for _ in range(ENV_STEPS):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            trace.append(flat(obs))
            rewards.append(float(reward))
            if terminated or truncated:
                obs, _ = env.reset(seed=1)
        env.close()
        out[env_id] = {"obs": trace, "rewards": rewards}
    return out


def _training(work: Path) -> dict:
    import torch

    from vistiff.rl.train import TrainConfig, load_agent, train

    tiny = {"hidden": 32, "batch_size": 16, "lr": 1e-3}
    configs = {
        "lift-plain": TrainConfig(task="lift", steps=900, random_steps=300, eval_every=450,
                                  eval_episodes=1, checkpoint_every=450, sac=tiny),
        "door-demos": TrainConfig(
            task="door", steps=900, random_steps=200, eval_every=450, eval_episodes=1,
            checkpoint_every=450, demo_episodes=1, demo_fraction=0.25, oracle_labels=0.25,
            n_step=2, updates_per_call=2, seed=3,
            sac={**tiny, "bc_weight": 1.0, "actor_ema": 0.1, "critic_layer_norm": True,
                 "normalize_obs": True, "independent_heads": True, "max_alpha": 1.0}),
    }
    out = {}
    for name, config in configs.items():
        torch.manual_seed(0)
        summary = train(work / name, config, show_progress=False)
        summary.pop("wall_s")
        _, agent = load_agent(work / name)
        params = agent.parameters_vector()
        out[name] = {"summary": summary, "param_sum": float(params.sum()),
                     "param_sq": float((params ** 2).sum()), "params_head": params[:20].tolist(),
                     "train_csv": (work / name / "train.csv").read_text().splitlines()[1:3]}
    return out


def snapshot() -> dict:
    """Every part of the snapshot, as plain JSON values."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        return {"experiments": _experiments(work), "tasks": _tasks(), "envs": _envs(),
                "training": _training(work)}


#: Column of ``wall_s`` in the ``train.csv`` rows the snapshot keeps.
_WALL_COLUMN = 6


def _drop_times(value: object) -> object:
    """Wall-clock entries differ run to run; everything else must not."""
    if isinstance(value, dict):
        return {k: [",".join(c for i, c in enumerate(row.split(",")) if i != _WALL_COLUMN)
                    for row in v] if k == "train_csv" else _drop_times(v)
                for k, v in value.items()
                if not any(t in k for t in ("wall", "time_s", "seconds", "elapsed"))}
    if isinstance(value, list):
        return [_drop_times(v) for v in value]
    return value


def differences(a: object, b: object, path: str = "") -> list[str]:
    """Paths where ``a`` and ``b`` differ beyond :data:`RTOL` (NaN equals NaN)."""
    if isinstance(a, dict) and isinstance(b, dict):
        found = [f"{path}/{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            found += differences(a[k], b[k], f"{path}/{k}")
        return found
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in differences(x, y, f"{path}[{i}]")]
    if isinstance(a, float) and isinstance(b, float | int):
        if math.isnan(a) and math.isnan(b):
            return []
        return [] if math.isclose(a, b, rel_tol=RTOL, abs_tol=1e-12) else [f"{path}: {a} != {b}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("write", "compare"))
    parser.add_argument("file", type=Path, help="snapshot JSON")
    args = parser.parse_args(argv)
    now = _drop_times(snapshot())
    if args.action == "write":
        args.file.write_text(json.dumps(now) + "\n")
        print(f"wrote {args.file}")
        return 0
    found = differences(_drop_times(json.loads(args.file.read_text())), now)
    for line in found[:50]:
        print(line)
    print(f"{len(found)} differences" if found else "equal")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
