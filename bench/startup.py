"""Start-up cost of a fresh process: ``import vistiff``, then the first task (whose physics
loop numba compiles or loads from its disk cache), then its first step.

Every CLI command, training worker and experiment process pays it once. Each ``--src``
(a ``src`` folder, e.g. of a ``git worktree`` at another commit) is timed in turn, in
fresh interpreters, ``--repeats`` times after one warm-up that fills its numba cache;
the medians of the CPU time (which a loaded machine inflates less than wall-clock) are
reported, with each one's ratio to the first ``--src``.

Usage::

    python bench/startup.py [--src OLD/src --src src] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

_CHILD = """
import json, time
c0 = time.process_time(); w0 = time.perf_counter()
import vistiff
c1 = time.process_time(); w1 = time.perf_counter()
task = vistiff.make("empty", seed=0)
c2 = time.process_time(); w2 = time.perf_counter()
task.step(1)
c3 = time.process_time(); w3 = time.perf_counter()
print(json.dumps({"import_cpu_s": c1 - c0, "make_cpu_s": c2 - c1, "step_cpu_s": c3 - c2,
                  "total_cpu_s": c3 - c0, "total_wall_s": w3 - w0}))
"""


def measure(src: Path) -> dict[str, float]:
    """One fresh interpreter's phases, with ``src`` first on its path."""
    env = {**os.environ, "PYTHONPATH": str(src.resolve())}
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True,
                         text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--src", type=Path, action="append", default=None,
                        help="a src folder to time (repeat; default: this checkout's)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    srcs = args.src or [Path(__file__).resolve().parents[1] / "src"]
    for src in srcs:
        measure(src)  # fills its numba cache
    runs: dict[str, list[dict]] = {str(s): [] for s in srcs}
    for _ in range(args.repeats):
        for src in srcs:  # interleaved, so that the machine's load hits each alike
            runs[str(src)].append(measure(src))
    result = {s: {k: statistics.median(r[k] for r in rows) for k in rows[0]}
              for s, rows in runs.items()}
    base = result[str(srcs[0])]["total_cpu_s"]
    for s, r in result.items():
        r["total_cpu_ratio_to_first"] = r["total_cpu_s"] / base
        print(f"{s}: import {r['import_cpu_s']:.2f} s, first task {r['make_cpu_s']:.2f} s, "
              f"first step {r['step_cpu_s']:.3f} s; total {r['total_cpu_s']:.2f} s CPU "
              f"({r['total_cpu_ratio_to_first']:.2f}x the first), {r['total_wall_s']:.2f} s "
              "wall")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
