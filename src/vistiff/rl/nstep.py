"""n-step returns over primitive calls (Sutton and Barto §7.1; Rainbow, D4PG).

A call's transition is stored once the next n − 1 calls of its episode are known: its
reward becomes the discounted sum of the n calls' rewards, its next observation the one
after the last of them, and its ``horizon`` n, so that the critic's target bootstraps
with γⁿ. At an episode's end the calls still waiting are stored with what is left of
it (a shorter horizon; the terminal flag of the episode's last call). As in Rainbow,
the calls in between are the behaviour policy's, uncorrected: the target is biased
towards the policy that collected the data, the price of carrying a late reward (a
success) back to the call that earned it n − 1 calls sooner.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from vistiff._checks import finite_scalar, positive_int

#: (obs (d,), k, params (P,), reward, next_obs (d,), terminated, horizon)
NStepTransition = tuple[np.ndarray, int, np.ndarray, float, np.ndarray, bool, int]


class NStep:
    """Turns one episode's call transitions into n-step ones.

    Parameters
    ----------
    n : int
        Calls per return, ≥ 1 (1 stores every transition as it comes, horizon 1).
    gamma : float
        Discount per call, in [0, 1].
    """

    def __init__(self, n: int, gamma: float) -> None:
        self.n = positive_int("n", n)
        self.gamma = finite_scalar("gamma", gamma, 0.0, 1.0)
        self._pending: deque[tuple] = deque()

    def add(self, obs: np.ndarray, k: int, params: np.ndarray, reward: float,
            next_obs: np.ndarray, terminated: bool) -> list[NStepTransition]:
        """Take the episode's next call; returns the n-step transitions now complete
        (one once n calls wait, all of them when ``terminated``)."""
        self._pending.append((obs, k, params, float(reward), next_obs, bool(terminated)))
        if terminated:
            return self.flush()
        if len(self._pending) == self.n:
            return [self._pop()]
        return []

    def flush(self) -> list[NStepTransition]:
        """End the episode: every waiting call, each with the rest of the episode."""
        out = []
        while self._pending:
            out.append(self._pop())
        return out

    def _pop(self) -> NStepTransition:
        obs, k, params = self._pending[0][:3]
        ret = sum(self.gamma ** i * t[3] for i, t in enumerate(self._pending))
        last = self._pending[-1]
        horizon = len(self._pending)
        self._pending.popleft()
        return obs, k, params, ret, last[4], last[5], horizon
