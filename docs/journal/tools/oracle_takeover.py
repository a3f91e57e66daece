"""Which of a trained policy's calls lose its episodes: the oracle takes over after call N.

    python scripts/oracle_takeover.py RUN --after N [--episodes 50] [--seed 50000]

Plays the deterministic policy of a run folder or an hrl-policy file for its first ``N``
calls of each episode, then the primitive oracle (:mod:`vistiff.rl.oracle`, which plans
from the scene and not from its own history) to the episode's end, on the seeds that
``vistiff eval`` uses. Prints the success at the end with the takeover and, per episode
that fails, its seed, the block's end distance (the task's ``task_metrics()``) and its
calls (``p:`` the policy's, ``o:`` the oracle's). ``N = 0`` is the oracle alone; with N
large the policy alone. Where success with the takeover after ``N`` calls is far above
the policy's, its calls after the ``N``-th are what fail.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.oracle import PrimitiveOracle


def takeover_episode(env, agent, oracle: PrimitiveOracle, after: int, seed: int
                     ) -> tuple[bool, list[str]]:
    """Success at the end of one episode whose first ``after`` calls are the policy's and
    the rest the oracle's; and its calls, ``p:name`` or ``o:name``."""
    obs, _ = env.reset(seed=seed)
    calls: list[str] = []
    done = False
    while not done:
        mine = len(calls) < after
        action = agent.act(obs, deterministic=True) if mine else oracle(obs)
        calls.append(("p:" if mine else "o:") + env.names[action[0]])
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    return bool(env.task.success()), calls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder or an hrl-policy file")
    ap.add_argument("--after", type=int, required=True, help="calls the policy makes")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=50_000)
    args = ap.parse_args()
    if args.after < 0:
        ap.error(f"--after must be >= 0, got {args.after}")
    settings, agent = load_policy(args.run)
    env = policy_env(settings)
    oracle = PrimitiveOracle(env)
    wins = 0
    for seed in range(args.seed, args.seed + args.episodes):
        success, calls = takeover_episode(env, agent, oracle, args.after, seed)
        wins += success
        if not success:
            ends = ", ".join(f"{k} {v:.3f}" for k, v in env.task.task_metrics().items())
            print(f"seed {seed}: end {ends}; {len(calls)} calls: {' '.join(calls)}")
    print(f"policy for {args.after} calls, then the oracle: success {wins} of "
          f"{args.episodes} at the end")


if __name__ == "__main__":
    main()
