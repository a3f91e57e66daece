"""The actor's weight average (``SACConfig.actor_ema``): an exponential moving average
of the weights after each policy step, computed here independently; it acts
deterministically, leaves the learner's updates alone, survives checkpoints (resume stays
exact) and policy files, and bad rates are refused."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import TINY

torch = pytest.importorskip("torch")

from vistiff.errors import InvalidArgumentError  # noqa: E402
from vistiff.rl.policy_file import decode_policy, encode_policy  # noqa: E402
from vistiff.rl.replay import ReplayBuffer  # noqa: E402
from vistiff.rl.sac import HybridSAC, SACConfig  # noqa: E402
from vistiff.rl.train import TrainConfig  # noqa: E402

EMA_TINY = {**TINY, "lr": 1e-2}  # a faster learner: the average must visibly lag it


def _weights(net: torch.nn.Module) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in net.parameters()]


def _random_buffer(rng: np.random.Generator) -> ReplayBuffer:
    buf = ReplayBuffer(64, 3, 2)
    for _ in range(64):
        buf.add(rng.normal(size=3), int(rng.integers(2)), rng.uniform(-1, 1, 2),
                float(rng.normal()), rng.normal(size=3), bool(rng.integers(2)))
    return buf


def _trained(rate: float | None, updates: int, seed: int = 0) -> HybridSAC:
    rng = np.random.default_rng(seed)
    agent = HybridSAC(3, 2, 2, SACConfig(**EMA_TINY, actor_ema=rate), seed=seed)
    buf = _random_buffer(rng)
    agent.fit_obs_normalization(buf.obs)
    for _ in range(updates):
        agent.update(buf.sample(16, rng))
    return agent


def test_the_average_is_the_ema_of_the_actor_after_each_update() -> None:
    rate = 0.3
    rng = np.random.default_rng(1)
    agent = HybridSAC(3, 2, 2, SACConfig(**EMA_TINY, actor_ema=rate), seed=1)
    buf = _random_buffer(rng)
    expected = _weights(agent.policy)
    for _ in range(4):
        agent.update(buf.sample(16, rng))
        expected = [(1 - rate) * e + rate * w
                    for e, w in zip(expected, _weights(agent.policy), strict=True)]
    got = _weights(agent.policy_average)
    for e, g in zip(expected, got, strict=True):
        np.testing.assert_allclose(g, e, rtol=1e-5, atol=1e-6)
    assert any(not np.allclose(g, w) for g, w in zip(got, _weights(agent.policy),
                                                      strict=True))


def test_the_average_acts_deterministically_and_the_actor_explores() -> None:
    agent = _trained(0.05, 20)
    assert agent.acting_policy is agent.policy_average
    # The normalisation, fitted before the updates, is the average's too.
    np.testing.assert_array_equal(agent.policy_average.norm.shift, agent.policy.norm.shift)
    assert not np.allclose(agent.policy.norm.scale.numpy(), 1.0)
    obs = np.random.default_rng(2).normal(size=(8, 3))
    for o in obs:
        k, a = agent.act(o, deterministic=True)
        k_avg, a_avg = agent.policy_average.act(o, deterministic=True)
        assert k == k_avg
        np.testing.assert_array_equal(a, a_avg)
    differs = [not np.allclose(agent.act(o, True)[1], agent.policy.act(o, True)[1])
               for o in obs]
    assert any(differs)
    torch.manual_seed(5)
    explored = agent.act(obs[0])
    torch.manual_seed(5)
    current = agent.policy.act(obs[0])
    assert explored[0] == current[0]
    np.testing.assert_array_equal(explored[1], current[1])


def test_without_a_rate_the_actor_acts_and_checkpoints_are_unchanged() -> None:
    agent = _trained(None, 3)
    assert agent.policy_average is None and agent.acting_policy is agent.policy
    assert "policy_average" not in agent.state_dict()


def test_checkpoint_and_policy_file_keep_the_average() -> None:
    a = _trained(0.05, 10, seed=3)
    b = HybridSAC(3, 2, 2, SACConfig(**EMA_TINY, actor_ema=0.05), seed=4)
    b.load_state_dict(a.state_dict())
    for wa, wb in zip(_weights(a.policy_average), _weights(b.policy_average), strict=True):
        np.testing.assert_array_equal(wa, wb)
    data = encode_policy(a)
    decoded = decode_policy(data)
    obs = np.random.default_rng(6).normal(size=(5, 3))
    for o in obs:
        np.testing.assert_array_equal(decoded.act(o, True)[1], a.act(o, True)[1])


@pytest.mark.parametrize("rate", [0.0, -0.1, 1.5, float("nan"), float("inf"), True])
def test_bad_rates_are_refused_by_name(rate) -> None:
    with pytest.raises(InvalidArgumentError, match="actor_ema"):
        SACConfig(actor_ema=rate)


def _run_config(steps: int, rate: float | None) -> TrainConfig:
    return TrainConfig(task="lift", steps=steps, seed=3, random_steps=300, eval_every=10_000,
                       eval_episodes=1, checkpoint_every=300,
                       sac={**EMA_TINY, "lr": 1e-3, "actor_ema": rate})
