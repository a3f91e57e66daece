"""vistiff.analysis.reward_only: a run folder's entry, the interval over seeds × episodes,
the verdict's margin, and the results section is the one the committed record gives."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from scipy.stats import binom

from vistiff.analysis import reward_only as ro
from vistiff.rl.recipes import load_recipe

ROOT = Path(__file__).resolve().parents[1]


def _run(folder: Path, method: str, seed: int, final: float | None, **override) -> Path:
    """A run folder as `vistiff train` leaves it: the recipe's config, the logs, and once
    finished metrics.json and the 50-seed evaluation beside it."""
    folder.mkdir(parents=True)
    config = load_recipe(ro.RECIPE_OF[method]).config("lift", seed=seed).to_dict()
    config["sac"].update(override)
    (folder / "config.json").write_text(json.dumps(config))
    (folder / "eval.csv").write_text("atomic_steps,wall_s,success_rate\n0,1,0\n"
                                     "10000,600,0.1\n20000,1200,0.3\n")
    (folder / "train.csv").write_text("episode,atomic_steps,wall_s,success\n0,150,2,0\n"
                                      "1,21000,1260,1\n")
    if final is not None:
        (folder / "metrics.json").write_text("{}")
        ro.eval50_path(folder).write_text(json.dumps({
            "success_rate": final, "mean_return": 1.0,
            "primitive_usage": {"atomic": 0.5, "reach": 0.5}}))
    return folder


def test_a_run_folder_reads_back_with_its_curve_and_result(tmp_path):
    e = ro.read_run(_run(tmp_path / "lift-maple-s1", "maple", 1, 0.2))
    assert (e["task"], e["method"], e["seed"], e["recipe"]) == ("lift", "maple", 1,
                                                              "paper-maple")
    assert e["config_is_recipe"] and e["finished"]
    assert e["curve"]["success_rate"] == [0.0, 0.1, 0.3]
    assert (e["atomic_steps"], e["wall_s"]) == (21000.0, 1260.0)  # train.csv's last row
    assert e["final"]["success_rate"] == 0.2
    running = _run(tmp_path / "lift-maple-s2", "maple", 2, None)
    with open(running / "train.csv", "a") as f:
        f.write("2,22500,13")  # the line being written as it is read
    entry = ro.read_run(running)
    assert not entry["finished"] and entry["final"] is None
    assert entry["atomic_steps"] == 21000.0  # the last whole row


def test_a_configuration_off_its_recipe_is_flagged(tmp_path):
    assert not ro.read_run(_run(tmp_path / "r", "impedance", 0, 0.0, lr=1e-3))[
        "config_is_recipe"]


def test_success_is_summarised_over_the_finished_seeds(tmp_path):
    runs = [_run(tmp_path / f"lift-impedance-s{s}", "impedance", s, r)
            for s, r in ((0, 0.1), (1, 0.3), (2, None))]
    (row,) = ro.summarise(ro.collect(runs))
    assert row["seeds"] == 2 and row["runs"] == 3 and row["rates"] == [0.1, 0.3]
    assert row["mean"] == pytest.approx(20.0) and row["sd"] == pytest.approx(
        100 * math.sqrt(((0.1 - 0.2) ** 2 + (0.3 - 0.2) ** 2) / 1))


def test_seeds_alike_give_the_binomial_interval_of_their_pooled_episodes(tmp_path):
    runs = [_run(tmp_path / f"lift-maple-s{s}", "maple", s, 0.2) for s in (0, 1)]
    (row,) = ro.summarise(ro.collect(runs))
    # Resampling two seeds at one rate leaves 100 binomial episodes at that rate.
    low, high = (100 * binom.ppf(q, 100, 0.2) / 100 for q in (0.025, 0.975))
    assert row["low"] == pytest.approx(low, abs=1.5) and row["high"] == pytest.approx(
        high, abs=1.5)


def test_seeds_that_learned_or_not_widen_the_interval_to_the_seeds_spread(tmp_path):
    runs = [_run(tmp_path / f"door-impedance-s{s}", "impedance", s, r)
            for s, r in ((0, 1.0), (1, 0.0), (2, 1.0))]
    (row,) = ro.summarise(ro.collect(runs))
    # Every episode follows its seed, so the mean is k/3 with k ~ Binomial(3, 2/3):
    # P(k = 0) = 1/27 > 2.5 % and P(k = 3) = 8/27 > 2.5 %, so the interval is [0, 100].
    assert (row["low"], row["high"]) == (0.0, 100.0)


@pytest.mark.parametrize(("impedance", "maple", "verdict"), [
    ((0.9, 0.9), (0.1, 0.1), "holds"), ((0.1, 0.1), (0.9, 0.9), "does not hold"),
    ((0.3, 0.3), (0.2, 0.2), "within noise"),
    # Door from reward alone: episodes pooled, the two rates' intervals part ([47, 62]
    # against [23, 38] %), but which seeds learned at all decides, and 3 seeds do not.
    ((1.0, 0.0, 0.64), (0.9, 0.0, 0.0), "within noise")])
def test_the_verdict_needs_the_differences_interval_off_zero(tmp_path, impedance, maple,
                                                              verdict):
    runs = [_run(tmp_path / f"lift-{m}-s{s}", m, s, r)
            for m, rates in (("impedance", impedance), ("maple", maple))
            for s, r in enumerate(rates)]
    text = ro.render(ro.collect(runs))
    assert f"impedance better: {verdict}" in text
    if len(impedance) == 2:
        assert "Not finished yet: lift-impedance-s2, lift-maple-s2, door-impedance-s0" in text


def test_keep_adds_a_later_seed_and_replaces_only_the_same_run(tmp_path):
    kept = ro.collect([_run(tmp_path / f"door-maple-s{s}", "maple", s, 0.5) for s in (0, 1)])
    later = tmp_path / "later"
    later.mkdir()
    new = ro.collect([_run(later / "door-maple-s1", "maple", 1, 0.9),
                      _run(later / "door-maple-s2", "maple", 2, 0.1)])
    merged = ro.merge(kept, new)
    assert [(e["seed"], e["final"]["success_rate"]) for e in merged["runs"]] == [
        (0, 0.5), (1, 0.9), (2, 0.1)]
    assert ro.KEEP_COMMAND in ro.render(merged)


def test_keep_without_a_record_is_refused_before_anything_is_written(tmp_path):
    from typer.testing import CliRunner

    from vistiff.cli import app

    run = _run(tmp_path / "lift-maple-s0", "maple", 0, 0.5)
    out = tmp_path / "none.json"
    result = CliRunner().invoke(app, ["runs", "reward-only", str(run), "--keep", "--out",
                                      str(out), "--figure", str(tmp_path / "f.png")],
                                env={"COLUMNS": "200"})
    assert result.exit_code == 2 and "--keep" in result.output and "does not exist" in \
        result.output
    assert not out.exists() and not (tmp_path / "f.png").exists()


def test_the_results_section_is_the_one_the_record_gives():
    record = ro.read_record(ROOT / "docs" / "data" / "reward_only.json")
    text = (ROOT / "docs" / "results.md").read_text()
    assert ro.section(text) == ro.render(record), (
        f"docs/results.md's reward-only section is stale: run `{ro.COMMAND}`")


def test_a_folder_that_is_no_run_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no config.json"):
        ro.read_run(tmp_path)
    with pytest.raises(ValueError, match="at least one"):
        ro.collect([])
