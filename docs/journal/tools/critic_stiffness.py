"""What a run's critics think a primitive's stiffness is worth, on the policy's own states.

    python scripts/critic_stiffness.py RUN --stiffness 25 100 200 400 [--primitive push] \
        [--last 20000]

Takes the last ``--last`` transitions of the run's replay buffer (``checkpoint.pt``),
keeps the states where the deterministic policy would call ``--primitive``, and prints
the mean of min(Q1, Q2) there with the policy's own parameters and with their three
translational stiffness parameters set to each ``--stiffness`` (N/m), motions kept.
Q is in reward units × ``reward_scale``. Beside ``scripts/stiffness_intervention.py``,
which plays the same override, it tells a critic that misvalues stiffness from a
reward that pays for the stiffness the policy chose.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from vistiff._scaling import range_to_unit, unit_to_range
from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.primitives import MOTION_DIMS
from vistiff.rl.sac import HybridSAC, SACConfig


def critic_value(agent: HybridSAC, obs: torch.Tensor, k: int, params: torch.Tensor
                 ) -> float:
    """Mean min(Q1, Q2) of primitive ``k`` with ``params`` (N, P) at ``obs`` (N, d)."""
    with torch.no_grad():
        x = torch.cat((agent.policy.norm(obs), agent._eye[torch.full((len(obs),), k)],
                       params), dim=-1)
        return float(torch.min(agent.q1(x), agent.q2(x)).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder with checkpoint.pt")
    ap.add_argument("--stiffness", type=float, nargs="+", required=True, help="N/m")
    ap.add_argument("--primitive", default="push")
    ap.add_argument("--last", type=int, default=20_000, help="buffer transitions")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ckpt = torch.load(args.run / "checkpoint.pt", weights_only=False)
    settings, _ = load_policy(args.run)
    lib, names = (env := policy_env(settings)).library, env.names
    if not lib.variable:
        ap.error(f"{args.run} is a static-stiffness (maple) run: no stiffness to vary")
    state = ckpt["agent"]
    agent = HybridSAC(*state["dims"], SACConfig.from_dict(state["config"]))
    agent.load_state_dict(state)
    k = names.index(args.primitive)
    dims = slice(MOTION_DIMS[args.primitive], MOTION_DIMS[args.primitive] + 3)
    obs = ckpt["buffer"]["obs"][:ckpt["buffer"]["size"]][-args.last:]
    with torch.no_grad():
        logits, mean, _ = agent.policy(obs)
    calls = logits.argmax(-1) == k
    obs, own = obs[calls], torch.tanh(mean[calls, k])
    own_k = float(unit_to_range(own[:, dims].numpy(), lib.k_min, lib.k_max).mean())
    print(f"{int(calls.sum())} of {len(calls)} states where the policy calls "
          f"{args.primitive}; its own stiffness there: {own_k:.0f} N/m (mean of 3 axes)")
    print("| stiffness | mean min(Q1, Q2) |\n|---|---|")
    print(f"| as learnt | {critic_value(agent, obs, k, own):.2f} |")
    for stiffness in args.stiffness:
        params = own.clone()
        params[:, dims] = float(range_to_unit(stiffness, lib.k_min, lib.k_max))
        print(f"| {stiffness:g} N/m | {critic_value(agent, obs, k, params):.2f} |")


if __name__ == "__main__":
    main()
