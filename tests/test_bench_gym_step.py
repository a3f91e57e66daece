"""``bench/gym_step.py`` stays runnable and reports what its docstring says (no timings
are asserted: they depend on the machine)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import load_bench

bench = load_bench("gym_step")


def test_env_level_and_task_level_come_from_the_same_steps() -> None:
    r = bench.measure_env("lift", steps=3, warmup=1)
    assert r["ratio_to_task_step"] == pytest.approx(
        r["env_steps_per_s"] / r["task_step_steps_per_s"])
    assert 0.0 < r["ratio_to_task_step"] < 1.0 and r["overhead_ms"] > 0.0
    assert r["warm_overhead_ms"] > 0.0 and r["raw_mj_step_per_s"] > 0.0


def test_main_writes_tasks_and_vector_results(tmp_path: Path) -> None:
    out = tmp_path / "gym.json"
    assert bench.main(["--tasks", "push", "--steps", "2", "--repeats", "1", "--vector", "1",
                       "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert list(result["tasks"]) == ["push"]
    assert result["vector"]["n_envs"] == 1 and result["vector"]["speedup"] > 0.0
