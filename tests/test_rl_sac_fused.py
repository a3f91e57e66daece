"""The faster hybrid-SAC update computes what the unfused one (``sac_reference``) did: the
same losses, statistics and per-parameter gradients, to 1e-5, on a fixed batch."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import TINY

torch = pytest.importorskip("torch")

import sac_reference  # noqa: E402

from vistiff.rl.recipes import load_recipe  # noqa: E402
from vistiff.rl.sac import HybridSAC, SACConfig  # noqa: E402

#: Everything the update branches on, at once (with n-step horizons and oracle labels
#: in the batch).
EVERYTHING = {**TINY, "bc_weight": 5.0, "actor_ema": 0.05, "independent_heads": True,
              "critic_layer_norm": True, "normalize_obs": True, "max_alpha": 0.5,
              "entropy_warmup": 0}

CASES = {
    "default": (SACConfig(**TINY), (7, 4, 3), {}),
    "everything": (SACConfig(**EVERYTHING), (7, 4, 3), {"labels": 5, "horizon": True}),
    "unfiltered-cloning": (SACConfig(**{**EVERYTHING, "bc_filter": False,
                                        "independent_heads": False}), (7, 4, 3),
                           {"labels": 5, "horizon": True}),
}


def _batch(obs_dim: int, n: int, p: int, b: int, labels: int = 0,
           horizon: bool = False) -> dict[str, torch.Tensor]:
    """A fixed batch: a quarter demonstrations, some terminal, with ``labels`` oracle
    labels and n-step horizons 1–3 if asked."""
    g = torch.Generator().manual_seed(7)
    batch = {"obs": torch.randn(b, obs_dim, generator=g),
             "k": torch.randint(0, n, (b,), generator=g),
             "params": torch.rand(b, p, generator=g) * 2 - 1,
             "reward": torch.randn(b, generator=g),
             "next_obs": torch.randn(b, obs_dim, generator=g),
             "done": (torch.rand(b, generator=g) < 0.2).float(),
             "kept": torch.arange(b) < b // 4}
    if labels:
        batch.update({"label_obs": torch.randn(labels, obs_dim, generator=g),
                      "label_k": torch.randint(0, n, (labels,), generator=g),
                      "label_params": torch.rand(labels, p, generator=g) * 2 - 1})
    if horizon:
        batch["horizon"] = torch.randint(1, 4, (b,), generator=g).float()
    return batch


def _record_gradients(agent, critics: list[dict] | None = None) -> dict[str, list]:
    """Filled at each optimiser step with the gradients that step applies, in the
    optimiser's parameter order, and with the critics' weights after their step
    (``"critics"``); with ``critics``, the critics are set to those after their step."""
    record: dict[str, list] = {}
    for name in ("opt_q", "opt_policy", "opt_alpha"):
        opt = getattr(agent, name)

        def step(*args, _name=name, _opt=opt, _step=opt.step, **kwargs):
            record[_name] = [p.grad.clone() for g in _opt.param_groups for p in g["params"]]
            out = _step(*args, **kwargs)
            if _name == "opt_q":
                for q, state in zip((agent.q1, agent.q2), critics or (), strict=False):
                    q.load_state_dict(state)
                record["critics"] = [{k: v.clone() for k, v in q.state_dict().items()}
                                     for q in (agent.q1, agent.q2)]
            return out
        opt.step = step
    return record


def _pair(config: SACConfig, dims: tuple[int, int, int]):
    """The faster learner and the reference, built alike (the same initial weights), with
    the same observation normalisation."""
    fast = HybridSAC(*dims, config, seed=3)
    ref = sac_reference.HybridSAC(*dims, config, seed=3)
    np.testing.assert_array_equal(fast.parameters_vector(), ref.parameters_vector())
    if config.normalize_obs:
        obs = np.random.default_rng(0).normal(0.3, 2.0, (50, dims[0]))
        fast.fit_obs_normalization(obs)
        ref.fit_obs_normalization(obs)
    return fast, ref


def _one_update(agent, batch: dict, critics: list[dict] | None = None) -> tuple[dict, dict]:
    """One update from torch's seed 11 (the same sampling noise): its statistics and
    :func:`_record_gradients`'s record."""
    record = _record_gradients(agent, critics)
    torch.manual_seed(11)
    return agent.update(batch), record


def _assert_same_update(fast, ref, batch: dict) -> None:
    """One update of each from the same state gives the same statistics and gradients.

    The reference's actor and temperatures learn on the critics that the fast update's
    critic step reached: Adam divides by the root of a gradient's second moment, so a
    rounding difference (1e-7 of the largest) in a near-zero critic gradient can move
    that weight by up to the learning rate, and the actor's loss would compare critics
    that differ by that."""
    stats, grads = _one_update(fast, batch)
    ref_stats, ref_grads = _one_update(ref, batch, grads.pop("critics"))
    ref_grads.pop("critics")
    assert stats.keys() == ref_stats.keys()
    for key in stats:
        assert stats[key] == pytest.approx(ref_stats[key], rel=1e-5, abs=1e-5), key
    assert grads.keys() == ref_grads.keys() == {"opt_q", "opt_policy", "opt_alpha"}
    for name, got in grads.items():
        assert len(got) == len(ref_grads[name])
        for i, (g, r) in enumerate(zip(got, ref_grads[name], strict=True)):
            np.testing.assert_allclose(g.numpy(), r.numpy(), rtol=1e-5, atol=1e-5,
                                       err_msg=f"{name} parameter {i}")


@pytest.mark.parametrize("case", CASES)
def test_fast_update_matches_the_reference(case) -> None:
    config, dims, extra = CASES[case]
    torch.set_num_threads(1)
    fast, ref = _pair(config, dims)
    _assert_same_update(fast, ref, _batch(*dims, config.batch_size, **extra))


def test_matches_the_reference_at_a_shipped_recipe() -> None:
    """push's shipped recipe (oracle labels, behaviour cloning, weight-averaged actor) at
    full size, after a few updates so that the optimisers' moments are non-trivial."""
    torch.set_num_threads(1)
    recipe = load_recipe("push-oracle-bootstrapped-dagger")
    cfg = recipe.config(recipe.task)
    dims = (18, 6, 9)
    batch = _batch(*dims, cfg.sac.batch_size, cfg.labels_per_batch(cfg.sac.batch_size))
    fast, ref = _pair(cfg.sac, dims)
    for _ in range(3):
        _one_update(fast, batch)
    ref.load_state_dict(fast.state_dict())
    _assert_same_update(fast, ref, batch)


def test_a_reference_checkpoint_loads_and_keeps_adam_fused() -> None:
    """A learner state saved by the unfused implementation (the layout of existing
    checkpoints) restores exactly and keeps the fused optimiser."""
    config, dims, extra = CASES["everything"]
    fast, ref = _pair(config, dims)
    batch = _batch(*dims, config.batch_size, **extra)
    for _ in range(2):
        _one_update(ref, batch)
    fast.load_state_dict(ref.state_dict())
    np.testing.assert_array_equal(fast.parameters_vector(), ref.parameters_vector())
    assert all(g["fused"] for opt in (fast.opt_q, fast.opt_policy, fast.opt_alpha)
               for g in opt.param_groups)
    _assert_same_update(fast, ref, batch)
