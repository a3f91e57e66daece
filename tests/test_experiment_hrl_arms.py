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
def test_every_task_trains_the_papers_baseline(task) -> None:
    paper = [a for a in arms(task, quick=True) if a.label == "maple-paper"]
    # robosuite's OSC default kp = 150 N/m, at which MAPLE's public code runs
    assert [(a.method, a.env_options) for a in paper] == [
        ("maple", {"static_stiffness": 150.0})]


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
               "maple-K400": {"success_rate": 0.5, "mean_force_N": 1.0},
               # the paper's baseline is reported beside the sweep's best, never chosen
               "maple-paper": {"success_rate": 1.0, "mean_force_N": 0.5}}
    pick_maple(entries, task_arms)
    assert set(entries) == {"impedance", "maple", "maple_sweep", "maple_paper"}
    assert entries["maple_paper"]["static_stiffness_N_per_m"] == 150.0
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
        assert plain.demo_episodes == 0 and plain.env_options.potential_shaping is None
        assert (plain.random_steps, plain.sac.lr, plain.steps) == (5_000, 3e-4, 1000)


def test_any_recipe_runs_the_grid_with_each_arms_method() -> None:
    pytest.importorskip("torch")
    from vistiff.experiments.hrl import _config

    for arm in arms("push", quick=False):
        config = _config("push", arm, 1, None, quick=False,
                         recipe="push-oracle-bootstrapped-dagger")
        assert config.method == arm.method and config.steps == 4_000_000
        assert config.max_wall_s == 5400.0 and config.oracle_labels == 0.25
        # MAPLE's demonstrations play its own stiffness, the impedance arm's the recipe's
        expected = 400.0 if arm.method == "impedance" else None
        assert config.demo_stiffness == expected
        assert config.env_options.static_stiffness == arm.env_options.get("static_stiffness")
    paper = _config("lift", arms("lift", quick=False)[0], 0, None, quick=False,
                    recipe="paper-maple")
    assert paper.method == "impedance" and paper.env_options.static_stiffness is None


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
