"""Ship a trained run's actor as a pretrained policy of vistiff, with its provenance.

    python scripts/ship_pretrained.py RUN --command "vistiff train lift ..." \
        [--episodes 50 --seed 50000]

copies ``RUN/policy.npz`` to ``src/vistiff/rl/pretrained/<task>-<method>.npz`` and records
in ``provenance.json`` the command, the commit it was trained at, the seed, the run's
training figures, and the deterministic policy's evaluation on ``--episodes`` episodes
from ``--seed`` (seeds no training run used). An existing entry for the same task and
method is replaced.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.evaluate import evaluate
from vistiff.rl.pretrained import FOLDER

KEYS = ("success_rate", "success_rate_any_step", "mean_return", "mean_force", "peak_force",
        "peak_object_force", "controller_energy", "mean_stiffness", "mean_calls")


def _commit() -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=True, cwd=FOLDER).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--command", required=True, help="The command that trained the run.")
    ap.add_argument("--commit", default=None, help="Commit it was trained at (default HEAD).")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=50_000)
    args = ap.parse_args()
    config = json.loads((args.run / "config.json").read_text())
    trained = json.loads((args.run / "metrics.json").read_text())
    settings, agent = load_policy(args.run / "policy.npz")
    res = evaluate(policy_env(settings), lambda o: agent.act(o, deterministic=True),
                   args.episodes, seed=args.seed)
    key = f"{settings['task']}-{settings['method']}"
    shutil.copyfile(args.run / "policy.npz", FOLDER / f"{key}.npz")
    path = FOLDER / "provenance.json"
    records = json.loads(path.read_text()) if path.is_file() else {}
    records[key] = {
        "file": f"{key}.npz", "command": args.command, "commit": args.commit or _commit(),
        "seed": config["seed"], "config": config,
        "training": {k: trained[k] for k in ("atomic_steps", "updates", "wall_s")},
        "evaluation": {"episodes": args.episodes, "seed": args.seed,
                       **{k: res[k] for k in KEYS}},
    }
    path.write_text(json.dumps(records, indent=2, sort_keys=True) + "\n")
    print(f"{key}: success {100 * res['success_rate']:.0f} % at the end "
          f"({100 * res['success_rate_any_step']:.0f} % at any step) on {args.episodes} "
          f"episodes from seed {args.seed}; wrote {FOLDER / (key + '.npz')}")


if __name__ == "__main__":
    main()
