"""A trained policy's primitive calls, episode by episode, beside the oracle's choice.

    python scripts/policy_calls.py RUN [--episodes 10] [--seed 50000] [--calls 4]

For each episode (seeds from ``--seed``) it prints where the object starts, then the
first ``--calls`` calls of the deterministic policy, each with the primitive oracle's
call in the same state (what the privileged planner would do there) and the
parameters of both in [−1, 1], then the episode's success and how many calls of each
primitive it made. The policy's calls are the ones played; the oracle only looks.
Reading the two side by side shows where a learned policy departs from a plan that
solves the task (a wrong primitive, or the right one with parameters off).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.oracle import PrimitiveOracle


def episode(env, agent, oracle: PrimitiveOracle, seed: int, calls: int) -> list[str]:
    """Play one episode with the policy; the printed lines."""
    obs, _ = env.reset(seed=seed)
    lines, used, done = [f"seed {seed}: object {np.round(env.task.object_state(), 3)}"], [], False
    while not done:
        k, p = agent.act(obs, deterministic=True)
        ko, po = oracle(obs)
        if len(used) < calls:
            n = env.library.param_dims[env.names[k]]
            no = env.library.param_dims[env.names[ko]]
            lines.append(f"  call {len(used)}: policy {env.names[k]} {np.round(p[:n], 2)}"
                         f" | oracle {env.names[ko]} {np.round(po[:no], 2)}")
        used.append(env.names[k])
        obs, _, term, trunc, info = env.step((k, p))
        done = term or trunc
    lines.append(f"  success {info['success']}, calls {dict(Counter(used))}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder or an hrl-policy file")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=50_000)
    ap.add_argument("--calls", type=int, default=4, help="calls printed per episode")
    args = ap.parse_args()
    if args.episodes < 1 or args.calls < 0:
        ap.error(f"--episodes must be ≥ 1 and --calls ≥ 0, got {args.episodes} and "
                 f"{args.calls}")
    settings, agent = load_policy(args.run)
    env = policy_env(settings)
    oracle = PrimitiveOracle(env)
    wins = 0
    for i in range(args.episodes):
        lines = episode(env, agent, oracle, args.seed + i, args.calls)
        wins += env.task.success()
        print("\n".join(lines))
    print(f"{wins} of {args.episodes} episodes successful")


if __name__ == "__main__":
    main()
