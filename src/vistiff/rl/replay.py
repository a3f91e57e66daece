"""Replay buffer of primitive transitions (numpy storage, torch batches)."""

from __future__ import annotations

import numpy as np
import torch

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError

_FIELDS = ("obs", "k", "params", "reward", "next_obs", "done", "horizon")


class ReplayBuffer:
    """A ring buffer of (obs, primitive k, params, reward, next_obs, done, horizon).

    ``horizon`` is the number of calls the reward sums (1 unless the transitions are
    n-step ones, :mod:`vistiff.rl.nstep`), so that the target bootstraps with γ^horizon.

    The first :attr:`kept` transitions (set by :meth:`keep`; the demonstrations) are never
    overwritten, and :meth:`sample` can draw a fixed share of every batch from them.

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
        self.horizon = np.ones(capacity, np.float32)
        self.size = 0
        self.head = 0
        self.kept = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, k: int, params: np.ndarray, reward: float,
            next_obs: np.ndarray, done: bool, horizon: int = 1) -> None:
        """Store one transition (overwrites the oldest when full)."""
        i = self.head
        self.obs[i], self.k[i], self.params[i] = obs, k, params
        self.reward[i], self.next_obs[i], self.done[i] = reward, next_obs, float(done)
        self.horizon[i] = horizon
        self.head = i + 1 if i + 1 < self.capacity else self.kept
        self.size = min(self.size + 1, self.capacity)

    def keep(self) -> None:
        """Protect every transition stored so far from being overwritten."""
        if self.size == self.capacity:
            raise InvalidArgumentError("cannot keep the transitions of a full replay buffer")
        self.kept = self.size

    def sample(self, batch_size: int, rng: np.random.Generator,
               kept_fraction: float = 0.0) -> dict[str, torch.Tensor]:
        """A batch as tensors (see :meth:`HybridSAC.update`): round(``kept_fraction`` ·
        ``batch_size``) transitions drawn uniformly from the kept ones (none while there
        are none), the rest uniformly from the whole buffer; ``kept`` (B,) bool marks the
        kept transitions wherever they were drawn."""
        if self.size == 0:
            raise InvalidArgumentError("cannot sample from an empty replay buffer")
        kept_fraction = finite_scalar("kept_fraction", kept_fraction, 0.0, 1.0)
        n_kept = round(kept_fraction * batch_size) if self.kept else 0
        idx = rng.integers(0, self.size, size=batch_size - n_kept)
        if n_kept:
            idx = np.concatenate((rng.integers(0, self.kept, size=n_kept), idx))
        return {**{f: torch.from_numpy(getattr(self, f)[idx]) for f in _FIELDS},
                "kept": torch.from_numpy(idx < self.kept)}

    def state_dict(self) -> dict:
        """The stored part as tensors, plus the ring position and the kept count."""
        n = self.size
        return {"size": n, "head": self.head, "kept": self.kept,
                **{f: torch.from_numpy(getattr(self, f)[:n].copy()) for f in _FIELDS}}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output into a buffer of the same shape."""
        n = int(state["size"])
        if n > self.capacity or state["obs"].shape[1:] != self.obs.shape[1:] \
                or state["params"].shape[1:] != self.params.shape[1:]:
            raise InvalidArgumentError("replay buffer state does not fit this buffer")
        # States from before n-step returns hold one-call transitions only.
        self.horizon[:n] = 1.0
        for f in (f for f in _FIELDS if f in state):
            getattr(self, f)[:n] = state[f].numpy()
        self.size, self.head = n, int(state["head"])
        self.kept = int(state.get("kept", 0))  # states from before keep() kept none
