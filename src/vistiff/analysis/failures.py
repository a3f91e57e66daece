"""What a trained policy's failed episodes did: their calls and the task's own measures.

Plays the deterministic policy of a run folder or an ``hrl-policy`` file on the fresh
seeds (from :data:`vistiff.rl.evaluate.FRESH_SEED`) and reports, for each episode that
fails at its end, the seed, the task's ``task_metrics()`` at the start and at the end
(push: the block's distance to its target, m) and the sequence of primitive calls (runs
of one primitive written as ``name×n``); then how many episodes succeeded and failed,
by number of calls.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from itertools import groupby
from typing import Any

from vistiff._checks import positive_int

#: A policy: observation → (primitive index, parameters in [−1, 1]).
Act = Callable[[Any], tuple[int, Any]]


def runs_of(sequence: Sequence[str]) -> str:
    """``['push', 'atomic', 'atomic']`` → ``'push atomic×2'``."""
    parts = [(name, len(list(group))) for name, group in groupby(sequence)]
    return " ".join(name if n == 1 else f"{name}×{n}" for name, n in parts)


def measures(task: Any) -> str:
    """The task's ``task_metrics()`` as ``"name value, ..."`` (3 decimals, SI units)."""
    return ", ".join(f"{k} {v:.3f}" for k, v in task.task_metrics().items())


def play(env: Any, act: Act, episodes: int, seed: int) -> list[dict]:
    """Play ``episodes`` episodes from ``seed`` on (``env`` a primitive environment).

    Returns
    -------
    list of dict
        Per episode: ``seed``, ``success`` (at its end), ``start`` and ``end`` (the
        task's measures, :func:`measures`) and ``sequence`` (the primitives called).
    """
    from vistiff.rl.evaluate import run_episode

    positive_int("episodes", episodes)
    positive_int("seed", seed, zero=True)
    out = []
    for s in range(seed, seed + episodes):
        env.reset(seed=s)
        start = measures(env.task)
        ep = run_episode(env, act, s)
        out.append({"seed": s, "success": ep["success"], "start": start,
                    "end": measures(env.task), "sequence": ep["sequence"]})
    return out


def report(episodes: Sequence[dict]) -> list[str]:
    """One line per failed episode of :func:`play`, then the tallies by outcome and
    number of calls."""
    lines = [f"seed {e['seed']}: start {e['start']}; end {e['end']}; "
             f"{len(e['sequence'])} calls: {runs_of(e['sequence'])}"
             for e in episodes if not e["success"]]
    tally = Counter(("succeeded" if e["success"] else "failed", len(e["sequence"]))
                    for e in episodes)
    for outcome in ("succeeded", "failed"):
        counts = sorted((n, c) for (o, n), c in tally.items() if o == outcome)
        lines.append(f"{outcome}: {sum(c for _, c in counts)} episodes; by calls "
                     + ", ".join(f"{n}: {c}" for n, c in counts))
    return lines
