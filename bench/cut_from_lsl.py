"""The cut experiment learned from demonstrations taught over a real LSL outlet.

Each demonstration: ``vistiff teach cut --device scripted --stiffness emg --emg lsl:…
--headless --seconds 8`` against a synthetic amplifier on localhost
(``tests/emg_outlet.py``: 2 kHz, two antagonist channels, mains hum and noise), whose
co-contraction follows a schedule (0.6 from 3.3 s to 6.3 s, the paper's 0.5–0.7 while
penetrating), not the bar; then ``vistiff experiment cut --demos demos.h5``.

Usage::

    python bench/cut_from_lsl.py --out /tmp/cut-lsl [--demos 3] [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from emg_outlet import calibration_for  # noqa: E402
from test_cut_recorded_demos import _teach  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from vistiff.cli import app  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--demos", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)
    calibration_for().save(args.out / "cal.json")
    for seed in range(args.demos):
        _teach(args.out, seed)
    result = CliRunner().invoke(app, ["experiment", "cut", "--demos", str(args.out / "demos.h5"),
                                      "--out", str(args.out / "exp"),
                                      *(["--quick"] if args.quick else [])])
    print(result.output)
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
