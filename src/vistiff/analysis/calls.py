"""A trained policy's primitive calls, episode by episode, beside the oracle's choice.

For each episode (fresh seeds, from :data:`vistiff.rl.evaluate.FRESH_SEED`) it gives
where the object starts (the task's ``object_state()``), then the first calls of the
deterministic policy, each with the primitive oracle's call in the same state (what the
privileged planner would do there) and the parameters of both in [−1, 1], then the
episode's success and how many calls of each primitive it made. The policy's calls are
the ones played; the oracle only looks. Reading the two side by side shows where a
learned policy departs from a plan that solves the task (a wrong primitive, or the right
one with parameters off).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from vistiff._checks import positive_int


def _call(env: Any, who: str, k: int, params: np.ndarray) -> str:
    n = env.library.param_dims[env.names[k]]
    return f"{who} {env.names[k]} {np.round(params[:n], 2)}"


def episode(env: Any, agent: Any, oracle: Any, seed: int, calls: int) -> tuple[bool, list[str]]:
    """Play one episode with the policy.

    Parameters
    ----------
    env : PrimitiveEnv
        The policy's environment (:func:`vistiff.backends.policy.policy_env`).
    agent : HybridSAC
        The policy (``agent.act(obs, deterministic=True)``).
    oracle : PrimitiveOracle
        Asked in every state, never played.
    seed : int
        The episode's seed.
    calls : int
        How many of its first calls to print (≥ 0).

    Returns
    -------
    success : bool
        At the episode's end.
    lines : list of str
        The task's ``object_state()`` at the start, the first ``calls`` calls of policy
        and oracle, then success and the calls per primitive.
    """
    positive_int("calls", calls, zero=True)
    obs, _ = env.reset(seed=seed)
    lines = [f"seed {seed}: object {np.round(env.task.object_state(), 3)}"]
    used: list[str] = []
    done = False
    while not done:
        k, p = agent.act(obs, deterministic=True)
        if len(used) < calls:
            ko, po = oracle(obs)
            lines.append(f"  call {len(used)}: {_call(env, 'policy', k, p)} | "
                         f"{_call(env, 'oracle', ko, po)}")
        used.append(env.names[k])
        obs, _, term, trunc, info = env.step((k, p))
        done = term or trunc
    lines.append(f"  success {info['success']}, calls {dict(Counter(used))}")
    return bool(env.task.success()), lines
