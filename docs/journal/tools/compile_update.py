"""Eager against ``torch.compile`` on one recipe's hybrid-SAC update (issue 37 item 7).

Two learners of the same seed and recipe settings, one with its critic and actor steps
compiled (inductor); thread CPU time of 30 updates each, three rounds, one thread, on the
bench's synthetic batch. Prints the compile time and ms per update of each.

    python docs/journal/tools/compile_update.py lift-oracle-bootstrapped
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from hrl_speed import recipe_batch  # noqa: E402

from vistiff.rl.sac import HybridSAC  # noqa: E402


def _ms_per_update(agent: HybridSAC, batch: dict, n: int = 30) -> float:
    t = time.thread_time()
    for _ in range(n):
        agent.update(batch)
    return (time.thread_time() - t) / n * 1e3


def main(name: str) -> None:
    torch.set_num_threads(1)
    cfg, dims, batch = recipe_batch(name)
    eager, compiled = HybridSAC(*dims, cfg.sac, seed=0), HybridSAC(*dims, cfg.sac, seed=0)
    eager.update(batch)
    compiled.update(batch)
    t0 = time.time()
    compiled._critic_step = torch.compile(compiled._critic_step)
    compiled._actor_step = torch.compile(compiled._actor_step)
    for _ in range(3):
        compiled.update(batch)
    print(f"compile s {time.time() - t0:.1f}")
    for _ in range(3):
        print(f"eager {_ms_per_update(eager, batch):.1f} ms, "
              f"compiled {_ms_per_update(compiled, batch):.1f} ms")


if __name__ == "__main__":
    main(sys.argv[1])
