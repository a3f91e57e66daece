"""Simulation throughput of vistiff: raw ``mj_step`` vs. the controller in the loop.

In one run, for the ``empty`` scene, the contact-heavy ``wipe`` and ``cut`` and the
registered scene with the most geoms, measures
(a) raw ``mj_step`` steps/s on the task's model, (b) steps/s of ``task.step``
with the Cartesian impedance controller evaluated at every physics step, and
(c) their ratio; then the robosuite-comparable setting (2 ms physics step,
controller at 500 Hz, a new random Command at 20 Hz) and its real-time factor.

With ``--robosuite`` it also runs ``bench/robosuite_lift.py`` right after:
robosuite 1.5.2's ``Lift`` (in its own virtual environment) against vistiff's
``vistiff/Lift-v0``, both through env steps with random actions, so the two
real-time factors compare the same work on the same machine in the same minute.
The ``empty`` scene's rows here time ``task.step`` alone, below the Gymnasium
level: they are no comparison with robosuite.

Usage::

    python bench/sim_throughput.py [--steps 20000] [--robosuite] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from vistiff.experiments import throughput


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="physics steps per timed loop")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repetitions")
    parser.add_argument("--robosuite", action="store_true",
                        help="also measure robosuite Lift (creates its own venv)")
    parser.add_argument("--json", type=Path, default=None, help="write results to this file")
    args = parser.parse_args(argv)

    results: dict = {"vistiff": []}
    for name in throughput.bench_tasks():
        results["vistiff"].append(throughput.measure(name, args.steps, repeats=args.repeats))
    random_commands = throughput.measure("empty", args.steps, timestep=0.002, policy_hz=20.0,
                                         repeats=args.repeats)
    results["vistiff"].append(random_commands)
    for r in results["vistiff"]:
        policy = "held" if r["policy_hz"] is None else f"{r['policy_hz']:.0f} Hz policy"
        print(f"{r['task']:>8} dt={1000 * r['timestep_s']:.0f} ms {policy:>14}: "
              f"raw {r['raw_steps_per_s']:>9,.0f}/s  "
              f"controlled {r['controlled_steps_per_s']:>9,.0f}/s  ratio {r['ratio']:.2f}  "
              f"real-time x{r['controlled_real_time_factor']:.0f}")

    if args.robosuite:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "lift.json"
            script = Path(__file__).with_name("robosuite_lift.py")
            subprocess.run([sys.executable, str(script), "--json", str(out)], check=True)
            results["lift"] = json.loads(out.read_text())
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
