"""The ``hrl-policy`` kind of skill file: the actor of a trained HybridSAC.

Registered with :func:`vistiff.skills.files.register_kind` when :mod:`vistiff.rl` is
imported. The file holds the actor's tensors (``actor.<state-dict name>``, float32 as
trained), the learner's dims and :class:`~vistiff.rl.sac.SACConfig`: enough to act, not
to go on learning (the critics, temperatures and optimisers stay in the run's
checkpoint). PyTorch is imported only when a policy is saved or loaded, so every other
kind works without it.
"""

from __future__ import annotations

import sys
from dataclasses import asdict
from typing import Any

from vistiff.skills.files import SkillData, register_kind

KIND = "hrl-policy"
PREFIX = "actor."


def _is_policy(skill: Any) -> bool:
    # A HybridSAC exists only once its (torch) module is imported: no import needed here.
    sac = sys.modules.get("vistiff.rl.sac")
    return sac is not None and isinstance(skill, sac.HybridSAC)


def encode_policy(agent: Any) -> SkillData:
    """The actor (task policy and per-primitive parameter heads) of a ``HybridSAC``: the
    one that acts deterministically (:attr:`~vistiff.rl.sac.HybridSAC.acting_policy`)."""
    params = {"dims": [agent.obs_dim, agent.n, agent.p], "config": asdict(agent.config),
              "updates": int(agent.updates)}
    arrays = {PREFIX + name: t.detach().cpu().numpy().copy()
              for name, t in agent.acting_policy.state_dict().items()}
    meta = {"obs_dim": agent.obs_dim, "n_primitives": agent.n, "param_dim": agent.p,
            "params_scale": "each primitive parameter in [-1, 1] (tanh-squashed)"}
    return SkillData(KIND, params, arrays, meta)


def decode_policy(data: SkillData) -> Any:
    """A new ``HybridSAC`` whose actor is the saved one (fresh critics, untrained).

    Building it does not disturb torch's global random stream.

    Raises
    ------
    ImportError
        Without PyTorch; the message names the ``vistiff[rl]`` extra.
    """
    try:
        import torch

        from vistiff.rl.sac import HybridSAC, SACConfig
    except ImportError as exc:
        raise ImportError(f"{data.path} holds an HRL policy; loading it needs PyTorch: "
                          f"pip install 'vistiff[rl]' ({exc})") from exc
    dims = data.param("dims", (list,))
    if len(dims) != 3 or not all(isinstance(d, int) and not isinstance(d, bool) for d in dims):
        raise data.fail(f"dims must be [obs_dim, n_primitives, param_dim], got {dims!r}")
    config = SACConfig.from_dict(data.param("config", (dict,)))
    with torch.random.fork_rng(devices=[]):
        obs_dim, n, p = dims
        agent = HybridSAC(obs_dim, n, p, config)
    # Files from before the observation normalisation act with the identity.
    identity = agent.policy.norm.complete({}, "norm.")
    arrays = {**{PREFIX + k: v.numpy() for k, v in identity.items()}, **data.arrays}
    expected = agent.policy.state_dict()
    saved = {k[len(PREFIX):] for k in arrays if k.startswith(PREFIX)}
    if saved != set(expected) or len(saved) != len(arrays):
        raise data.fail(f"the actor's tensors do not match a HybridSAC of dims {dims}: "
                        f"missing {sorted(set(expected) - saved)}, unexpected "
                        f"{sorted(set(arrays) - {PREFIX + k for k in expected})}")
    state = {name: torch.from_numpy(data.array(PREFIX + name, tuple(t.shape),
                                               t.numpy().dtype.name))
             if PREFIX + name in data.arrays else t for name, t in expected.items()}
    agent.policy.load_state_dict(state)
    if agent.policy_average is not None:
        agent.policy_average.load_state_dict(state)
    agent.updates = data.param("updates", (int,))
    return agent


register_kind(KIND, _is_policy, encode_policy, decode_policy)
