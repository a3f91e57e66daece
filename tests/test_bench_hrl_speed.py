"""``bench/hrl_speed.py``'s profile of one update: the products it counts are the ones
the floor replays (no timings are asserted: they depend on the machine)."""

from __future__ import annotations

import pytest
from helpers import load_bench

pytest.importorskip("torch")

bench = load_bench("hrl_speed")


@pytest.mark.slow  # two environments and 10 updates: 7 s
def test_the_profile_counts_the_products_the_floor_replays() -> None:
    import torch

    from vistiff.rl.sac import HybridSAC

    name = "wipe-oracle-bootstrapped"
    prof = bench.recipe_profile(name, updates=2)
    groups = (*bench.PROFILE_GROUPS, "other")
    assert sum(prof[g] for g in groups) == pytest.approx(1.0)
    assert all(0.0 < prof[g] < 1.0 for g in groups)
    # The floor's tape (a dispatch mode) and the profiler's operator counts are two
    # independent records of the same update's products.
    cfg, dims, batch = bench.recipe_batch(name)
    agent = HybridSAC(*dims, cfg.sac)
    agent.update(batch)
    tape = bench.matmul_tape(lambda: agent.update(batch))
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as p:
        agent.update(batch)
    counted = sum(e.count for e in p.key_averages()
                  if e.key in bench.PROFILE_GROUPS["matrix_products"])
    assert counted == len(tape) > 0
