"""Oracle labels of the learner's own states (``oracle_labels``, DAgger): every training
call is labelled with what the oracle does from its state, checked against the scene
the observation shows; cloning the labels moves the policy to them; the labels survive
resume exactly and come back from worker processes; bad shares are refused."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import TINY, check_lift_labels

torch = pytest.importorskip("torch")

from vistiff.errors import InvalidArgumentError  # noqa: E402
from vistiff.rl.labels import LabelBuffer  # noqa: E402
from vistiff.rl.replay import ReplayBuffer  # noqa: E402
from vistiff.rl.sac import HybridSAC, SACConfig  # noqa: E402
from vistiff.rl.train import TrainConfig, load_checkpoint, train  # noqa: E402

LABEL_TINY = {**TINY, "bc_weight": 1.0}


def _config(steps: int = 300, **kw) -> TrainConfig:
    base = dict(task="lift", steps=steps, seed=3, random_steps=150, eval_every=10_000,
                eval_episodes=1, checkpoint_every=300, demo_episodes=1,
                oracle_labels=0.25, sac=LABEL_TINY)
    return TrainConfig(**{**base, **kw})


@pytest.mark.slow
def test_worker_episodes_bring_their_labels(tmp_path) -> None:
    train(tmp_path / "run", _config(workers=1), show_progress=False)
    check_lift_labels(load_checkpoint(tmp_path / "run" / "checkpoint.pt"))


def _clone_updates(with_labels: bool) -> tuple[float, float]:
    """Probability of the labelled primitive 2 and the distance of its head's mean to the
    labelled params, after 150 updates on random transitions (no demonstrations)."""
    rng = np.random.default_rng(0)
    agent = HybridSAC(3, 3, 2, SACConfig(hidden=32, batch_size=32, lr=3e-3, bc_weight=5.0),
                      seed=0)
    buf, labels = ReplayBuffer(256, 3, 2), LabelBuffer(256, 3, 2)
    for _ in range(256):
        buf.add(rng.normal(size=3), int(rng.integers(3)), rng.uniform(-1, 1, 2),
                float(rng.normal()), rng.normal(size=3), False)
        labels.add(rng.normal(size=3), 2, np.array([0.5, -0.5]))
    for _ in range(150):
        batch = buf.sample(32, rng)
        if with_labels:
            batch.update(labels.sample(16, rng))
        agent.update(batch)
    with torch.no_grad():
        logits, mean, _ = agent.policy(torch.from_numpy(labels.obs))
    p2 = torch.softmax(logits, -1)[:, 2].mean().item()
    miss = (torch.tanh(mean[:, 2]) - torch.tensor([0.5, -0.5])).abs().mean().item()
    return p2, miss


def test_cloning_the_labels_moves_the_policy_to_them() -> None:
    p_labels, miss_labels = _clone_updates(True)
    p_plain, miss_plain = _clone_updates(False)
    assert p_labels > 0.9 and p_labels - p_plain > 0.3
    assert miss_labels < 0.1 < miss_plain


def test_label_buffer_round_trip_and_ring() -> None:
    buf = LabelBuffer(3, 2, 1)
    for i in range(5):
        buf.add(np.full(2, i), i, np.full(1, -i))
    assert len(buf) == 3
    np.testing.assert_array_equal(sorted(buf.k), [2, 3, 4])  # the oldest two overwritten
    other = LabelBuffer(3, 2, 1)
    other.load_state_dict(buf.state_dict())
    np.testing.assert_array_equal(other.obs, buf.obs)
    assert other.head == buf.head == 2
    with pytest.raises(InvalidArgumentError, match="label buffer"):
        LabelBuffer(2, 2, 1).load_state_dict(buf.state_dict())
    with pytest.raises(InvalidArgumentError, match="empty"):
        LabelBuffer(2, 2, 1).sample(4, np.random.default_rng())


@pytest.mark.parametrize("share", [-0.1, 1.0, 1.5, float("nan"), float("inf")])
def test_bad_shares_are_refused_by_name(share) -> None:
    with pytest.raises(InvalidArgumentError, match="oracle_labels"):
        _config(oracle_labels=share)


def test_labels_need_behaviour_cloning() -> None:
    with pytest.raises(InvalidArgumentError, match="oracle_labels=0.25 needs sac.bc_weight"):
        _config(sac={**LABEL_TINY, "bc_weight": 0.0})
