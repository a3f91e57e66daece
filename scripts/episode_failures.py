"""What a trained policy's failed episodes did: their calls and the task's own measures.

    python scripts/episode_failures.py RUN [--episodes 50] [--seed 50000]

Plays the deterministic policy of a run folder or an hrl-policy file on the seeds that
``vistiff eval`` uses and prints, for each episode that fails at its end, the seed, the
task's ``task_metrics()`` at the start and at the end (push: the block's distance to its
target, m) and the sequence of primitive calls (runs of one primitive written as
``name×n``); then how many episodes succeeded and failed, by number of calls.
"""

from __future__ import annotations

import argparse
from collections import Counter
from itertools import groupby
from pathlib import Path

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.evaluate import run_episode


def runs_of(sequence: list[str]) -> str:
    """``['push', 'atomic', 'atomic']`` -> ``'push atomic×2'``."""
    parts = [(name, len(list(group))) for name, group in groupby(sequence)]
    return " ".join(name if n == 1 else f"{name}×{n}" for name, n in parts)


def measures(task) -> str:
    return ", ".join(f"{k} {v:.3f}" for k, v in task.task_metrics().items())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder or an hrl-policy file")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=50_000)
    args = ap.parse_args()
    settings, agent = load_policy(args.run)
    env = policy_env(settings)
    tally: Counter = Counter()
    for seed in range(args.seed, args.seed + args.episodes):
        env.reset(seed=seed)
        start = measures(env.task)
        ep = run_episode(env, lambda obs: agent.act(obs, deterministic=True), seed)
        tally["succeeded" if ep["success"] else "failed", len(ep["sequence"])] += 1
        if not ep["success"]:
            print(f"seed {seed}: start {start}; end {measures(env.task)}; "
                  f"{len(ep['sequence'])} calls: {runs_of(ep['sequence'])}")
    for outcome in ("succeeded", "failed"):
        counts = sorted((n, c) for (o, n), c in tally.items() if o == outcome)
        print(f"{outcome}: {sum(c for _, c in counts)} episodes; by calls "
              + ", ".join(f"{n}: {c}" for n, c in counts))


if __name__ == "__main__":
    main()
