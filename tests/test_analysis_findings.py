"""vistiff.analysis.findings: the README's "What we found" is the one its records give,
and each verdict reads the record as vistiff.experiments.verdicts wrote it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff.analysis import findings as fd
from vistiff.analysis import reward_only, success_table
from vistiff.cli import app
from vistiff.experiments.verdicts import Axis, compare

ROOT = Path(__file__).resolve().parents[1]
DATA = Path("docs/data")  # relative, as the README names it: the tests run from ROOT


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def _verdict(wins=(), ties=(), loses=()) -> dict:
    return {"learned_wins": list(wins), "ties": list(ties), "learned_loses": list(loses)}


def _record(metrics: dict) -> dict:
    return {"command": "vistiff experiment cut --out runs/cut", "minutes": 12.34,
            "commit": "0123456789abcdef", "metrics": metrics}


def _compared(seed: int = 0) -> dict:
    """Verdict keys from verdicts.compare on hand-made trials: the learned profile has
    less force than either constant on every trial and the same success."""
    axes = [Axis("force", "N", "lower", "peak force", 0.5), Axis("success", "rate", "higher",
                                                                   "done")]
    rng = np.random.default_rng(seed)
    learned = 5.0 + rng.normal(0.0, 0.1, 12)
    outcomes = {name: [{"force": f, "success": 1.0} for f in learned + shift]
                for name, shift in (("learned", 0.0), ("constant_100", 3.0),
                                    ("constant_400", 6.0))}
    return compare(outcomes, axes, {"constant_100": 100.0, "constant_400": 400.0},
                   {"constant 400 N/m (paper)": "constant_400"}, seed)


@pytest.mark.parametrize("page", ["README.md", "docs/results.md"])
def test_the_pages_section_is_the_one_the_records_give(page):
    text = (ROOT / page).read_text()
    assert fd.START in text and fd.END in text, f"{page} lacks the findings markers"
    assert fd.section(text) == fd.render(DATA), (
        f"{page}'s findings are stale: run `vistiff runs findings --write {page}`")


@pytest.mark.parametrize("name", [e.name for e in fd.EXPERIMENTS])
def test_each_experiment_record_is_well_formed(name):
    path = fd.record_path(DATA, name)
    if not path.is_file():
        pytest.skip(f"{path} is not written yet (`vistiff experiment {name}` writes the "
                    "metrics its record holds); its README row says so")
    record = fd.load_record(path)
    verdict = fd.experiment_verdict(fd._BY_NAME[name], record)
    for label, d in record["metrics"]["paper_baseline"].items():
        assert f"{label}: **{fd.outcome(d)}**" in verdict


def test_the_hrl_row_carries_the_success_tables_count():
    rows = success_table.read_records(DATA / "success_table.json")
    row = fd.hrl_row(DATA)
    sweep, paper = (success_table.verdict(rows, role) for role in ("maple", "paper"))
    assert f"| {fd.ORACLE_BOOTSTRAPPED}: against MAPLE's sweep-best, l{sweep[1:]}<br>" in row
    assert f"<br>With them, against the paper's baseline, MAPLE at 150 N/m, l{paper[1:]}<br>" \
        in row
    assert fd.SUCCESS_COMMAND in row


def test_the_hrl_row_carries_the_reward_only_verdicts_and_the_disturbance_counts():
    row = fd.hrl_row(DATA)
    reward = reward_only.read_record(DATA / "reward_only.json")
    for line in reward_only.claims(reward_only.summarise(reward)):
        assert line.removeprefix("- ") in row
    assert f"`{reward['command']}`" in row
    # Counted here from the record's per-cell verdicts, apart from claim_counts.
    record = json.loads((DATA / "hrl_disturbances.json").read_text())
    cells = [axes["success"]["claim"] for conditions in
             record["comparisons"]["comparisons"].values() for axes in conditions.values()]
    assert (f"on success, \"impedance better\" holds in {cells.count('holds')} of "
            f"{len(cells)} task × condition cells, does not hold in "
            f"{cells.count('does not hold')}, within noise in {cells.count('within noise')}"
            ) in row
    assert f"`{record['command']}`" in row


def test_the_hrl_row_leaves_out_the_records_it_lacks(tmp_path):
    (tmp_path / "success_table.json").write_text((DATA / "success_table.json").read_text())
    row = fd.hrl_row(tmp_path)
    assert "reward alone" not in row and "disturbance" not in row
    assert row.endswith(f"`{fd.SUCCESS_COMMAND}` |")


@pytest.mark.parametrize("verdict, word", [
    (_verdict(wins=["a"], ties=["b"]), "holds"),
    (_verdict(loses=["a"]), "refuted"),
    (_verdict(wins=["a"], loses=["b"]), "mixed"),
    (_verdict(ties=["a", "b"]), "not decided")])
def test_the_claim_word_follows_wins_and_losses(verdict, word):
    assert fd.outcome(verdict) == word


def test_the_verdict_reads_what_compare_wrote():
    m = _compared()
    d = m["paper_baseline"]["constant 400 N/m (paper)"]
    assert d["learned_wins"] == ["force"] and d["ties"] == ["success"]  # the trials' truth
    text = fd.experiment_verdict(fd.Experiment("cut", "c", "N/m"), _record(m))
    assert text == ("cut (12 trials, 2 axes, 95 % paired percentile bootstrap): against "
                    "constant 400 N/m (paper): **holds**, the learned profile better on force,"
                    " worse on none, tied on 1 axis; 0 of 2 constant stiffnesses dominate the "
                    "learned profile")


def test_a_dominating_constant_and_a_reference_profile_are_named():
    m = {"reference": "constant_100", "trials": 4, "axes": [{}] * 3,
         "interval": {"level": 0.95, "method": "paired percentile bootstrap"},
         "dominance": {"constant_300": {"stiffness": 300.0, "dominates": True},
                       "constant_1000": {"stiffness": 1000.0, "dominates": False}},
         "paper_baseline": {"constant 1000 N/m against 100 N/m":
                            _verdict(wins=["error_rms_N"], ties=["abs_bias_N"],
                                     loses=["fluctuation_std_N"])}}
    text = fd.experiment_verdict(fd.Experiment("force", "c", "N/m"), _record(m))
    assert ("constant 1000 N/m against 100 N/m: **mixed**, 100 N/m better on error_rms_N, "
            "worse on fluctuation_std_N, tied on 1 axis") in text
    assert "against constant 1000" not in text
    assert text.endswith("1 of 2 constant stiffnesses dominate 100 N/m (300 N/m)")


def test_a_row_names_its_missing_records_and_its_commands(tmp_path):
    (tmp_path / "experiments").mkdir()
    m = _compared()
    (tmp_path / "experiments" / "cut.json").write_text(json.dumps(_record(m)))
    cut, = (p for p in fd.PAPERS if p.experiments[0].name == "cut")
    row = fd.paper_row(cut, tmp_path)
    assert "`vistiff experiment cut --out runs/cut` (12.3 min, at `0123456`)" in row
    teleop = fd.paper_row(fd.PAPERS[0], tmp_path)
    assert teleop.count("no record yet") == 3
    assert f"groove: no record yet ({(tmp_path / 'experiments' / 'groove.json').as_posix()})" \
        in teleop


@pytest.mark.parametrize("change, match", [
    ({"minutes": "12"}, "'minutes' must be a number"),
    ({"command": None}, "'command' must be a str"),
    ({"metrics": {"axes": []}}, r"metrics lacks the verdict keys \['dominance', ")])
def test_a_bad_record_is_refused_naming_the_key(tmp_path, change, match):
    m = _compared()
    path = tmp_path / "r.json"
    path.write_text(json.dumps({**_record(m), **change}))
    with pytest.raises(ValueError, match=match):
        fd.load_record(path)


def test_only_the_section_between_the_markers_is_rewritten():
    text = f"# t\n\nbefore\n{fd.START}\nold\nlines\n{fd.END}\nafter\n"
    new = fd.replace_section(text, "new body")
    assert new == f"# t\n\nbefore\n{fd.START}\nnew body\n{fd.END}\nafter\n"
    assert fd.section(new) == "new body"
    with pytest.raises(ValueError, match="must hold the markers"):
        fd.replace_section("no markers", "x")
    with pytest.raises(ValueError, match="must hold the markers"):
        fd.section(f"{fd.START} but no end")


def test_the_command_prints_or_writes_the_section(tmp_path):
    result = CliRunner().invoke(app, ["runs", "findings"])
    assert result.exit_code == 0, result.output
    assert result.output == fd.render(DATA) + "\n"
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{fd.START}\nstale\n{fd.END}\nrest\n")
    result = CliRunner().invoke(app, ["runs", "findings", "--write", str(readme)])
    assert result.exit_code == 0, result.output
    assert readme.read_text() == f"intro\n{fd.START}\n{fd.render(DATA)}\n{fd.END}\nrest\n"
    readme.write_text("no markers")
    result = CliRunner().invoke(app, ["runs", "findings", "--write", str(readme)])
    assert result.exit_code == 2 and "must hold the markers" in result.output
