"""The command line: version, demo output, bench JSON, viewer without display."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures
from typer.testing import CliRunner

import vistiff
from vistiff.cli import app

runner = CliRunner()


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert vistiff.__version__ in result.output


def test_help_explains_the_commands() -> None:
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for word in ("demo", "view", "bench", "tasks"):
        assert word in result.output


@pytest.mark.slow
def test_demo_writes_figure_metrics_and_report(tmp_path) -> None:
    out = tmp_path / "demo"
    with capture_figures() as figures:
        result = runner.invoke(app, ["demo", "--out", str(out), "--quick"])
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    ident = metrics["stiffness_identification"]
    assert ident["translational"]["max_relative_error"] < 0.05
    assert ident["rotational"]["max_relative_error"] < 0.05
    assert set(metrics["task_suite"]) == set(vistiff.tasks.names()) - {"empty"}
    assert all(r["success_rate"] == 1.0 for r in metrics["task_suite"].values())
    for ax in figures["stiffness_id.png"].axes:  # every measured point within 5 % of K
        marks = [ln for ln in ax.lines if ln.get_marker() in ("o", "s", "^")]
        assert len(marks) == 3
        for ln in marks:
            np.testing.assert_allclose(ln.get_ydata(), ln.get_xdata(), rtol=0.05)
    success, force = figures["suite.png"].axes
    names = [t.get_text() for t in success.get_xticklabels()]
    suite = metrics["task_suite"]
    assert sorted(names) == sorted(suite)
    np.testing.assert_allclose([p.get_height() for p in success.patches],
                               [100 * suite[n]["success_rate"] for n in names])
    np.testing.assert_allclose([p.get_height() for p in force.patches[:len(names)]],
                               [suite[n]["peak_force_N"] for n in names])
    report = (out / "report.md").read_text()
    assert "Stiffness identification" in report and "Task suite" in report


def test_bench_sim_json() -> None:
    result = runner.invoke(app, ["bench", "sim", "--json", "--steps", "500", "--repeats", "1"])
    assert result.exit_code == 0, result.output
    runs = json.loads(result.output)
    assert {r["timestep_s"] for r in runs} == {0.001, 0.002}
    assert all(r["controlled_steps_per_s"] > 0 and r["raw_steps_per_s"] > 0 for r in runs)


def test_view_without_display_says_so(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = runner.invoke(app, ["view", "empty"])
    assert result.exit_code == 1
    assert "display" in result.output


def test_view_unknown_task() -> None:
    result = runner.invoke(app, ["view", "nope"])
    assert result.exit_code == 2
    assert "empty" in result.output


def test_view_takes_one_source_of_actions() -> None:
    both = runner.invoke(app, ["view", "lift", "--expert", "--policy", "run"])
    assert both.exit_code == 2 and "choose one of" in both.output


def test_tasks_lists_every_task_with_its_description() -> None:
    result = runner.invoke(app, ["tasks"])
    for name in vistiff.tasks.names():
        assert name in result.output
    assert "robosuite Lift" in result.output


def test_expert_json_has_the_documented_keys() -> None:
    result = runner.invoke(app, ["expert", "lift", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert set(data) == {"task", "episodes", "success_rate", "metrics"}
    assert data["success_rate"] == 1.0 and data["episodes"] == 1
    bad = runner.invoke(app, ["expert", "nope"])
    assert bad.exit_code == 2 and "lift" in bad.output


def test_teach_without_display_or_device_says_so(monkeypatch, tmp_path) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = runner.invoke(app, ["teach", "groove", "--out", str(tmp_path / "d.h5")])
    assert result.exit_code == 1 and "display" in result.output
    result = runner.invoke(app, ["teach", "groove", "--device", "spacemouse"])
    assert result.exit_code == 1 and "pyspacemouse" in result.output
    result = runner.invoke(app, ["teach", "groove", "--device", "glove"])
    assert result.exit_code == 2


def test_unknown_experiment() -> None:
    result = runner.invoke(app, ["experiment", "juggle"])
    assert result.exit_code == 2 and "groove" in result.output


@pytest.mark.slow
def test_train_eval_and_hrl_experiment(tmp_path) -> None:
    pytest.importorskip("torch")
    out = tmp_path / "run"
    args = ["train", "lift", "--out", str(out), "--steps", "300", "--eval-every", "300",
            "--eval-episodes", "1", "--preset", "cpu"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (out / "checkpoint.pt").is_file() and (out / "eval.csv").is_file()
    again = runner.invoke(app, args)  # an existing run is never overwritten silently
    assert again.exit_code == 2 and "--force" in again.output
    assert runner.invoke(app, [*args, "--force"]).exit_code == 0
    # --resume without --steps keeps the run's own total: nothing more to train
    result = runner.invoke(app, ["train", "lift", "--out", str(out), "--resume", "--method",
                                 "maple"])  # a resumed run keeps its own configuration
    assert result.exit_code == 2 and "cannot change a resumed run" in result.output
    result = runner.invoke(app, ["train", "lift", "--out", str(out), "--resume"])
    assert result.exit_code == 0, result.output
    assert "lift (impedance): success" in result.output
    assert "after 300 atomic steps" in result.output, result.output
    result = runner.invoke(app, ["train", "door", "--out", str(out), "--resume"])
    said = " ".join(result.output.split())  # the console wraps long paths
    assert result.exit_code == 2 and "holds a 'lift' run" in said, said
    assert "vistiff train lift --out" in said
    result = runner.invoke(app, ["eval", str(out), "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    assert set(json.loads(result.output)) >= {"success_rate", "mean_return", "primitive_usage",
                                              "mean_stiffness", "peak_force",
                                              "controller_energy"}
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text(json.dumps({"task": "lift"}))
    (bad / "checkpoint.pt").write_bytes(b"not a checkpoint")
    result = runner.invoke(app, ["eval", str(bad)])
    assert result.exit_code == 2 and "not a readable" in result.output
    for wrong, word in ((["train", "groove", "--out", str(tmp_path / "g")], "task"),
                        (["train", "lift", "--out", str(tmp_path / "m"), "--method", "ppo"],
                         "method"),
                        (["train", "lift", "--out", str(tmp_path / "s"), "--steps", "0"],
                         "steps")):
        result = runner.invoke(app, wrong)
        assert result.exit_code == 2 and word in result.output

    exp = tmp_path / "hrl"
    with capture_figures() as figures:
        result = runner.invoke(app, ["experiment", "hrl", "--quick", "--tasks", "lift",
                                     "--seeds", "1", "--out", str(exp)])
    assert result.exit_code == 0, result.output
    metrics = json.loads((exp / "metrics.json").read_text())
    assert set(metrics["lift"]) == {"impedance", "maple", "maple_sweep", "maple_paper"}
    assert metrics["lift"]["maple_paper"]["static_stiffness_N_per_m"] == 150.0
    # --quick sweeps MAPLE's top stiffness only, which is then its entry.
    assert [e["static_stiffness_N_per_m"] for e in metrics["lift"]["maple_sweep"]] == [400.0]
    assert metrics["lift"]["maple"]["run_label"] == "maple-K400"
    assert (exp / "runs" / "lift-maple-K400-s0" / "policy.npz").is_file()
    curves = figures["hrl_learning_curves.png"].axes[0].lines
    assert [ln.get_label() for ln in curves] == ["impedance", "maple"]
    for ln in curves:  # success rates in %, over increasing training steps
        assert np.all(np.diff(ln.get_xdata()) > 0) and len(ln.get_xdata()) >= 2
        assert np.all((ln.get_ydata() >= 0) & (ln.get_ydata() <= 100))
    stiff = figures["hrl_stiffness_episode.png"].axes[0].lines
    k = np.concatenate([ln.get_ydata() for ln in stiff if ln.get_label().startswith("K")])
    assert k.size and np.all((k >= 0) & (k <= 400))  # Lift's stiffness range (MAPLE)
    assert "lift" in (exp / "report.md").read_text()


def test_install_hints_keep_their_extras(monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "torch", None)  # import torch raises ImportError
    result = runner.invoke(app, ["train", "lift", "--out", "never-written", "--steps", "10"])
    assert result.exit_code == 1 and "vistiff[rl]" in result.output
    assert "vistiff[devices]" in runner.invoke(app, ["teach", "--help"]).output


def test_train_env_options_reach_the_run_and_bad_ones_write_nothing(tmp_path) -> None:
    pytest.importorskip("torch")
    from vistiff.rl.pamdp import make_env
    from vistiff.rl.train import load_agent

    out = tmp_path / "maple"
    result = runner.invoke(app, ["train", "door", "--out", str(out), "--method", "maple",
                                 "--static-stiffness", "50", "--aff-penalty", "3",
                                 "--steps", "150", "--eval-episodes", "1"])
    assert result.exit_code == 0, result.output
    config = json.loads((out / "config.json").read_text())
    assert config["env_options"] == {"budget": None, "aff_penalty": 3.0,
                                     "static_stiffness": 50.0, "coupled_affordance": True,
                                     "potential_shaping": None, "terminate_on_success": False,
                                     "success_bonus": 0.0}
    trained, _ = load_agent(out)
    env = make_env(**trained.env_kwargs())
    assert env.library.static_k == 50.0 and env.aff_penalty == 3.0
    for wrong, word in ((["--static-stiffness", "50"], "needs method='maple'"),
                        (["--method", "maple", "--uncoupled"], "needs method='impedance'"),
                        (["--method", "maple", "--static-stiffness", "5000"], "in [0.0, 400.0]")):
        bad = tmp_path / "bad"
        result = runner.invoke(app, ["train", "door", "--out", str(bad), *wrong])
        assert result.exit_code == 2 and word in " ".join(result.output.split())
        assert not bad.exists()


def test_train_learning_options_reach_the_run(tmp_path) -> None:
    pytest.importorskip("torch")
    from vistiff.rl.pamdp import make_env
    from vistiff.rl.train import load_agent

    out = tmp_path / "run"
    result = runner.invoke(app, ["train", "lift", "--out", str(out), "--preset", "vistiff",
                                 "--terminate-on-success", "--potential-shaping", "50",
                                 "--success-bonus", "20",
                                 "--random-steps", "100", "--updates-per-call", "2",
                                 "--demos", "1", "--steps", "200", "--eval-episodes", "1",
                                 "--demo-fraction", "0.25", "--critic-layer-norm",
                                 "--bc-weight", "0.5", "--no-bc-filter",
                                 "--no-bc-stiffness", "--actor-ema", "0.01"])
    assert result.exit_code == 0, result.output
    config, agent = load_agent(out)
    assert (config.random_steps, config.updates_per_call, config.demo_episodes) == (100, 2, 1)
    assert config.demo_fraction == 0.25 and agent.config.critic_layer_norm
    assert agent.config.bc_weight == 0.5 and agent.config.bc_filter is False
    assert config.bc_stiffness is False
    assert agent.config.actor_ema == 0.01 and agent.acting_policy is agent.policy_average
    assert agent.config.normalize_obs and agent.config.independent_heads
    env = make_env(**config.env_kwargs())
    assert env.terminate_on_success and env.potential_shaping == 50.0
    assert env.success_bonus == 20.0
    idle = runner.invoke(app, ["train", "lift", "--out", str(tmp_path / "idle"),
                               "--no-bc-filter", "--steps", "10"])
    assert idle.exit_code == 2 and "bc_weight > 0" in " ".join(idle.output.split())
    assert not (tmp_path / "idle").exists()
    for flags, says in ((["--no-bc-stiffness"], "bc_weight > 0"),
                        (["--success-bonus", "5"], "terminate_on_success"),
                        (["--actor-ema", "0"], "actor_ema")):
        idle = runner.invoke(app, ["train", "lift", "--out", str(tmp_path / "idle"),
                                   *flags, "--steps", "10"])
        assert idle.exit_code == 2 and says in " ".join(idle.output.split()), flags
        assert not (tmp_path / "idle").exists()
