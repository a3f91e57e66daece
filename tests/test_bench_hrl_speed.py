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


@pytest.mark.slow  # one environment and 4 updates: 4 s
def test_the_operator_tape_holds_the_products_in_order_and_replays() -> None:
    from vistiff.rl.sac import HybridSAC

    cfg, dims, batch = bench.recipe_batch("wipe-oracle-bootstrapped")
    agent = HybridSAC(*dims, cfg.sac)
    agent.update(batch)
    products = bench.matmul_tape(lambda: agent.update(batch))
    ops = bench.op_tape(lambda: agent.update(batch))
    names = [f.overloadpacket.__name__ for f, _, _ in ops]
    assert not any(n.startswith("_record_function") for n in names)
    assert {"native_layer_norm", "threshold_backward", "_fused_adam_"} <= set(names)
    # The products, shapes and strides included, are a subsequence of all operators.
    rest = iter(op for op in ops if op[0].overloadpacket.__name__ in bench._MATMULS)
    assert all(op == next(rest) for op in products)
    assert next(rest, None) is None
    bench.replay(ops)()


def test_the_plain_sac_floor_is_its_networks_products_counted_by_hand() -> None:
    o, k, p, h, b = 11, 3, 4, 16, 32
    plain = bench.PlainSAC(o, k + p, h)
    batch = bench.synthetic_batch(o, k, p, b)
    plain.update(batch)
    tape = bench.matmul_tape(lambda: plain.update(batch))
    a = k + p
    critic = (o + a) * h + h * h + h  # multiply-adds per sample of one forward pass
    actor = o * h + h * h + 2 * a * h
    # Forward passes: the target's actor and 2 target critics, 2 critics, the actor and
    # 2 critics again. Backward: each product's weight gradient, and its input gradient
    # but where the input is data (the first layers on obs or the batch's actions).
    forward = 2 * actor + 6 * critic
    weights = 4 * critic + actor
    inputs = 2 * (h * h + h) + 2 * critic + (h * h + 2 * a * h)
    assert len(tape) == 9 + 6 + 10 + 9 + 12 + 5
    assert bench.tape_gflop(tape) == pytest.approx(
        2 * b * (forward + weights + inputs) / 1e9)
