"""vistiff.analysis.success_table (`vistiff runs success-table`): the statistics and the
claim test it prints, and the records it reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff.analysis import success_table as st
from vistiff.cli import app

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "data" / "success_table.json"


def _row(task, arm, role, successes, forces, learner=""):
    return {"task": task, "arm": arm,
            "method": "maple" if role in ("maple", "paper") else "impedance",
            "role": role, "pass": "x", "budget": "x", "learner": learner,
            "seeds": [{"seed": i, "success": s, "mean_force_N": f}
                      for i, (s, f) in enumerate(zip(successes, forces, strict=True))]}


def test_mean_sd_is_the_sample_statistics():
    xs = [0.8, 0.86, 0.84]
    m, sd = np.mean(xs) * 100, np.std(xs, ddof=1) * 100
    assert st.mean_sd(xs, 100, digits=2) == f"{m:.2f} ± {sd:.2f}"
    assert st.mean_sd([0.9], 100, unit=" %") == "90 %"
    assert st.mean_sd([]) == ""


@pytest.mark.parametrize("imp_force, holds", [(1.0, True), (1.3, False), (1.2, None)])
def test_claim_needs_success_not_lower_and_force_lower_beyond_the_interval(imp_force, holds):
    imp = _row("door", "impedance", "main", [0.9, 1.0], [imp_force, imp_force + 0.01])
    maple = _row("door", "MAPLE", "maple", [1.0, 0.9], [1.2, 1.21])
    sentence, got = st.claim(imp, maple)
    assert got is holds
    assert "95.0 % against 95.0 % (+0.0 [" in sentence and "points, within noise)" in sentence


def test_the_success_interval_is_over_seeds_and_episodes():
    # Two seeds at 0.9 and 1.0 against two at 1.0: by hand, the seed means alone would
    # allow a difference of 0 (both resampled seeds at 1.0); the episodes' binomial
    # spread widens it below the seeds' own -10 points.
    imp = _row("lift", "impedance", "main", [0.9, 1.0], [1.0, 1.0])
    maple = _row("lift", "MAPLE", "maple", [1.0, 1.0], [1.0, 1.0])
    lo, hi = st.success_interval(imp, maple)
    assert lo < -0.1 and hi == pytest.approx(0.0)
    # Far apart, the interval excludes 0: "lower", and the claim does not hold.
    weak = _row("lift", "impedance", "main", [0.5, 0.52, 0.48], [0.5, 0.5, 0.5])
    sentence, holds = st.claim(weak, maple)
    assert "points, lower)" in sentence and holds is False


def test_the_force_gap_needs_its_interval_to_exclude_zero():
    maple = _row("wipe", "MAPLE", "maple", [1.0, 1.0, 1.0], [5.75, 5.82, 5.94])
    close = _row("wipe", "impedance", "main", [1.0, 1.0, 1.0], [6.0, 6.0, 5.58])
    far = _row("wipe", "impedance", "main", [1.0, 1.0, 1.0], [4.0, 4.1, 4.2])
    sentence, holds = st.claim(close, maple)
    assert "(+0.02 [" in sentence and "N, within noise)" in sentence and holds is None
    lo, hi = st.force_interval(far, maple)
    assert hi < 0 and lo >= (4.0 - 5.94) - 1e-9  # bounded by the extreme seed pairs
    assert "N, lower): the claim holds" in st.claim(far, maple)[0]
    one = _row("wipe", "impedance", "main", [1.0], [6.0])
    assert st.force_interval(one, maple) is None
    assert "one seed: no interval, within noise" in st.claim(one, maple)[0]


def test_only_like_for_like_pairs_are_counted():
    rows = [_row("push", "impedance", "main", [0.8, 0.8], [1.3, 1.31]),
            _row("push", "impedance + labels", "variant", [0.96, 0.96], [1.0, 1.01],
                 learner="--labels"),
            _row("push", "MAPLE", "maple", [0.85, 0.85], [1.2, 1.21])]
    text = st.render(rows)
    assert "not like for like, MAPLE ran without `--labels`" in text
    # the labelled arm would satisfy the claim, but its MAPLE pair lacks its options
    assert "Like for like, it holds on 0 of 1 tasks; does not hold on 1 (push)." in text
    rows.append(_row("push", "MAPLE + labels", "maple", [0.9, 0.9], [1.1, 1.11],
                     learner="--labels"))
    assert "Like for like, it holds on 1 of 1 tasks (push)." in st.render(rows)
    rows[-1]["seeds"] = rows[-1]["seeds"][:1]  # one seed: no force interval
    assert "it holds on 0 of 1 tasks; within noise on 1 (push)." in st.render(rows)


def test_the_shipped_records_are_well_formed():
    rows = json.loads(RECORDS.read_text())
    assert {r["task"] for r in rows} == {"lift", "door", "push", "wipe"}
    for r in rows:
        assert r["role"] in ("main", "variant", "ablation", "maple", "paper")
        assert (r["method"] == "maple") == (r["role"] in ("maple", "paper"))
        seeds = [s["seed"] for s in r["seeds"]]
        assert len(seeds) == len(set(seeds)) > 0, r["arm"]
        for s in r["seeds"]:
            assert 0.0 <= s["success"] <= 1.0 and np.isfinite(s["mean_force_N"]), r["arm"]
    assert sum(r["role"] == "main" for r in rows) == 4
    st.render(rows)


def test_a_column_some_seeds_lack_says_over_how_many():
    row = _row("wipe", "impedance", "main", [1.0, 1.0, 1.0], [5.8, 5.9, 6.0])
    for s, energy in zip(row["seeds"], (122.0, None, 124.0), strict=True):
        s["energy_J"], s["peak_object_force_N"] = energy, 39.0
    cells = st.table_row(row).strip("| ").split(" | ")
    assert cells[-1] == f"{np.mean([122.0, 124.0]):.0f} ± {np.std([122, 124], ddof=1):.0f}" \
        " (2 of 3)"
    assert cells[-2] == "39 ± 0"


def test_ablations_are_weighed_but_not_counted():
    rows = [_row("wipe", "impedance", "main", [1.0, 1.0], [6.0, 6.0]),
            _row("wipe", "impedance, uncoupled", "ablation", [1.0, 1.0], [5.0, 5.2]),
            _row("wipe", "MAPLE", "maple", [1.0, 1.0], [5.8, 5.9])]
    text = st.render(rows)
    assert "Like for like, it holds on 0 of 1 tasks; does not hold on 1 (wipe)." in text
    tail = text.split("not counted above):")[1]
    assert "wipe, impedance, uncoupled (2 seeds) against MAPLE" in tail
    assert "the claim holds" in tail


def test_the_command_prints_the_rendered_table_and_its_verdict():
    result = CliRunner().invoke(app, ["runs", "success-table", str(RECORDS)])
    assert result.exit_code == 0, result.output
    rows = st.read_records(RECORDS)
    assert result.output == st.render(rows) + "\n"
    verdict = st.verdict(rows)
    assert verdict.startswith("Like for like, it holds on ")
    assert verdict in result.output.splitlines()


def test_records_that_are_not_a_list_are_refused(tmp_path):
    (tmp_path / "r.json").write_text("{}")
    with pytest.raises(ValueError, match="must hold a list of rows, got a dict"):
        st.read_records(tmp_path / "r.json")


def test_the_results_page_names_the_command_that_builds_the_table():
    assert "vistiff runs success-table docs/data/success_table.json" in \
        (ROOT / "docs" / "results.md").read_text()


def test_the_paper_s_baseline_is_weighed_apart_from_the_sweep_s_best():
    rows = [_row("door", "impedance", "main", [1.0, 1.0], [2.5, 2.6]),
            _row("door", "MAPLE 200 N/m", "maple", [1.0, 1.0], [2.0, 2.1]),
            _row("door", "MAPLE 150 N/m", "paper", [0.6, 0.7], [3.0, 3.1])]
    text = st.render(rows)
    # against the sweep's best
    assert "Like for like, it holds on 0 of 1 tasks; does not hold on 1 (door)." in text
    head, paper = text.split("rows of role \"paper\"):")
    assert "against MAPLE 150 N/m" not in head  # its table row, but no sentence
    assert "door, impedance (2 seeds) against MAPLE 150 N/m (2 seeds)" in paper
    assert "Against the paper's baseline, like for like, it holds on 1 of 1 tasks (door)." \
        in paper
    assert paper.rstrip().endswith("No row yet for the paper's baseline on lift, push, wipe "
                                   "(the recipes `TASK-maple150-…` train it).")


def test_the_results_section_is_the_one_the_records_give():
    text = (ROOT / "docs" / "results.md").read_text()
    assert st.section(text) == st.render(st.read_records(RECORDS)), (
        "docs/results.md's success table is stale: run `vistiff runs success-table "
        "docs/data/success_table.json --write docs/results.md`")


def _finished_run(tmp_path, seed, success, **change):
    from vistiff.rl.recipes import load_recipe

    run = tmp_path / f"door-maple150-s{seed}"
    run.mkdir()
    config = load_recipe("door-maple150-oracle-bootstrapped-bc").config("door", seed=seed)
    (run / "config.json").write_text(json.dumps({**config.to_dict(), **change}))
    (run / "metrics.json").write_text("{}")
    (run / "eval.csv").write_text("atomic_steps,wall_s,success_rate\n10000,50,0.5\n"
                                  "20000,90,0.9\n30000,130,1.0\n")
    (run / "train.csv").write_text("atomic_steps,wall_s,success\n500,3,0\n700000,1801,1\n")
    (tmp_path / f"{run.name}-eval50.json").write_text(json.dumps({
        "success_rate": success, "success_rate_any_step": success, "mean_force": 3.0 + seed,
        "peak_force": 20.0, "peak_object_force": 15.0, "controller_energy": 56.0}))
    return run


def test_a_row_is_built_from_its_runs_evaluations_and_logs(tmp_path):
    from vistiff.analysis import success_rows as sr

    runs = [_finished_run(tmp_path, s, x) for s, x in ((1, 0.9), (0, 1.0))]
    row = sr.build_row(runs, "door-maple150-oracle-bootstrapped-bc", "MAPLE 150 N/m",
                       "paper", "issue 37")
    assert (row["task"], row["method"], row["role"], row["budget"]) == (
        "door", "maple", "paper", "30 min, 1 core")
    assert [s["seed"] for s in row["seeds"]] == [0, 1]
    first = row["seeds"][0]
    assert (first["success"], first["mean_force_N"], first["energy_J"]) == (1.0, 3.0, 56.0)
    assert (first["first90_steps"], first["first90_s"]) == (20000.0, 90.0)
    assert (first["trained_steps"], first["trained_s"]) == (700000.0, 1801.0)
    rows = json.loads(RECORDS.read_text())
    placed = sr.put_row(rows, row)
    at = placed.index(row)
    assert placed[at - 1]["task"] == "door" and placed[at + 1]["task"] != "door"
    assert sr.put_row(placed, {**row, "pass": "again"})[at]["pass"] == "again"
    assert "learner" not in row
    assert sr.build_row(runs, "door-maple150-oracle-bootstrapped-bc", "x", "paper", "x",
                        learner="--labels")["learner"] == "--labels"
    assert len(sr.put_row(placed, row)) == len(rows) + 1
    st.render(placed)


def test_a_row_refuses_runs_not_of_its_recipe_or_unfinished(tmp_path):
    from vistiff.analysis import success_rows as sr
    from vistiff.errors import InvalidArgumentError

    recipe = "door-maple150-oracle-bootstrapped-bc"
    odd = _finished_run(tmp_path, 0, 1.0, env_options={"static_stiffness": 200.0})
    with pytest.raises(InvalidArgumentError, match="not recipe"):
        sr.build_row([odd], recipe, "x", "paper", "x")
    (odd / "metrics.json").unlink()
    with pytest.raises(InvalidArgumentError, match="not a finished run"):
        sr.build_row([odd], recipe, "x", "paper", "x")
    with pytest.raises(InvalidArgumentError, match="--role 'best'"):
        sr.build_row([odd], recipe, "x", "best", "x")
    same = [_finished_run(tmp_path / str(i), 0, 1.0) for i in range(2) if
            (tmp_path / str(i)).mkdir() is None]
    with pytest.raises(InvalidArgumentError, match="one seed each"):
        sr.build_row(same, recipe, "x", "paper", "x")


def test_extend_adds_a_later_seed_to_its_row_and_nothing_else(tmp_path):
    from vistiff.analysis import success_rows as sr
    from vistiff.errors import InvalidArgumentError

    recipe = "door-maple150-oracle-bootstrapped-bc"
    first = sr.build_row([_finished_run(tmp_path, s, 1.0) for s in (0, 1)], recipe,
                         "MAPLE 150 N/m", "paper", "issue 37 (a)")
    rows = sr.put_row(json.loads(RECORDS.read_text()), first)
    later = tmp_path / "later"
    later.mkdir()
    third = sr.build_row([_finished_run(later, 2, 0.5)], recipe, "MAPLE 150 N/m", "paper",
                         "issue 37 (b)")
    merged = sr.extend_row(rows, third)
    assert [s["seed"] for s in merged["seeds"]] == [0, 1, 2]
    assert [s["success"] for s in merged["seeds"]] == [1.0, 1.0, 0.5]
    assert merged["pass"] == "issue 37 (a); issue 37 (b)"
    assert merged["budget"] == first["budget"]
    assert len(sr.put_row(rows, merged)) == len(rows)
    with pytest.raises(InvalidArgumentError, match=r"already has seed\(s\) \[2\]"):
        sr.extend_row(sr.put_row(rows, merged), third)
    with pytest.raises(InvalidArgumentError, match="no row of task 'door' and arm 'other'"):
        sr.extend_row(rows, {**third, "arm": "other"})
    with pytest.raises(InvalidArgumentError, match="is recipe 'door-maple150-oracle"):
        sr.extend_row(rows, {**third, "recipe": "door-paper-maple"})


def test_the_command_extends_a_row_in_its_records(tmp_path):
    records = tmp_path / "rows.json"
    records.write_text(RECORDS.read_text())
    arm = "MAPLE 150 N/m (the paper's fixed stiffness)"
    before = next(r for r in json.loads(RECORDS.read_text())
                  if (r["task"], r["arm"]) == ("door", arm))
    run = _finished_run(tmp_path, 7, 0.25)
    result = CliRunner().invoke(app, [
        "runs", "success-table", str(records), "--add", str(run), "--extend", "--recipe",
        "door-maple150-oracle-bootstrapped-bc", "--arm", arm, "--pass", "later"],
        env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    after = next(r for r in json.loads(records.read_text())
                 if (r["task"], r["arm"]) == ("door", arm))
    assert after["seeds"][:-1] == before["seeds"]
    assert (after["seeds"][-1]["seed"], after["seeds"][-1]["success"]) == (7, 0.25)
    assert after["pass"] == f"{before['pass']}; later"


def test_extend_refuses_a_seed_the_row_has_before_evaluating_anything(tmp_path):
    records = tmp_path / "rows.json"
    records.write_text(RECORDS.read_text())
    arm = "MAPLE 150 N/m (the paper's fixed stiffness)"
    run = _finished_run(tmp_path, 1, 0.25)
    eval50 = tmp_path / f"{run.name}-eval50.json"
    eval50.unlink()  # an evaluation would now need the run's policy, which it lacks
    result = CliRunner().invoke(app, [
        "runs", "success-table", str(records), "--add", str(run), "--extend", "--recipe",
        "door-maple150-oracle-bootstrapped-bc", "--arm", arm, "--pass", "later"],
        env={"COLUMNS": "200"})
    assert result.exit_code == 2 and "already has seed(s) [1]" in result.output
    assert not eval50.exists() and records.read_text() == RECORDS.read_text()


@pytest.mark.parametrize(("args", "says"), [
    (["--arm", "x"], "give the runs too"),
    (["--extend"], "give the runs too"),
    (["--add", "nowhere", "--arm", "x"], "--add needs --recipe, --arm and --pass")])
def test_row_options_without_their_runs_are_refused(tmp_path, args, says):
    records = tmp_path / "rows.json"
    records.write_text(RECORDS.read_text())
    result = CliRunner().invoke(app, ["runs", "success-table", str(records), *args],
                                env={"COLUMNS": "200"})
    assert result.exit_code == 2 and says in result.output
    assert records.read_text() == RECORDS.read_text()
