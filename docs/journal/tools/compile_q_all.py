"""Eager against ``torch.compile`` on the critics' pass over every primitive alone
(``HybridSAC._q_all``, issue 37 item 7): the part of an update where the layer norms and
ReLUs over (B·K, hidden) activations sit, the most that fusing them could gain.

One step is what an update asks of it: both critics with the gradient to the parameters
(the actor's loss), then both target critics without gradient. Thread CPU time of 30
steps, three rounds, one thread, recipe ``lift-oracle-bootstrapped``'s sizes.

    python docs/journal/tools/compile_q_all.py
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from hrl_speed import recipe_batch  # noqa: E402

from vistiff.rl.sac import HybridSAC, _frozen  # noqa: E402


def main() -> None:
    torch.set_num_threads(1)
    cfg, dims, _ = recipe_batch("lift-oracle-bootstrapped")
    agent = HybridSAC(*dims, cfg.sac)
    b = cfg.sac.batch_size
    obs_n = torch.randn(b, dims[0])
    params = torch.rand(b, dims[1], dims[2], requires_grad=True)

    def step(q_all: Callable) -> torch.Tensor:
        with _frozen(agent.q1, agent.q2):
            q = torch.min(q_all(agent.q1, obs_n, params), q_all(agent.q2, obs_n, params))
            (grad,) = torch.autograd.grad(q.sum(), params)
        with torch.no_grad():
            q_all(agent.q1_target, obs_n, params.detach())
            q_all(agent.q2_target, obs_n, params.detach())
        return grad

    def ms(q_all: Callable, n: int = 30) -> float:
        t = time.thread_time()
        for _ in range(n):
            step(q_all)
        return (time.thread_time() - t) / n * 1e3

    t0 = time.time()
    compiled = torch.compile(agent._q_all, dynamic=False)
    diff = (step(agent._q_all) - step(compiled)).abs().max().item()
    print(f"compile s {time.time() - t0:.1f}, largest gradient difference {diff:.1e}")
    for _ in range(3):
        print(f"eager {ms(agent._q_all):.2f} ms, compiled {ms(compiled):.2f} ms")


if __name__ == "__main__":
    main()
