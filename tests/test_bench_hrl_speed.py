"""``bench/hrl_speed.py``'s profile of one update: the products it counts are the ones
the floor replays (no timings are asserted: they depend on the machine)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

pytest.importorskip("torch")

BENCH = Path(__file__).resolve().parents[1] / "bench" / "hrl_speed.py"


def _load_bench() -> ModuleType:
    """Import the bench script as a module (``bench/`` is no package)."""
    spec = importlib.util.spec_from_file_location("hrl_speed", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


bench = _load_bench()


@pytest.mark.slow  # two environments and 10 updates: 7 s
def test_the_profile_counts_the_products_the_floor_replays() -> None:
    import torch

    from vistiff.rl.recipes import load_recipe
    from vistiff.rl.sac import HybridSAC

    name = "wipe-oracle-bootstrapped"
    prof = bench.recipe_profile(name, updates=2)
    groups = (*bench.PROFILE_GROUPS, "other")
    assert sum(prof[g] for g in groups) == pytest.approx(1.0)
    assert all(0.0 < prof[g] < 1.0 for g in groups)
    # The floor's tape (a dispatch mode) and the profiler's operator counts are two
    # independent records of the same update's products.
    cfg = load_recipe(name).config("wipe")
    env = bench.make_env(**cfg.env_kwargs())
    dims = (env.observation_space.shape[0], len(env.names), env.max_params)
    batch = bench.synthetic_batch(*dims, cfg.sac.batch_size,
                                  cfg.labels_per_batch(cfg.sac.batch_size), cfg.n_step > 1)
    agent = HybridSAC(*dims, cfg.sac)
    agent.update(batch)
    tape = bench.matmul_tape(lambda: agent.update(batch))
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as p:
        agent.update(batch)
    counted = sum(e.count for e in p.key_averages()
                  if e.key in bench.PROFILE_GROUPS["matrix_products"])
    assert counted == len(tape) > 0
