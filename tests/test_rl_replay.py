"""Replay buffer: the kept (demonstration) transitions survive the ring and get their
share of every batch."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from vistiff.rl.replay import ReplayBuffer  # noqa: E402


def _fill(buf: ReplayBuffer, values: range) -> None:
    for v in values:
        buf.add(np.full(2, v), 0, np.zeros(1), float(v), np.full(2, v), False)


def test_the_ring_overwrites_the_oldest_transitions_but_not_the_kept_ones() -> None:
    buf = ReplayBuffer(5, 2, 1)
    _fill(buf, range(2))
    buf.keep()
    _fill(buf, range(10, 17))  # 7 more into 3 free slots: the ring turns over twice
    assert buf.kept == 2 and len(buf) == 5
    # Slots 0, 1 keep 0, 1; slots 2–4 hold the last three of 10..16, written in turn.
    assert sorted(buf.reward.tolist()) == [0.0, 1.0, 14.0, 15.0, 16.0]
    assert buf.reward[:2].tolist() == [0.0, 1.0]


def test_the_kept_share_of_a_batch_comes_from_the_kept_transitions() -> None:
    buf = ReplayBuffer(1000, 2, 1)
    _fill(buf, range(10))
    buf.keep()
    _fill(buf, range(100, 990))
    rng = np.random.default_rng(0)
    batch = buf.sample(200, rng, kept_fraction=0.25)["reward"].numpy()
    assert np.all(batch[:50] < 10)  # the kept share, all demonstrations
    # The rest is uniform over the whole buffer: demonstrations are 1 % of it.
    assert np.mean(batch[50:] < 10) < 0.05
    assert len(np.unique(batch[:50])) > 5
    # Without a kept share, one uniform draw (the same stream as before keep() existed).
    uniform = buf.sample(64, np.random.default_rng(1))["reward"].numpy()
    idx = np.random.default_rng(1).integers(0, len(buf), size=64)
    np.testing.assert_array_equal(uniform, buf.reward[idx])


def test_nothing_kept_means_no_kept_share_and_kept_count_round_trips() -> None:
    buf = ReplayBuffer(50, 2, 1)
    _fill(buf, range(20))
    a = buf.sample(16, np.random.default_rng(3), kept_fraction=0.5)["reward"].numpy()
    b = buf.sample(16, np.random.default_rng(3))["reward"].numpy()
    np.testing.assert_array_equal(a, b)
    buf.keep()
    other = ReplayBuffer(50, 2, 1)
    other.load_state_dict(buf.state_dict())
    assert other.kept == 20
    old = {k: v for k, v in buf.state_dict().items() if k != "kept"}
    other.load_state_dict(old)
    assert other.kept == 0


def test_bad_kept_requests_are_refused() -> None:
    buf = ReplayBuffer(3, 2, 1)
    _fill(buf, range(3))
    with pytest.raises(ValueError, match="full"):
        buf.keep()
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="kept_fraction"):
            buf.sample(4, np.random.default_rng(0), kept_fraction=bad)
