"""A run with ``--actor-ema``: its averaged actor against its current one, on the same seeds.

    python scripts/ema_pair.py RUN [--episodes 50] [--seed 50000]

Loads the run's checkpoint (both actors are in it) and plays each deterministically on
the seeds that ``vistiff eval`` uses; prints one JSON object with ``average`` (the actor
that ``vistiff eval RUN`` and ``policy.npz`` use) and ``current`` (the actor a run
without ``--actor-ema`` would have ended with after the same updates: the learner's
updates do not depend on the average), each ``vistiff eval``'s figures, and ``paired``:
how many seeds only one of the two solved.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.evaluate import run_episode


def successes(env, agent, episodes: int, seed: int) -> list[bool]:
    """Success at the end of each of ``episodes`` episodes from ``seed`` on."""
    return [run_episode(env, lambda o: agent.act(o, deterministic=True), seed + i)["success"]
            for i in range(episodes)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder trained with --actor-ema")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=50_000)
    args = ap.parse_args()
    settings, agent = load_policy(args.run)
    if agent.policy_average is None:
        raise SystemExit(f"{args.run} was trained without --actor-ema: it has one actor")
    env = policy_env(settings)
    average = successes(env, agent, args.episodes, args.seed)
    agent.policy_average = None
    current = successes(env, agent, args.episodes, args.seed)
    print(json.dumps({
        "episodes": args.episodes, "seed": args.seed,
        "average": {"success_rate": sum(average) / args.episodes},
        "current": {"success_rate": sum(current) / args.episodes},
        "paired": {"only_average": sum(a and not c for a, c in zip(average, current, strict=True)),
                   "only_current": sum(c and not a for a, c in zip(average, current, strict=True))},
    }, indent=2))


if __name__ == "__main__":
    main()
