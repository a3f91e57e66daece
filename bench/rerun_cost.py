"""What Rerun logging costs: the live ``--rerun`` on the 1 kHz loop, and ``vistiff data
view``'s recordings of recorded episodes.

* ``live``: the teleoperation loop (cut, the scripted teacher path, no pacing) runs
  ``--seconds`` of simulated time without logging and with :class:`vistiff.viz.live.
  LiveRerun` writing a file at 30 Hz, interleaved ``--repeats`` times in one sitting;
  reported are the loop rates (ticks/s of wall clock, medians) and their ratio;
* ``files``: every episode of each demo file given with ``--files`` written as its own
  recording (:func:`vistiff.viz.files.write_recording`): seconds and bytes per episode and
  in all.

Usage::

    python bench/rerun_cost.py [--seconds 5] [--repeats 3] [--files A.h5 B/ …] [--json out]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import vistiff
from vistiff.experiments.cut import cut_path
from vistiff.teach import TeleopLoop, VirtualTutor
from vistiff.teach.emg_live import emg_interface


def loop_rate(seconds: float, rrd: Path | None) -> float:
    """Ticks per wall-clock second of the teleoperation loop, with or without live logging."""
    from vistiff.viz.live import LiveRerun

    task = vistiff.make("cut", seed=0)
    tutor = VirtualTutor(cut_path(task), emg_interface(), np.random.default_rng(0))
    live = None if rrd is None else LiveRerun(task, rrd).attach()
    start = time.perf_counter()
    TeleopLoop(task, tutor, emg_interface()).run(seconds)
    wall = time.perf_counter() - start
    if live is not None:
        live.close()
    return seconds / task.timestep / wall


def live(seconds: float, repeats: int) -> dict:
    """Loop rates without and with ``--rerun``, interleaved, medians and their ratio."""
    loop_rate(0.2, None)  # compile and warm the caches first
    rates: dict[str, list[float]] = {"plain": [], "rerun": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            rates["plain"].append(loop_rate(seconds, None))
            rates["rerun"].append(loop_rate(seconds, Path(tmp) / f"{i}.rrd"))
    med = {k: statistics.median(v) for k, v in rates.items()}
    return {"seconds": seconds, "repeats": repeats, "ticks_per_s": rates,
            "median_ticks_per_s": med, "ratio": med["rerun"] / med["plain"]}


def files(paths: list[str]) -> dict:
    """Every episode of each file as its own recording: time and size."""
    from vistiff.viz.files import load_episodes, write_recording

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for p in paths:
            rows = []
            for i, ep in enumerate(load_episodes(p)):
                s = write_recording(ep, Path(tmp) / f"{i}.rrd", source=p)
                rows.append({"steps": s["steps"], "seconds": s["seconds"], "bytes": s["bytes"]})
            out[p] = {"episodes": len(rows), "total_s": sum(r["seconds"] for r in rows),
                      "total_bytes": sum(r["bytes"] for r in rows), "per_episode": rows}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--files", nargs="*", default=[])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    res = {"live": live(args.seconds, args.repeats), "files": files(args.files)}
    m = res["live"]["median_ticks_per_s"]
    print(f"teleoperation loop: {m['plain']:.0f} ticks/s plain, {m['rerun']:.0f} with --rerun "
          f"(ratio {res['live']['ratio']:.3f})")
    for p, f in res["files"].items():
        print(f"{p}: {f['episodes']} episodes, {f['total_bytes'] / 1e6:.2f} MB in "
              f"{f['total_s']:.2f} s")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
