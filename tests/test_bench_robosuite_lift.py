"""``bench/robosuite_lift.py`` stays runnable: its command line and its vistiff side.

robosuite itself is optional: it lives in a venv of its own that the bench builds, so
the one test that runs it skips where that venv is absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import load_bench

bench = load_bench("robosuite_lift")


def test_arguments_default_to_both_physics_rates() -> None:
    args = bench.parse_args([])
    assert args.timesteps == [0.002, 0.001]
    assert args.steps == 500 and args.warmup == 50 and not args.vistiff_only
    assert args.venv == bench.DEFAULT_VENV and args.json is None


def test_arguments_parse_every_option(tmp_path: Path) -> None:
    args = bench.parse_args(["--vistiff-only", "--steps", "7", "--warmup", "2", "--seed", "3",
                             "--raw-steps", "11", "--timesteps", "0.002",
                             "--venv", str(tmp_path / "v"), "--json", str(tmp_path / "o.json")])
    assert args.vistiff_only and (args.steps, args.warmup, args.seed, args.raw_steps) == (
        7, 2, 3, 11)
    assert args.timesteps == [0.002]
    assert args.venv == tmp_path / "v" and args.json == tmp_path / "o.json"


def test_vistiff_side_reports_what_the_robosuite_side_does() -> None:
    r = bench.measure_vistiff(steps=3, warmup=1, raw_steps=10, seed=0, timestep=0.002)
    assert r["env"] == "vistiff/Lift-v0"
    assert r["physics_steps_per_env_step"] == 25 and r["controller_rate_hz"] == 500.0
    assert r["sim_s"] == pytest.approx(3 / 20) and r["env_steps"] == 3
    assert r["real_time_factor"] == pytest.approx(r["sim_s"] / r["wall_s"])
    assert r["physics_steps_per_s"] == pytest.approx(75 / r["wall_s"])
    assert r["raw_mj_steps"] == 10 and r["raw_mj_step_per_s"] > 0
    bench.print_table(r)


def test_vistiff_only_run_writes_json_without_a_venv(tmp_path: Path) -> None:
    venv, out = tmp_path / "no-venv", tmp_path / "lift.json"
    assert bench.main(["--vistiff-only", "--steps", "2", "--warmup", "1", "--raw-steps", "5",
                       "--timesteps", "0.002", "--venv", str(venv), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["robosuite"] is None and "real_time_factor_vs_robosuite" not in result
    assert [v["timestep_s"] for v in result["vistiff"]] == [0.002]
    assert not venv.exists()


def test_compare_divides_each_vistiff_rate_by_robosuites() -> None:
    vistiff = [{"timestep_s": 0.002, "real_time_factor": 50.0},
               {"timestep_s": 0.001, "real_time_factor": 30.0}]
    result = bench.compare({"real_time_factor": 10.0}, vistiff)
    assert result["real_time_factor_vs_robosuite"] == {"2 ms": 5.0, "1 ms": 3.0}


def test_table_prints_the_robosuite_side(capsys: pytest.CaptureFixture[str]) -> None:
    keys = ("timestep_s", "controller_rate_hz", "control_freq_hz", "physics_steps_per_env_step",
            "env_steps", "warmup_env_steps", "resets", "wall_s", "reset_wall_s", "sim_s",
            "real_time_factor", "env_steps_per_s", "physics_steps_per_s",
            "raw_mj_step_per_s", "raw_real_time_factor")
    row = dict.fromkeys(keys, 1.0) | {"robosuite_version": "1.5.2", "mujoco_version": "3.3.7",
                                      "env": "Lift", "robot": "Panda",
                                      "controller": "OSC_POSE", "impedance_mode": "variable_kp"}
    bench.print_table(row)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["robosuite", "1.5.2"]
    assert lines[-1].startswith("raw mj_step/s")


def test_robosuite_side_runs_where_its_venv_exists() -> None:
    py = bench.venv_python(bench.DEFAULT_VENV)
    if not bench.robosuite_importable(py):
        pytest.skip(f"robosuite 1.5.2 venv absent at {bench.DEFAULT_VENV} "
                    "(python bench/robosuite_lift.py builds it)")
    r = bench.measure(py, steps=3, warmup=1, raw_steps=10, seed=0)
    assert r["env"] == "Lift" and r["timestep_s"] == 0.002 and r["real_time_factor"] > 0
