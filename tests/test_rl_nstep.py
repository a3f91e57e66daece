"""n-step returns over primitive calls: the stored sums, horizons and bootstrap states
against a hand computation, the critic's γ^horizon, and a run that loses no call."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import TINY

torch = pytest.importorskip("torch")

from vistiff.rl.nstep import NStep  # noqa: E402
from vistiff.rl.replay import ReplayBuffer  # noqa: E402
from vistiff.rl.sac import HybridSAC, SACConfig  # noqa: E402
from vistiff.rl.train import TRAIN_COLUMNS, TrainConfig, load_checkpoint, train  # noqa: E402

NSTEP_TINY = {**TINY, "hidden": 16}


def _episode(nstep: NStep, rewards: list[float], terminal: bool) -> list[tuple]:
    """Feed calls i = 0, 1, ... (obs i, next obs i + 1) and end the episode."""
    out = []
    for i, r in enumerate(rewards):
        last = terminal and i == len(rewards) - 1
        out += nstep.add(np.array([i]), i, np.zeros(1), r, np.array([i + 1]), last)
    return out + nstep.flush()


def test_each_call_gets_the_discounted_sum_of_the_next_n_rewards() -> None:
    g, r = 0.9, [1.0, 2.0, 3.0, 4.0, 5.0]
    out = _episode(NStep(3, g), r, terminal=False)
    assert [t[1] for t in out] == [0, 1, 2, 3, 4]  # every call once, in order
    expect = [1 + g * 2 + g * g * 3, 2 + g * 3 + g * g * 4, 3 + g * 4 + g * g * 5,
              4 + g * 5, 5.0]
    np.testing.assert_allclose([t[3] for t in out], expect, rtol=1e-12)
    assert [t[6] for t in out] == [3, 3, 3, 2, 1]
    # Each bootstraps from the state after its last call; a time limit is no terminal.
    assert [int(t[4][0]) for t in out] == [3, 4, 5, 5, 5]
    assert not any(t[5] for t in out)


def test_a_terminal_call_ends_every_waiting_return_without_a_bootstrap() -> None:
    g = 0.5
    out = _episode(NStep(4, g), [1.0, 1.0, 10.0], terminal=True)
    np.testing.assert_allclose([t[3] for t in out], [1 + g + g * g * 10, 1 + g * 10, 10.0])
    assert [t[6] for t in out] == [3, 2, 1] and all(t[5] for t in out)


def test_one_step_passes_every_transition_through() -> None:
    out = _episode(NStep(1, 0.99), [1.5, -2.0], terminal=False)
    assert [(t[3], t[6], int(t[4][0])) for t in out] == [(1.5, 1, 1), (-2.0, 1, 2)]


@pytest.mark.parametrize("n", [0, -1, 1.5, True])
def test_a_bad_n_is_rejected_by_name(n) -> None:
    with pytest.raises(ValueError, match="n must be a positive int"):
        NStep(n, 0.99)


def test_the_target_bootstraps_with_gamma_to_the_horizon() -> None:
    """An update on horizon-2 transitions at γ = 0.9 is the update at γ = 0.81."""
    batch = {"obs": torch.randn(16, 5), "k": torch.randint(0, 3, (16,)),
             "params": torch.rand(16, 4) * 2 - 1, "reward": torch.randn(16),
             "next_obs": torch.randn(16, 5), "done": torch.zeros(16)}
    figures = []
    for gamma, horizon in ((0.9, 2.0), (0.81, None)):
        agent = HybridSAC(5, 3, 4, SACConfig(**NSTEP_TINY, gamma=gamma), seed=1)
        torch.manual_seed(0)  # the same sampled next actions in both
        extra = {} if horizon is None else {"horizon": torch.full((16,), horizon)}
        figures.append(agent.update({**batch, **extra}))
    assert figures[0]["q_mean"] == pytest.approx(figures[1]["q_mean"], rel=1e-5)
    assert figures[0]["q_loss"] == pytest.approx(figures[1]["q_loss"], rel=1e-5)


def test_a_buffer_state_from_before_horizons_loads_as_one_step() -> None:
    buf = ReplayBuffer(4, 1, 1)
    buf.add(np.zeros(1), 0, np.zeros(1), 1.0, np.ones(1), False, horizon=3)
    state = buf.state_dict()
    assert state["horizon"].tolist() == [3.0]
    old = {k: v for k, v in state.items() if k != "horizon"}
    again = ReplayBuffer(4, 1, 1)
    again.horizon[:] = 7.0
    again.load_state_dict(old)
    assert again.horizon[0] == 1.0


@pytest.mark.slow
def test_a_run_with_n_step_returns_stores_every_call_once(tmp_path) -> None:
    config = TrainConfig(task="lift", steps=400, seed=3, random_steps=400,
                         eval_every=10_000, eval_episodes=1, checkpoint_every=400,
                         sac=NSTEP_TINY, n_step=3, demo_episodes=2)
    train(tmp_path / "run", config, show_progress=False)
    state = load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    buf = state["buffer"]
    assert int(buf["size"]) == state["counters"]["calls"]  # none lost at episode ends
    h = buf["horizon"].numpy()
    assert set(np.unique(h)) <= {1.0, 2.0, 3.0} and (h == 3.0).any()
    # Every call of the demonstrations is kept, their last one (horizon 1) included.
    rows = state["rows"]["train"].numpy()
    demo_calls = rows[rows[:, TRAIN_COLUMNS.index("demo")] == 1.0][-1,
                                                                   TRAIN_COLUMNS.index("calls")]
    assert int(buf["kept"]) == int(demo_calls)
    assert h[int(buf["kept"]) - 1] == 1.0
