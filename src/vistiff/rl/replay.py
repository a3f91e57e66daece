"""Replay buffer of primitive transitions (numpy storage, torch batches)."""

from __future__ import annotations

import numpy as np
import torch

from vistiff._checks import positive_int
from vistiff.errors import InvalidArgumentError

_FIELDS = ("obs", "k", "params", "reward", "next_obs", "done")


class ReplayBuffer:
    """A ring buffer of (obs, primitive k, params, reward, next_obs, done).

    Parameters
    ----------
    capacity : int
    obs_dim, param_dim : int
    """

    def __init__(self, capacity: int, obs_dim: int, param_dim: int) -> None:
        self.capacity = capacity = positive_int("capacity", capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.k = np.zeros(capacity, np.int64)
        self.params = np.zeros((capacity, param_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.size = 0
        self.head = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, k: int, params: np.ndarray, reward: float,
            next_obs: np.ndarray, done: bool) -> None:
        """Store one transition (overwrites the oldest when full)."""
        i = self.head
        self.obs[i], self.k[i], self.params[i] = obs, k, params
        self.reward[i], self.next_obs[i], self.done[i] = reward, next_obs, float(done)
        self.head = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """A uniform batch as tensors (see :meth:`HybridSAC.update`)."""
        if self.size == 0:
            raise InvalidArgumentError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        return {f: torch.from_numpy(getattr(self, f)[idx]) for f in _FIELDS}

    def state_dict(self) -> dict:
        """The stored part as tensors, plus the ring position."""
        n = self.size
        return {"size": n, "head": self.head,
                **{f: torch.from_numpy(getattr(self, f)[:n].copy()) for f in _FIELDS}}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output into a buffer of the same shape."""
        n = int(state["size"])
        if n > self.capacity or state["obs"].shape[1:] != self.obs.shape[1:] \
                or state["params"].shape[1:] != self.params.shape[1:]:
            raise InvalidArgumentError("replay buffer state does not fit this buffer")
        for f in _FIELDS:
            getattr(self, f)[:n] = state[f].numpy()
        self.size, self.head = n, int(state["head"])
