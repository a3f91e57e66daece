"""How far a trained policy's motion parameters lie from the oracle's on the same states.

    python scripts/oracle_deviation.py RUN [--primitive push] [--episodes 20] [--seed 50000]

Plays the deterministic policy of a run folder or an hrl-policy file and, at every call
where both the policy and the primitive oracle (:mod:`vistiff.rl.oracle`, asked on the
same scene) pick ``--primitive``, takes the difference of their motion parameters in
the [−1, 1] action units. Prints the number of such calls and, per motion parameter, the
median absolute difference and the root mean square: the scale of error that
``--demo-noise`` (DART) would have the demonstrations recover from.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.primitives import MOTION_DIMS


def deviations(env, agent, primitive: str, episodes: int, seed: int) -> np.ndarray:
    """(calls, motion dims) policy − oracle differences where both call ``primitive``."""
    oracle, dims, out = PrimitiveOracle(env), MOTION_DIMS[primitive], []
    for s in range(seed, seed + episodes):
        obs, _ = env.reset(seed=s)
        done = False
        while not done:
            k, p = agent.act(obs, deterministic=True)
            k_oracle, p_oracle = oracle(obs)
            if env.names[k] == env.names[k_oracle] == primitive:
                out.append(p[:dims] - p_oracle[:dims])
            obs, _, terminated, truncated, _ = env.step((k, p))
            done = terminated or truncated
    return np.array(out).reshape(-1, dims)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder or an hrl-policy file")
    ap.add_argument("--primitive", default="push")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=50_000)
    args = ap.parse_args()
    settings, agent = load_policy(args.run)
    env = policy_env(settings)
    if args.primitive not in env.names or MOTION_DIMS[args.primitive] == 0:
        ap.error(f"--primitive must be one of this policy's primitives with motion "
                 f"parameters, got {args.primitive!r}")
    d = deviations(env, agent, args.primitive, args.episodes, args.seed)
    print(f"{len(d)} calls where policy and oracle both call {args.primitive}")
    print("| motion parameter | median abs difference | rms difference |")
    print("|---|---|---|")
    for i, (med, rms) in enumerate(zip(np.median(np.abs(d), axis=0),
                                       np.sqrt((d ** 2).mean(axis=0)), strict=True)):
        print(f"| {i} | {med:.3f} | {rms:.3f} |")


if __name__ == "__main__":
    main()
