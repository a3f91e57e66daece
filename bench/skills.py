"""Skill speed: a 1 kHz tick of skill player + controller, and a periodic-DMP batch fit.

Targets (issue 4): a tick < 100 µs in Python (a real Panda leaves user code about
300 µs per 1 ms tick); a 6-channel, 50-kernel batch fit on 10 000 samples < 50 ms.

Usage::

    python bench/skills.py [--ticks 5000] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import vistiff
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer


def tick_cost(ticks: int) -> dict:
    """Median and 95th-percentile wall time of one player+controller+physics tick, µs."""
    period = 10.0
    t = np.arange(0.0, 2 * period, 0.001)
    y = np.column_stack([0.5 + 0.05 * np.sin(2 * np.pi * t / period),
                         0.05 * np.cos(2 * np.pi * t / period), 0.3 + 0.0 * t,
                         *(1000 + 500 * np.sin(2 * np.pi * t / period + k) for k in range(3))])
    player = PeriodicSkillPlayer(PeriodicDMP(6).fit(t, y, omega=2 * np.pi / period), TOOL_DOWN)
    task = vistiff.make("empty")
    player.reset()
    omega, dt = 2 * np.pi / period, task.timestep
    samples = np.empty(ticks)
    phys = np.empty(ticks)
    for i in range(ticks):
        start = time.perf_counter()
        task.controller.command(player.step(dt, omega))
        mid = time.perf_counter()
        task.step(1)
        end = time.perf_counter()
        samples[i], phys[i] = end - start, end - mid
    return {"tick_median_us": float(np.median(samples) * 1e6),
            "tick_p95_us": float(np.percentile(samples, 95) * 1e6),
            "of_which_physics_and_controller_us": float(np.median(phys) * 1e6)}


def fit_cost(repeats: int = 10) -> dict:
    """Batch fit of a 6-channel, 50-kernel periodic DMP on 10 000 samples, ms (best of)."""
    t = np.linspace(0.0, 10.0, 10_000)
    y = np.column_stack([np.sin(t * k) for k in range(1, 7)])
    best = np.inf
    for _ in range(repeats):
        dmp = PeriodicDMP(6, n_kernels=50)
        start = time.perf_counter()
        dmp.fit(t, y, omega=2 * np.pi / 10.0)
        best = min(best, time.perf_counter() - start)
    return {"fit_6ch_50k_10000_samples_ms": best * 1e3}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5000)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    result = {**tick_cost(args.ticks), **fit_cost()}
    for key, value in result.items():
        print(f"{key:>38}: {value:8.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
