"""vistiff.analysis without a policy: the run-log reader, run tables, learning curves,
the failed-episode report, and `vistiff runs` (help pages, errors, the scripts left)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff.analysis import curves, run_table
from vistiff.analysis import runs as r
from vistiff.analysis.failures import report, runs_of
from vistiff.cli import app
from vistiff.errors import InvalidArgumentError

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
# The header `vistiff train` writes (vistiff.rl.train.EVAL_COLUMNS; checked against it in
# test_the_reader_reads_what_training_writes).
EVAL_HEADER = ("atomic_steps", "wall_s", "updates", "success_rate", "mean_return",
               "mean_stiffness", "peak_force", "mean_force", "controller_energy")
TRAIN_HEADER = ("episode", "atomic_steps", "wall_s", "success", "demo")


def _write_csv(path: Path, header: tuple[str, ...], rows: list[list[float]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _run(root: Path, name: str, evals: list[tuple[float, float, float]],
         train: list[tuple[float, float, float, float]] = (), ev: dict | None = None) -> Path:
    """A run folder by hand: eval.csv rows (steps, wall s, success), train.csv rows
    (steps, wall s, success, demo), metrics.json, and its -eval50.json when ``ev``."""
    run = root / name
    run.mkdir()
    _write_csv(run / "eval.csv", EVAL_HEADER,
               [[st, wall, 1.0, s, 0.0, 100.0, 5.0, 1.0, 10.0] for st, wall, s in evals])
    _write_csv(run / "train.csv", TRAIN_HEADER,
               [[i, *row] for i, row in enumerate(train)])
    (run / "metrics.json").write_text(json.dumps({"atomic_steps": int(evals[-1][0]),
                                                  "wall_s": evals[-1][1]}))
    if ev is not None:
        (root / f"{name}-eval50.json").write_text(json.dumps(ev))
    return run


def _ev(success: float, any_step: float, mean_f: float, peak_f: float, obj_f: float,
        energy: float) -> dict:
    return {"success_rate": success, "success_rate_any_step": any_step, "mean_force": mean_f,
            "peak_force": peak_f, "peak_object_force": obj_f, "controller_energy": energy}


def test_the_reader_returns_every_column_by_its_header(tmp_path):
    run = _run(tmp_path, "r", [(1000, 10.5, 0.2), (2000, 21.0, float("nan"))])
    log = r.read_eval_csv(run)
    assert list(log) == list(EVAL_HEADER)
    np.testing.assert_array_equal(log["atomic_steps"], [1000.0, 2000.0])
    np.testing.assert_array_equal(log["wall_s"], [10.5, 21.0])
    assert log["success_rate"][0] == 0.2 and np.isnan(log["success_rate"][1])


def test_the_reader_reads_what_training_writes():
    train = pytest.importorskip("vistiff.rl.train", reason="vistiff.rl.train needs PyTorch")
    assert train.EVAL_COLUMNS == EVAL_HEADER
    assert set(TRAIN_HEADER) <= set(train.TRAIN_COLUMNS)


def test_demonstrations_are_left_out_on_request(tmp_path):
    rows = [(100.0 * i, float(i), float(i % 2), 1.0 if i < 3 else 0.0) for i in range(8)]
    run = _run(tmp_path, "r", [(1, 1, 0)], train=rows)
    assert len(r.read_train_csv(run)["success"]) == 8
    learnt = r.read_train_csv(run, demos=False)
    np.testing.assert_array_equal(learnt["atomic_steps"], [300, 400, 500, 600, 700])
    np.testing.assert_array_equal(learnt["episode"], [3, 4, 5, 6, 7])


def test_bad_logs_are_refused_naming_the_file(tmp_path):
    with pytest.raises(InvalidArgumentError, match="no log .*missing.*eval.csv"):
        r.read_eval_csv(tmp_path / "missing")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InvalidArgumentError, match="empty.csv is empty"):
        r.read_log(tmp_path / "empty.csv")
    _write_csv(tmp_path / "eval.csv", ("atomic_steps", "wall_s"), [[1, 2]])
    with pytest.raises(InvalidArgumentError, match="no column 'success_rate'; it has: "
                                                   "atomic_steps, wall_s"):
        r.read_eval_csv(tmp_path)


def test_first_evaluation_at_90_percent(tmp_path):
    run = _run(tmp_path, "r", [(1000, 10, 0.5), (2000, 22, 0.9), (3000, 31, 1.0)])
    assert r.first_at_least(run) == (2000.0, 22.0)
    assert r.first_at_least(run, 0.95) == (3000.0, 31.0)
    assert r.first_at_least(_run(tmp_path, "never", [(1000, 10, 0.89)])) is None


def test_groups_are_parsed_and_bad_ones_named():
    assert r.parse_group("imp=a,b/c") == ("imp", [Path("a"), Path("b/c")])
    assert r.collect_groups([Path("x")], ["g=y"]) == [("runs", [Path("x")]), ("g", [Path("y")])]
    for bad in ("imp", "=a", "imp="):
        with pytest.raises(InvalidArgumentError, match=f"--group must be LABEL=RUN.*{bad!r}"):
            r.parse_group(bad)
    with pytest.raises(InvalidArgumentError, match="at least one RUN"):
        r.collect_groups([], [])


def test_the_group_row_is_over_evaluated_runs_only(tmp_path):
    a0 = _run(tmp_path, "a0", [(1000, 10, 0.2), (2000, 20, 0.95)], ev=_ev(0.96, 0.98, 1.2, 40,
                                                                         20, 300))
    a1 = _run(tmp_path, "a1", [(1000, 12, 0.5), (3500, 40, 0.9)], ev=_ev(0.90, 0.94, 1.5, 45,
                                                                         22, 310))
    a2 = _run(tmp_path, "a2", [(1000, 12, 0.95)])  # reached 90 %, but not evaluated
    b0 = _run(tmp_path, "b0", [(1000, 9, 0.1)], ev=_ev(0.5, 0.6, 2.0, 50, 30, 200))
    text = run_table.render([("imp", [a0, a1, a2]), ("maple", [b0])])
    runs_part, groups_part = text.split("\n\n")
    runs_lines = runs_part.splitlines()[2:]
    assert runs_lines[0] == "| a0 | 2,000 steps, 20 s | 2,000 steps, 20 s | 96 % / 98 % | " \
                            "1.20 N | 20 N | 300 J |"
    assert runs_lines[2] == "| a2 | 1,000 steps, 12 s | 1,000 steps, 12 s | (not evaluated) " \
                            "|  |  |  |"
    imp = groups_part.splitlines()[2].strip("| ").split(" | ")
    s = np.array([96.0, 90.0])
    assert imp[:5] == ["imp", "2", f"{s.mean():.0f} ± {s.std(ddof=1):.0f} %", "96, 90", "96 %"]
    assert imp[5:8] == [f"{np.mean([1.2, 1.5]):.1f} / {np.mean([40, 45]):.0f}", "21", "305"]
    assert imp[8] == f"{np.mean([2000, 3500]):,.0f}, {np.mean([20, 40]):.0f} (2 of 2)"
    assert groups_part.splitlines()[3] == "| maple | 1 | 50 ± 0 % | 50 | 60 % | 2.0 / 50 | 30 " \
                                          "| 200 | never (0 of 1) |"


def test_a_group_without_evaluations_has_an_empty_row(tmp_path):
    row = run_table.group_row("g", [None, None], [None, (1.0, 2.0)])
    assert row == ["g", "0"] + [""] * (len(run_table.GROUP_COLUMNS) - 2)


def test_the_band_interpolates_each_run_up_to_the_shortest(tmp_path):
    a = _run(tmp_path, "a", [(0, 0, 0.0), (1000, 10, 0.5), (2000, 20, 1.0)])
    b = _run(tmp_path, "b", [(0, 0, 0.2), (1500, 30, 0.8)])
    band = curves.band([a, b])
    grid = np.linspace(0, 1500, curves.GRID)
    ya = 100 * np.interp(grid, [0, 1000, 2000], [0.0, 0.5, 1.0])
    yb = 100 * np.interp(grid, [0, 1500], [0.2, 0.8])
    np.testing.assert_allclose(band.x, grid)
    np.testing.assert_allclose(band.mean, (ya + yb) / 2)
    np.testing.assert_allclose(band.low, np.minimum(ya, yb))
    np.testing.assert_allclose(band.high, np.maximum(ya, yb))
    assert band.runs == 2 and curves.band([a, b], "wall_s").x[-1] == 20.0
    with pytest.raises(InvalidArgumentError, match="x_name must be one of"):
        curves.band([a], "updates")


def test_training_success_is_a_running_mean_without_demonstrations(tmp_path):
    success = [1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0]
    rows = [(10.0 * i, float(i), s, 1.0 if i < 2 else 0.0) for i, s in enumerate(success)]
    run = _run(tmp_path, "r", [(1, 1, 0)], train=rows)
    x, k = curves.training_success(run, window=3)
    learnt = success[2:]
    np.testing.assert_array_equal(x, [40.0, 50.0, 60.0])
    np.testing.assert_allclose(k, [100 * np.mean(learnt[i:i + 3]) for i in range(3)])
    assert curves.training_success(run, window=6)[0].size == 0


def test_the_curves_figure_is_written(tmp_path):
    pytest.importorskip("matplotlib")
    rows = [(100.0 * i, float(i), float(i % 2), 0.0) for i in range(40)]
    runs = [_run(tmp_path, f"r{i}", [(0, 0, 0.1), (4000, 40, 0.6 + 0.1 * i)], train=rows)
            for i in range(2)]
    out = curves.plot([("g", runs)], tmp_path / "c.png", title="t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_failure_report_lists_failures_then_tallies():
    episodes = [{"seed": 5, "success": True, "start": "d 0.2", "end": "d 0.0",
                 "sequence": ["push", "push"]},
                {"seed": 6, "success": False, "start": "d 0.3", "end": "d 0.1",
                 "sequence": ["reach", "push", "push", "push"]},
                {"seed": 7, "success": True, "start": "d 0.1", "end": "d 0.0",
                 "sequence": ["push"]}]
    assert report(episodes) == [
        "seed 6: start d 0.3; end d 0.1; 4 calls: reach push×3",
        "succeeded: 2 episodes; by calls 1: 1, 2: 1",
        "failed: 1 episodes; by calls 4: 1"]
    assert runs_of(["atomic", "atomic", "push", "atomic"]) == "atomic×2 push atomic"


SUBCOMMANDS = ("table", "curves", "success-table", "failures", "calls", "ship", "findings")


@pytest.mark.parametrize("command", [(), *((c,) for c in SUBCOMMANDS)])
def test_every_runs_command_has_a_help_page_at_80_columns(command):
    result = runner.invoke(app, ["runs", *command, "--help"], env={"COLUMNS": "80"},
                           prog_name="vistiff")
    assert result.exit_code == 0, result.output
    assert "Usage: vistiff runs" in result.output
    assert max(len(line) for line in result.output.splitlines()) <= 80


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "scripts").glob("*.py")))
def test_every_script_left_has_a_help_page(script):
    result = subprocess.run([sys.executable, str(ROOT / "scripts" / script), "--help"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "usage:" in result.stdout


def test_the_table_command_prints_the_table_and_names_a_bad_run(tmp_path):
    run = _run(tmp_path, "a", [(1000, 10, 0.95)], ev=_ev(1.0, 1.0, 1.0, 2.0, 3.0, 4.0))
    result = runner.invoke(app, ["runs", "table", "--group", f"g={run}"])
    assert result.exit_code == 0, result.output
    assert result.output == run_table.render([("g", [run])]) + "\n"
    result = runner.invoke(app, ["runs", "table", str(tmp_path / "nope")])
    assert result.exit_code == 2 and "no log" in result.output and "nope" in result.output
    result = runner.invoke(app, ["runs", "curves", str(tmp_path / "c.png"), "--group", "g"])
    assert result.exit_code == 2 and "--group must be LABEL=RUN" in result.output


@pytest.mark.parametrize("command", ["failures", "calls", "ship"])
def test_policy_commands_without_torch_say_what_to_install(command, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ImportError
    args = ["runs", command, str(tmp_path)] + (["--command", "x"] if command == "ship" else [])
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    assert "needs PyTorch" in result.output and "pip install 'vistiff[rl]'" in result.output
