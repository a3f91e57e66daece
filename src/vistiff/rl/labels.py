"""The oracle's actions on the learner's own states, for behaviour cloning (DAgger).

Demonstrations show the oracle's states only: a learner that leaves them (a push that
stops 6 cm short of push's target) meets states no demonstration shows, and on push it
then spent the episode on atomic calls (the push runs in docs/journal/hrl-passes.md).
DAgger (Ross, Gordon and Bagnell 2011) asks the expert what it would do in the states
the learner visits and trains on those labels. Here the primitive oracle
(:mod:`vistiff.rl.oracle`) labels every training call from the scene before the call,
the labels go to a :class:`LabelBuffer`, and the SAC's behaviour-cloning term
(``bc_weight``) clones a share of them in every update beside the demonstrations. The
learner still acts, explores and learns from its own critic; the label only adds a
cloning target.
"""

from __future__ import annotations

import numpy as np
import torch

from vistiff._checks import positive_int
from vistiff.errors import InvalidArgumentError

_FIELDS = ("obs", "k", "params")


class LabelBuffer:
    """A ring buffer of (observation, the oracle's primitive, its params).

    Parameters
    ----------
    capacity : int
        Labels kept (the oldest are overwritten).
    obs_dim, param_dim : int
        Observation size and params size P of the primitive environment.
    """

    def __init__(self, capacity: int, obs_dim: int, param_dim: int) -> None:
        self.capacity = capacity = positive_int("capacity", capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.k = np.zeros(capacity, np.int64)
        self.params = np.zeros((capacity, param_dim), np.float32)
        self.size = 0
        self.head = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, k: int, params: np.ndarray) -> None:
        """Store one label: observation (d,), primitive index, params (P,) in [−1, 1]."""
        i = self.head
        self.obs[i], self.k[i], self.params[i] = obs, k, params
        self.head = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """``n`` labels drawn uniformly, as ``label_obs`` (n, d), ``label_k`` (n,) int64
        and ``label_params`` (n, P), the keys :meth:`HybridSAC.update` clones."""
        if self.size == 0:
            raise InvalidArgumentError("cannot sample from an empty label buffer")
        idx = rng.integers(0, self.size, size=positive_int("n", n))
        return {f"label_{f}": torch.from_numpy(getattr(self, f)[idx]) for f in _FIELDS}

    def state_dict(self) -> dict:
        """The stored labels as tensors, plus the ring position."""
        n = self.size
        return {"size": n, "head": self.head,
                **{f: torch.from_numpy(getattr(self, f)[:n].copy()) for f in _FIELDS}}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output into a buffer of the same shape."""
        n = int(state["size"])
        if n > self.capacity or state["obs"].shape[1:] != self.obs.shape[1:] \
                or state["params"].shape[1:] != self.params.shape[1:]:
            raise InvalidArgumentError("label buffer state does not fit this buffer")
        for f in _FIELDS:
            getattr(self, f)[:n] = state[f].numpy()
        self.size, self.head = n, int(state["head"])
