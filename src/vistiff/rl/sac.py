"""Hybrid (discrete + continuous) SAC of MAPLE, in PyTorch (``vistiff[rl]``).

- Task policy: categorical over the K primitives.
- Parameter policy: one tanh-Gaussian head (its own MLP) per primitive, each over the
  padded parameter vector of size P (primitives read their first dims).
- Twin Q-networks on [obs, one-hot(k), params] with Polyak-averaged targets.
- Two temperatures, α_s (discrete) and α_p (parameters), learned towards target
  entropies 0.5·log K and −P; for the first ``entropy_warmup`` updates the parameter
  target is 0 (MAPLE's high initial entropy).
- The policy loss, both temperature losses and the critic target take the exact
  expectation over the K primitives (weights π(k|s)); MAPLE samples k in the target,
  we sum it out, which only lowers the variance.

Cost of an update (``bench/hrl_speed.py``): the critics score all K primitives as one
(B·K)-row batch whose first layer is split by input (the observation's share computed
once per row, not once per primitive) and whose activations are written in place; the
actor's loss reaches the critics' inputs only (their weights are frozen for it, so no
weight gradient is computed and thrown away); the policy's labelled observations join
the batch's in one pass; Adam is fused and the Polyak averages are one foreach call.
The networks stay one module each, so checkpoints and policy files keep their layout.
Stacking equally shaped networks into batched products (``torch.baddbmm``) and
``torch.compile`` were measured and did not pay at these sizes.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from typing import NamedTuple

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from vistiff._checks import positive_int
from vistiff.errors import InvalidArgumentError
from vistiff.rl.config import SAC_PRESETS, SACConfig

__all__ = ["SAC_PRESETS", "HybridPolicy", "HybridSAC", "ObsNorm", "SACConfig"]

#: Bounds of the parameter heads' log standard deviation (log of the unit-free [−1, 1]
#: parameter scale).
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def _mlp(n_in: int, n_out: int, hidden: int, layer_norm: bool = False) -> nn.Sequential:
    def block(n: int) -> list[nn.Module]:
        return [nn.Linear(n, hidden), *([nn.LayerNorm(hidden)] if layer_norm else []),
                nn.ReLU()]
    return nn.Sequential(*block(n_in), *block(hidden), nn.Linear(hidden, n_out))


@contextmanager
def _frozen(*nets: nn.Module) -> Iterator[None]:
    """Within: the nets' parameters record no gradient (a loss that moves only their
    inputs), restored after."""
    params = [p for net in nets for p in net.parameters()]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


#: Smallest standard deviation :class:`ObsNorm` divides by (observation units: 1 cm for
#: positions), so that an entry constant in the random phase is not blown up later.
OBS_STD_FLOOR = 1e-2


class ObsNorm(nn.Module):
    """(obs − shift) · scale, with buffers that travel in the state dict (identity until
    :meth:`fit`)."""

    shift: torch.Tensor
    scale: torch.Tensor

    def __init__(self, obs_dim: int) -> None:
        super().__init__()
        self.register_buffer("shift", torch.zeros(obs_dim))
        self.register_buffer("scale", torch.ones(obs_dim))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.shift) * self.scale

    def fit(self, obs: torch.Tensor) -> None:
        """Standardise by the mean and standard deviation of ``obs`` (N, d)."""
        with torch.no_grad():
            self.shift.copy_(obs.mean(0))
            self.scale.copy_(1.0 / obs.std(0).clamp_min(OBS_STD_FLOOR))

    def complete(self, state: dict, prefix: str) -> dict:
        """``state`` with identity buffers where a state dict from before them lacks them."""
        identity = {prefix + "shift": torch.zeros_like(self.shift),
                    prefix + "scale": torch.ones_like(self.scale)}
        return {**identity, **state}


class HybridPolicy(nn.Module):
    """π(k|s) and one tanh-Gaussian π_k(a|s) per primitive, on normalised observations."""

    def __init__(self, obs_dim: int, n_discrete: int, param_dim: int, hidden: int) -> None:
        super().__init__()
        self.n, self.p = n_discrete, param_dim
        self.norm = ObsNorm(obs_dim)
        self.task = _mlp(obs_dim, n_discrete, hidden)
        self.heads = nn.ModuleList(_mlp(obs_dim, 2 * param_dim, hidden)
                                   for _ in range(n_discrete))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Logits (B, K), means (B, K, P) and log-stds (B, K, P) of the pre-tanh Gaussians."""
        return self.forward_normalized(self.norm(obs))

    def forward_normalized(self, obs_n: torch.Tensor
                           ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`forward` on observations already normalised (B, d)."""
        out = torch.stack([h(obs_n) for h in self.heads], dim=1)
        mean, log_std = out[..., :self.p], out[..., self.p:]
        return self.task(obs_n), mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> tuple[int, np.ndarray]:
        """A primitive index and its params (P,) in [−1, 1] for one observation: the argmax
        primitive and its mean params, or a sample (from torch's global random stream)."""
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(1, -1)
        n_in = self.task[0].in_features
        if o.shape[1] != n_in or not torch.isfinite(o).all():
            raise InvalidArgumentError(
                f"obs must be finite with {n_in} entries, got shape {tuple(o.shape)}")
        logits, mean, log_std = self(o)
        if deterministic:
            k = int(logits.argmax(-1))
            return k, torch.tanh(mean[0, k]).numpy().astype(np.float64)
        k = int(torch.distributions.Categorical(logits=logits).sample())
        u = mean[0, k] + log_std[0, k].exp() * torch.randn(self.p)
        return k, torch.tanh(u).numpy().astype(np.float64)

    def sample_all(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """For every primitive: reparameterised params (B, K, P), their log-probs (B, K),
        and log π(k|s) (B, K)."""
        return self.sample_from(*self(obs))

    @staticmethod
    def sample_from(logits: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`sample_all` from the outputs of :meth:`forward` (logits (B, K), means and
        log-stds (B, K, P)), for a caller that needs those outputs too."""
        u = mean + log_std.exp() * torch.randn_like(mean)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std
                - 0.5 * math.log(2 * math.pi)).sum(-1)
        # log(1 − tanh(u)²) in a stable form
        logp = logp - (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)
        return a, logp, F.log_softmax(logits, dim=-1)


def _polyak(net: nn.Module, average: nn.Module, rate: float) -> None:
    """θ̄ ← θ̄ + rate·(θ − θ̄) for every parameter of ``average`` from ``net``."""
    with torch.no_grad():
        ours: list[torch.Tensor] = list(average.parameters())
        theirs: list[torch.Tensor] = list(net.parameters())
        if hasattr(torch, "_foreach_lerp_"):  # one call for all; private, so guarded
            torch._foreach_lerp_(ours, theirs, rate)
        else:
            for pa, p in zip(ours, theirs, strict=True):
                pa.lerp_(p, rate)


def _adam(params: list[torch.Tensor], lr: float) -> torch.optim.Adam:
    """Adam with its fused kernel: one pass over all tensors instead of a Python loop
    of a dozen small operations per tensor."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def _load_optimizer(opt: torch.optim.Adam, state: dict) -> None:
    """Load ``state`` into ``opt``, keeping it fused (a state saved by an unfused Adam
    would switch it back)."""
    opt.load_state_dict(state)
    for group in opt.param_groups:
        group.update(fused=True, foreach=None)


class _ActorStep(NamedTuple):
    """What the actor step leaves for the temperature step and the stats: its loss, π(k|s)
    (B, K) with its log, the heads' log-probs (B, K) and the heads' weights (B, K)."""

    loss: torch.Tensor
    pi: torch.Tensor
    logpi: torch.Tensor
    logp: torch.Tensor
    w_heads: torch.Tensor


class HybridSAC:
    """The learner.

    Parameters
    ----------
    obs_dim : int
    n_discrete : int
        Number of primitives K.
    param_dim : int
        Padded parameter size P.
    config : SACConfig, optional
    seed : int
        Seeds network initialisation and the learner's own random stream.
    clone_mask : ndarray of bool, shape (n_discrete, param_dim), optional
        The parameters of each primitive that behaviour cloning (``bc_weight``) copies
        from the demonstrations; default all of them.
    """

    def __init__(self, obs_dim: int, n_discrete: int, param_dim: int,
                 config: SACConfig | None = None, seed: int = 0,
                 clone_mask: np.ndarray | None = None) -> None:
        self.config = c = config or SACConfig()
        self.obs_dim = positive_int("obs_dim", obs_dim)
        self.n = positive_int("n_discrete", n_discrete)
        self.p = positive_int("param_dim", param_dim)
        self._clone = torch.ones(self.n, self.p)
        if clone_mask is not None:
            mask = np.asarray(clone_mask)
            if mask.shape != (self.n, self.p) or mask.dtype != np.bool_:
                raise InvalidArgumentError(
                    f"clone_mask must be a bool array of shape ({self.n}, {self.p}), got "
                    f"{mask.dtype} {mask.shape}")
            self._clone = torch.from_numpy(mask.astype(np.float32))
        torch.manual_seed(seed)
        self.policy = HybridPolicy(self.obs_dim, self.n, self.p, c.hidden)
        self.policy_average = None if c.actor_ema is None else copy.deepcopy(self.policy)
        self.q1, self.q2, self.q1_target, self.q2_target = (
            _mlp(self.obs_dim + self.n + self.p, 1, c.hidden, c.critic_layer_norm)
            for _ in range(4))
        self.q1_target.load_state_dict(self.q1.state_dict())
        self.q2_target.load_state_dict(self.q2.state_dict())
        for p in (*self.q1_target.parameters(), *self.q2_target.parameters()):
            p.requires_grad_(False)
        self.log_alpha_s = torch.zeros(1, requires_grad=True)
        self.log_alpha_p = torch.zeros(1, requires_grad=True)
        self.opt_policy = _adam(list(self.policy.parameters()), c.lr)
        self.opt_q = _adam([*self.q1.parameters(), *self.q2.parameters()], c.lr)
        self.opt_alpha = _adam([self.log_alpha_s, self.log_alpha_p], c.lr)
        self.target_entropy_s = c.discrete_entropy_factor * math.log(self.n)
        self.target_entropy_p = -float(self.p)
        self.updates = 0
        self._eye = torch.eye(self.n)

    # ------------------------------------------------------------ acting
    def act(self, obs: np.ndarray, deterministic: bool = False) -> tuple[int, np.ndarray]:
        """A primitive index and its params (P,) in [−1, 1] for one observation (obs_dim,);
        deterministic, with :attr:`acting_policy`."""
        return (self.acting_policy if deterministic else self.policy).act(obs, deterministic)

    @property
    def acting_policy(self) -> HybridPolicy:
        """The actor that acts deterministically: the weight average of ``actor_ema``
        when it is set, else the current actor."""
        return self.policy if self.policy_average is None else self.policy_average

    def _average_actor(self) -> None:
        """The actor's weight average one step on; the frozen normalisation is copied."""
        average, rate = self.policy_average, self.config.actor_ema
        assert average is not None and rate is not None  # called only with actor_ema set
        _polyak(self.policy, average, rate)
        with torch.no_grad():
            for b, ba in zip(self.policy.buffers(), average.buffers(), strict=True):
                ba.copy_(b)

    # ------------------------------------------------------------ learning
    def fit_obs_normalization(self, obs: np.ndarray) -> None:
        """Standardise observations, for the actor and the critics alike, by the mean and
        standard deviation of ``obs`` (N, obs_dim) (see ``SACConfig.normalize_obs``)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim or obs.shape[0] < 2 \
                or not np.all(np.isfinite(obs)):
            raise InvalidArgumentError(f"obs must be finite, of shape (N ≥ 2, {self.obs_dim}), "
                                       f"got shape {obs.shape}")
        self.policy.norm.fit(torch.from_numpy(obs))

    def _q_all(self, q: nn.Sequential, obs_n: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Q for every primitive: normalised obs (B, d), params (B, K, P) → (B, K). The
        first layer is split by input: the observation's share is computed once per row,
        the one-hot's is a weight column, and only the params' is a product per
        primitive; the (B, K, H) activations are written in place, not copied."""
        d, n = obs_n.shape[1], self.n
        first, *rest = q
        assert isinstance(first, nn.Linear)
        w = first.weight
        h = torch.matmul(a, w[:, d + n:].t())
        # Contiguous: broadcast from the weight's transposed view, this add took 3–9×
        # as long (the profile of one update, and alone).
        h.add_(F.linear(obs_n, w[:, :d], first.bias).unsqueeze(1)).add_(
            w[:, d:d + n].t().contiguous())
        for layer in rest:
            # In place: neither a layer norm's nor a linear layer's gradient needs its output.
            h = F.relu_(h) if isinstance(layer, nn.ReLU) else layer(h)
        return h.squeeze(-1)

    def _clone_sum(self, logits: torch.Tensor, mean: torch.Tensor, k: torch.Tensor,
                   params: torch.Tensor) -> torch.Tensor:
        """Summed over the rows: the cross-entropy of primitive ``k`` (n,) under
        ``logits`` (n, K) plus the squared distance of its head's mean params (tanh of
        ``mean`` (n, K, P)) to ``params`` (n, P), over the cloned entries."""
        chosen = torch.tanh(mean[torch.arange(k.shape[0]), k])
        return (F.cross_entropy(logits, k, reduction="sum")
                + (self._clone[k] * (chosen - params) ** 2).sum())

    def _bc_loss(self, batch: dict[str, torch.Tensor], x: torch.Tensor, pi: torch.Tensor,
                 q_new: torch.Tensor, logits: torch.Tensor, mean: torch.Tensor,
                 labels: tuple[torch.Tensor, torch.Tensor] | None = None
                 ) -> torch.Tensor:
        """Behaviour cloning of the batch's demonstration transitions (Q-filtered unless
        ``bc_filter`` is off) and of its oracle labels (``label_obs``, ``label_k``,
        ``label_params``; :mod:`vistiff.rl.labels`; never filtered, as in DAgger):
        summed over them, divided by the batch size and multiplied by the batch's mean
        |Q| (so that ``bc_weight`` is free of the reward's scale, as in TD3+BC).
        ``logits`` (B, K) and ``mean`` (B, K, P) are the policy's outputs on the whole
        batch, from the pass the SAC loss made, ``labels`` its logits and means on the
        labels' observations when that pass made them too (else a pass here makes them)."""
        with torch.no_grad():
            v_pi = (pi * q_new).sum(-1)
            q_scale = v_pi.abs().mean()
        bc = torch.zeros(())
        if "kept" in batch:
            use = batch["kept"]
            if self.config.bc_filter:
                with torch.no_grad():
                    use = use & (torch.min(self.q1(x), self.q2(x)).squeeze(-1) > v_pi)
            if use.any():
                bc = bc + self._clone_sum(logits[use], mean[use], batch["k"][use],
                                          batch["params"][use])
        if "label_obs" in batch:
            label_logits, label_mean = labels or self.policy(batch["label_obs"])[:2]
            bc = bc + self._clone_sum(label_logits, label_mean, batch["label_k"],
                                      batch["label_params"])
        return q_scale * bc / x.shape[0]

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step on a batch: the critics, then the actor, then the
        temperatures, then the target networks.

        Parameters
        ----------
        batch : dict of Tensor
            obs (B, d), k (B,) int64, params (B, P), reward (B,), next_obs (B, d), done
            (B,) float; optionally kept (B,) bool (the demonstration transitions, for
            ``bc_weight``), oracle labels ``label_obs`` (L, d), ``label_k`` (L,) and
            ``label_params`` (L, P) (also for ``bc_weight``) and horizon (B,) float
            (calls the reward sums, n-step returns: the target bootstraps with
            γ^horizon; 1 when absent).

        Returns
        -------
        dict
            The losses, temperatures, the entropies of the task policy and (expected
            over primitives) of the parameter heads (nats; the latter differential, so
            it may be negative), and the mean critic target (in reward units ×
            ``reward_scale``).
        """
        alpha_s, alpha_p = self.log_alpha_s.exp().detach(), self.log_alpha_p.exp().detach()
        q_loss, y, x = self._critic_step(batch, alpha_s, alpha_p)
        actor = self._actor_step(batch, x, alpha_s, alpha_p)
        self._temperature_step(actor)
        _polyak(self.q1, self.q1_target, self.config.tau)
        _polyak(self.q2, self.q2_target, self.config.tau)
        self.updates += 1
        w = actor.pi.detach()
        return {"q_loss": q_loss.item(), "policy_loss": actor.loss.item(),
                "alpha_s": float(alpha_s), "alpha_p": float(alpha_p),
                "entropy_s": float(-(w * actor.logpi.detach()).sum(-1).mean()),
                "entropy_p": float(-(w * actor.logp.detach()).sum(-1).mean()),
                "q_mean": float(y.mean())}

    def _critic_step(self, batch: dict[str, torch.Tensor], alpha_s: torch.Tensor,
                     alpha_p: torch.Tensor
                     ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One Adam step of both critics towards the soft target, the expectation over
        the next state's primitives taken exactly; returns the loss, the targets (B,)
        and the critics' input on the batch's actions (B, d + K + P)."""
        c, norm = self.config, self.policy.norm
        with torch.no_grad():
            next_n = norm(batch["next_obs"])
            a2, logp2, logpi2 = self.policy.sample_from(*self.policy.forward_normalized(next_n))
            q_next = torch.min(self._q_all(self.q1_target, next_n, a2),
                               self._q_all(self.q2_target, next_n, a2))
            v_next = (logpi2.exp() * (q_next - alpha_p * logp2 - alpha_s * logpi2)).sum(-1)
            discount = c.gamma ** batch["horizon"] if "horizon" in batch else c.gamma
            y = c.reward_scale * batch["reward"] + (1.0 - batch["done"]) * discount * v_next
        x = torch.cat((norm(batch["obs"]), self._eye[batch["k"]], batch["params"]), dim=-1)
        q_loss = F.mse_loss(self.q1(x).squeeze(-1), y) + F.mse_loss(self.q2(x).squeeze(-1), y)
        self.opt_q.zero_grad()
        q_loss.backward()
        self.opt_q.step()
        return q_loss, y, x

    def _actor_step(self, batch: dict[str, torch.Tensor], x: torch.Tensor,
                    alpha_s: torch.Tensor, alpha_p: torch.Tensor) -> _ActorStep:
        """One Adam step of the actor (task policy and parameter heads, plus behaviour
        cloning with ``bc_weight``), then of its weight average; ``x`` is the critics'
        input on the batch's actions."""
        c, b = self.config, x.shape[0]
        obs_n = x[:, :self.obs_dim]
        clone = c.bc_weight > 0 and ("kept" in batch or "label_obs" in batch)
        labelled = clone and "label_obs" in batch
        if labelled:  # the labels' observations join the batch's in one pass
            obs_n = torch.cat((obs_n, self.policy.norm(batch["label_obs"])))
        logits, mean, log_std = self.policy.forward_normalized(obs_n)
        a, logp, logpi = self.policy.sample_from(logits[:b], mean[:b], log_std[:b])
        with _frozen(self.q1, self.q2):  # the actor's loss moves the actions, not them
            q_new = torch.min(self._q_all(self.q1, obs_n[:b], a),
                              self._q_all(self.q2, obs_n[:b], a))
        pi = logpi.exp()
        head_cost = alpha_p * logp - q_new
        if c.independent_heads:
            # Every head improves on its own critic, however rarely its primitive is chosen.
            w_heads = torch.full_like(pi, 1.0 / self.n)
            pi_loss = ((pi * (alpha_s * logpi + head_cost.detach())).sum(-1).mean()
                       + head_cost.mean())
        else:
            w_heads = pi.detach()
            pi_loss = (pi * (alpha_s * logpi + head_cost)).sum(-1).mean()
        if clone:
            labels = (logits[b:], mean[b:]) if labelled else None
            pi_loss = pi_loss + c.bc_weight * self._bc_loss(
                batch, x, pi, q_new, logits[:b], mean[:b], labels)
        self.opt_policy.zero_grad()
        pi_loss.backward()
        self.opt_policy.step()
        if self.policy_average is not None:
            self._average_actor()
        return _ActorStep(pi_loss, pi, logpi, logp, w_heads)

    def _temperature_step(self, actor: _ActorStep) -> None:
        """One Adam step of both temperatures towards their target entropies (the
        parameter target 0 during ``entropy_warmup``), then the ``max_alpha`` bound."""
        c = self.config
        target_p = 0.0 if self.updates < c.entropy_warmup else self.target_entropy_p
        w = actor.pi.detach()
        alpha_loss = (-self.log_alpha_s * (w * (actor.logpi.detach() + self.target_entropy_s))
                      .sum(-1).mean()
                      - self.log_alpha_p * (actor.w_heads * (actor.logp.detach() + target_p))
                      .sum(-1).mean())
        self.opt_alpha.zero_grad()
        alpha_loss.backward()
        self.opt_alpha.step()
        if c.max_alpha is not None:
            with torch.no_grad():
                for log_alpha in (self.log_alpha_s, self.log_alpha_p):
                    log_alpha.clamp_(max=math.log(c.max_alpha))

    # ------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """Everything to continue learning exactly: tensors and plain numbers only."""
        return {
            "config": asdict(self.config),
            "dims": [self.obs_dim, self.n, self.p],
            "updates": self.updates,
            "policy": self.policy.state_dict(), "q1": self.q1.state_dict(),
            "q2": self.q2.state_dict(), "q1_target": self.q1_target.state_dict(),
            "q2_target": self.q2_target.state_dict(),
            "log_alpha": torch.cat((self.log_alpha_s.detach(), self.log_alpha_p.detach())),
            "opt_policy": self.opt_policy.state_dict(), "opt_q": self.opt_q.state_dict(),
            "opt_alpha": self.opt_alpha.state_dict(),
            **({} if self.policy_average is None
               else {"policy_average": self.policy_average.state_dict()}),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output; dimensions must match."""
        if list(state.get("dims", [])) != [self.obs_dim, self.n, self.p]:
            raise InvalidArgumentError(
                f"checkpoint dims {state.get('dims')} do not match this learner's "
                f"{[self.obs_dim, self.n, self.p]}")
        self.policy.load_state_dict(self.policy.norm.complete(state["policy"], "norm."))
        for name in ("q1", "q2", "q1_target", "q2_target"):
            getattr(self, name).load_state_dict(state[name])
        with torch.no_grad():
            self.log_alpha_s.copy_(state["log_alpha"][:1])
            self.log_alpha_p.copy_(state["log_alpha"][1:])
        _load_optimizer(self.opt_policy, state["opt_policy"])
        _load_optimizer(self.opt_q, state["opt_q"])
        _load_optimizer(self.opt_alpha, state["opt_alpha"])
        self.updates = int(state["updates"])
        if self.policy_average is not None:
            self.policy_average.load_state_dict(
                self.policy.norm.complete(state["policy_average"], "norm."))

    def parameters_vector(self) -> np.ndarray:
        """All learnable parameters flattened (for comparing runs)."""
        parts = [p.detach().reshape(-1) for net in (self.policy, self.q1, self.q2)
                 for p in net.parameters()]
        parts += [self.log_alpha_s.detach(), self.log_alpha_p.detach()]
        return torch.cat(parts).numpy().astype(np.float64)
