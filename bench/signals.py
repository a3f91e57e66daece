"""Signal speed: streaming sEMG conditioning of 8 channels at 2 kHz, and one GMR query.

Targets (issue 5): streaming ≥ 50× faster than real time; a query of the
10-component model < 50 µs.

Usage::

    python bench/signals.py [--seconds 20] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vistiff.signals import EMGStream, synthetic_emg
from vistiff.skills import GMR


def streaming_speed(seconds: float, chunk: int = 20) -> float:
    """Real-time factor of EMGStream on 8 channels fed in ``chunk``-sample pieces (10 ms)."""
    fs = 2000.0
    rng = np.random.default_rng(0)
    env = np.abs(rng.normal(0.3, 0.1, size=(int(seconds * fs), 8)))
    raw = synthetic_emg(env, rng)
    stream = EMGStream(8, fs, 1.0, window=200, shift=20)
    start = time.perf_counter()
    for i in range(0, raw.shape[0], chunk):
        stream.process(raw[i:i + chunk])
    return seconds / (time.perf_counter() - start)


def gmr_query_us(n: int = 5000) -> float:
    """Median time of one GMR query of a 10-component 1-D → 1-D model, µs."""
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, 3000)
    g = GMR(10).fit(x, np.sin(2 * np.pi * x) + 0.05 * rng.normal(size=3000))
    q = np.array([[0.4]])
    times = np.empty(n)
    for i in range(n):
        start = time.perf_counter()
        g.predict(q)
        times[i] = time.perf_counter() - start
    return float(np.median(times) * 1e6)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    result = {"streaming_real_time_factor_8ch_2kHz": streaming_speed(args.seconds),
              "gmr_query_10_components_us": gmr_query_us()}
    for key, value in result.items():
        print(f"{key:>38}: {value:10.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
