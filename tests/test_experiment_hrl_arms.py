"""The hrl experiment's arms: MAPLE's sweep spans the task's stiffness range, its entry is
the best of the sweep, and the ablations train on door and wipe only; its report's spread
over seeds."""

from __future__ import annotations

import statistics

import pytest

from vistiff.experiments._hrl_arms import arms, maple_stiffnesses, pick_maple
from vistiff.rl.pamdp import make_env
from vistiff.tasks.registry import task_class


@pytest.mark.parametrize("task", ["lift", "door", "push", "wipe"])
def test_the_maple_sweep_spans_the_range_and_ends_at_its_top(task) -> None:
    lo, hi = task_class(task).stiffness_range
    ks = maple_stiffnesses(task, quick=False)
    assert len(ks) >= 3 and ks == sorted(ks) and ks[-1] == hi and ks[0] > lo
    assert ks[0] < lo + 0.25 * (hi - lo)  # reaches into the compliant end
    labels = [a.label for a in arms(task, quick=False)]
    ablated = {"impedance-uncoupled", "impedance-nonadaptive"} <= set(labels)
    assert ablated == (task in ("door", "wipe"))


def test_each_arm_builds_its_environment() -> None:
    for arm in arms("door", quick=False):
        env = make_env("door", method=arm.method, adaptive=arm.adaptive, **arm.env_options)
        lib = env.library
        assert lib.variable == (arm.method == "impedance")
        if arm.method == "maple":
            assert lib.static_k == arm.env_options["static_stiffness"]
        assert lib.coupled == (arm.label != "impedance-uncoupled")
        assert lib.adaptive == (arm.label == "impedance" or arm.label == "impedance-uncoupled")


def test_maple_is_the_best_of_its_sweep_ties_to_the_lower_force() -> None:
    task_arms = arms("lift", quick=False)
    entries = {"impedance": {"success_rate": 0.2, "mean_force_N": 1.0},
               "maple-K50": {"success_rate": 0.9, "mean_force_N": 3.0},
               "maple-K200": {"success_rate": 0.9, "mean_force_N": 2.0},
               "maple-K400": {"success_rate": 0.5, "mean_force_N": 1.0}}
    pick_maple(entries, task_arms)
    assert set(entries) == {"impedance", "maple", "maple_sweep"}
    assert entries["maple"]["run_label"] == "maple-K200"
    assert entries["maple"]["static_stiffness_N_per_m"] == 200.0
    assert [e["static_stiffness_N_per_m"] for e in entries["maple_sweep"]] == [50.0, 200.0, 400.0]


def test_the_vistiff_recipe_keeps_each_arms_own_settings() -> None:
    pytest.importorskip("torch")
    from vistiff.experiments.hrl import _config

    for arm in arms("door", quick=False):
        config = _config("door", arm, 0, 1000, quick=False, recipe="vistiff")
        env = make_env(**config.env_kwargs())
        assert env.terminate_on_success and env.potential_shaping == 50.0
        assert env.aff_penalty == 3.0 and config.demo_episodes == 20
        assert env.library.coupled == (arm.label != "impedance-uncoupled")
        if arm.method == "maple":
            assert env.library.static_k == arm.env_options["static_stiffness"]
        plain = _config("door", arm, 0, 1000, quick=False)
        assert plain.demo_episodes == 0 and "potential_shaping" not in plain.env_options


def test_the_report_spreads_success_by_the_sample_sd_over_seeds() -> None:
    pytest.importorskip("torch")  # the hrl experiment's module trains with it
    from vistiff.experiments.hrl import _row

    per_seed = [0.64, 1.0, 1.0]
    r = {"success_rate": sum(per_seed) / 3, "success_rate_per_seed": per_seed,
         "mean_force_N": 1.0, "peak_force_N": 2.0, "peak_object_force_N": 3.0,
         "controller_energy_J": 4.0, "mean_stiffness_N_per_m": 5.0,
         "sequences": {"mean_calls": 6.0}, "atomic_steps_per_run": 7.0,
         "wall_s_per_run": 8.0}
    sd = 100 * statistics.stdev(per_seed)  # 20.8, where the population sd is 17.0
    assert f"| 88 ± {sd:.0f} % |" in _row("door", "impedance", r)
    r["success_rate_per_seed"] = [0.5]
    assert "| 50 ± 0 % |" in _row("door", "impedance", {**r, "success_rate": 0.5})
