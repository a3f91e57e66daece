"""A trained policy played as learnt, and with the stiffness of some primitives overridden.

    python scripts/stiffness_intervention.py RUN --stiffness 100 400 [--primitives push] \
        [--episodes 50] [--seed 50000] [--no-adaptive]

Each setting plays the same deterministic policy on the same seeds; only the three
translational stiffness parameters of the named primitives' calls are replaced by the
given stiffness (N/m), their motion left as the policy chose it. If success rises with
the override, the policy's own stiffness choice is what costs it success; if not, its
motions are. Prints a markdown table: success at the end and at any step, mean return,
mean contact force and peak object force, and the policy's own mean commanded
stiffness on those primitives. ``--no-adaptive`` plays an impedance policy trained with
the adaptive stiffness law with the law switched off, so that the overridden stiffness
is the one held through each call rather than the law's starting point.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vistiff._scaling import range_to_unit, unit_to_range
from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.evaluate import evaluate
from vistiff.rl.primitives import MOTION_DIMS


def overridden(env, agent, names: set[str], stiffness: float | None, chosen: list[float]):
    """The policy, with ``names``' stiffness parameters set to ``stiffness`` (None: as
    learnt); appends the policy's own commanded stiffness (N/m, mean of its 3 axes) on
    those calls to ``chosen``."""
    lib = env.library

    def act(obs: np.ndarray) -> tuple[int, np.ndarray]:
        k, p = agent.act(obs, deterministic=True)
        name = env.names[k]
        if name in names and lib.param_dims[name] > MOTION_DIMS[name]:
            dims = slice(MOTION_DIMS[name], MOTION_DIMS[name] + 3)
            chosen.append(float(unit_to_range(p[dims], lib.k_min, lib.k_max).mean()))
            if stiffness is not None:
                p = p.copy()
                p[dims] = range_to_unit(stiffness, lib.k_min, lib.k_max)
        return k, p

    return act


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder or an hrl-policy file")
    ap.add_argument("--stiffness", type=float, nargs="+", required=True, help="N/m")
    ap.add_argument("--primitives", nargs="+", default=["push"])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=50_000)
    ap.add_argument("--no-adaptive", action="store_true",
                    help="play with the adaptive stiffness law off")
    args = ap.parse_args()
    settings, agent = load_policy(args.run)
    if args.no_adaptive:
        settings = {**settings, "adaptive": False}
    env = policy_env(settings)
    lib = env.library
    if not lib.variable:
        ap.error(f"{args.run} is a static-stiffness (maple) policy: nothing to override")
    bad = [k for k in args.stiffness if not (lib.k_min <= k <= lib.k_max)]
    if bad:
        ap.error(f"--stiffness must lie in [{lib.k_min}, {lib.k_max}] N/m, got {bad}")
    print("| stiffness of " + ", ".join(args.primitives) + " calls | success, end / any step "
          "| mean return | mean contact force | peak object force | policy's own (N/m) |")
    print("|---|---|---|---|---|---|")
    for k in [None, *args.stiffness]:
        chosen: list[float] = []
        fig = evaluate(env, overridden(env, agent, set(args.primitives), k, chosen),
                       args.episodes, seed=args.seed)
        label = "as learnt" if k is None else f"{k:g} N/m"
        print(f"| {label} | {100 * fig['success_rate']:.0f} % / "
              f"{100 * fig['success_rate_any_step']:.0f} % | {fig['mean_return']:.2f} | "
              f"{fig['mean_force']:.2f} N | {fig['peak_object_force']:.0f} N | "
              f"{np.mean(chosen) if chosen else float('nan'):.0f} |", flush=True)


if __name__ == "__main__":
    main()
