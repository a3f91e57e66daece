"""`vistiff experiment cut --demos FILE`: the dual-stage model learned from demonstrations
taught over a real LSL outlet (live sEMG sets the stiffness), scored on the same trials."""

from __future__ import annotations

import json
import uuid

import pytest
from emg_outlet import Outlet, calibration_for, program
from typer.testing import CliRunner

pytest.importorskip("pylsl", reason="pylsl (the vistiff[emg] extra) is not installed")

from vistiff.cli import app  # noqa: E402
from vistiff.data import load_demos  # noqa: E402

# The person stiffens as the blade enters the bar (the teacher path reaches it ~3.5 s in)
# and relaxes once through (paper Fig. 5: 0.5-0.7 while penetrating, then back to rest).
CUTTING = [(3.3, 0.0, 0.0, 0), (0.5, 0.0, 0.6, 0), (2.5, 0.6, 0.6, 0), (0.3, 0.6, 0.05, 0),
           (3.0, 0.05, 0.05, 0)]


def _teach(tmp_path, seed: int) -> None:
    stream_type = f"EMG{uuid.uuid4().hex[:8]}"
    Outlet(program(CUTTING), stream_type, seed=seed)
    result = CliRunner().invoke(app, [
        "teach", "cut", "--device", "scripted", "--stiffness", "emg", "--emg",
        f"lsl:{stream_type}", "--calibration", str(tmp_path / "cal.json"), "--headless",
        "--seconds", "8", "--seed", str(seed), "--out", str(tmp_path / "demos.h5")])
    assert result.exit_code == 0, result.output


@pytest.mark.slow
def test_cut_learns_from_demonstrations_taught_over_lsl(tmp_path):
    calibration_for().save(tmp_path / "cal.json")
    for seed in (0, 1):
        _teach(tmp_path, seed)
    demos = load_demos(tmp_path / "demos.h5")
    assert [d.attrs["seed"] for d in demos] == [0, 1] and all(d.attrs["complete"] for d in demos)
    out = tmp_path / "exp"
    result = CliRunner().invoke(app, ["experiment", "cut", "--quick", "--demos",
                                      str(tmp_path / "demos.h5"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["teacher"] == "recorded (demos.h5)" and m["demonstrations"] == 2
    assert [o["seed"] for o in m["demo_outcomes"]] == [0, 1]
    # The learned stiffness rises in the cut as the muscles did (0.6 → ≈ 1600 N/m).
    assert m["learned_stiffness"]["max"] > 1000.0
    print({k: m["learned_stiffness"][k] for k in ("max", "final")},
          {name: s["success"]["mean"] if "success" in s else None
           for name, s in m["profiles"].items()})
    assert (out / "cut_emg.png").is_file() and (out / "report.md").is_file()
    assert (out / "demos.h5").is_file()


def test_demos_of_another_task_are_refused(tmp_path):
    import numpy as np

    from vistiff.data import write_demo
    from vistiff.experiments import cut

    n = 5
    fields = {"time": np.arange(n) * 0.01, "cmd_pos": np.zeros((n, 3)),
              "cmd_quat": np.tile([1.0, 0, 0, 0], (n, 1)), "cmd_stiffness": np.full((n, 6), 300.0),
              "tcp_pos": np.zeros((n, 3)), "tcp_quat": np.tile([1.0, 0, 0, 0], (n, 1)),
              "tcp_twist": np.zeros((n, 6)), "wrench": np.zeros((n, 6)), "gripper": np.zeros(n)}
    attrs = {"task": "lift", "seed": 0, "device": "x", "control_hz": 1000.0, "record_hz": 100.0}
    for _ in range(2):
        write_demo(tmp_path / "d.h5", attrs, fields)
    with pytest.raises(ValueError, match="demonstration of 'lift'"):
        cut.run(tmp_path / "out", quick=True, demos=tmp_path / "d.h5", show_progress=False)
    write_demo(tmp_path / "one.h5", {**attrs, "task": "cut"}, fields)
    with pytest.raises(ValueError, match="1 complete demonstration"):
        cut.run(tmp_path / "out", quick=True, demos=tmp_path / "one.h5", show_progress=False)
