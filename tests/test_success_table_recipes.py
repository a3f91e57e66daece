"""Every success-table row names its recipe file (issue 37, item 1): the recipe loads, is
for the row's task and method, and rebuilds the configuration of the command the journal
gives for the row's runs; the table prints it; and the hrl experiment's arms built on a
row's impedance recipe are the rows' other recipes."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from vistiff.analysis import success_table as st
from vistiff.cli import app
from vistiff.experiments._hrl_arms import arms
from vistiff.rl.recipes import RECIPES, load_recipe

ROOT = Path(__file__).resolve().parents[1]
ROWS = json.loads((ROOT / "docs" / "data" / "success_table.json").read_text())
IDS = [f"{r['task']}: {r['arm']}" for r in ROWS]
runner = CliRunner()


def _flat(config: dict, prefix: str = "") -> dict:
    out: dict = {}
    for key, value in config.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


@pytest.mark.parametrize("row", ROWS, ids=IDS)
def test_each_row_names_a_recipe_of_its_task_and_method(row: dict) -> None:
    assert "recipe" in row, "a record without a recipe key"
    if row["recipe"] is None:
        assert row.get("recipe_note"), "a null recipe needs a recipe_note"
        return
    assert row["recipe"] in RECIPES  # a file of the package, not a path
    recipe = load_recipe(row["recipe"])
    assert recipe.task in (None, row["task"])
    assert recipe.config(row["task"]).method == row["method"]
    assert recipe.description and recipe.imitates


@pytest.mark.parametrize("row", [r for r in ROWS if r.get("command")],
                         ids=[i for i, r in zip(IDS, ROWS, strict=True) if r.get("command")])
def test_the_journal_command_gives_the_recipes_configuration(row: dict) -> None:
    # The journal writes the seed as S (or N); the seeds differ by --seed only.
    seed = row["seeds"][0]["seed"]
    words = shlex.split(row["command"])
    assert words[:3] == ["vistiff", "train", row["task"]] and "--seed" in words
    words[words.index("--seed") + 1] = str(seed)
    result = runner.invoke(app, [*words[1:], "--dry-run"])
    assert result.exit_code == 0, result.output
    legacy = json.loads(result.stdout[result.stdout.index("{"):])
    assert legacy == load_recipe(row["recipe"]).config(row["task"], seed=seed).to_dict()
    assert row.get("command_source")


def test_every_record_has_a_command_or_says_why_not() -> None:
    for row in ROWS:
        assert row.get("command") or row.get("recipe_note"), row["arm"]


def test_the_table_prints_each_rows_recipe() -> None:
    for row in ROWS:
        cells = st.table_row(row).strip("| ").split(" | ")
        assert cells[:3] == [row["task"], row["arm"], f"`{row['recipe']}`"]
    header = st.render(ROWS).splitlines()[0]
    assert header.startswith("| task | arm | recipe | pass |")
    # a record that says the journal gives no command, and one of before recipes
    assert st.recipe_cell({"recipe": None, "recipe_note": "no command"}) == "none found"
    assert st.recipe_cell({}) == ""


def test_the_results_page_holds_the_generated_table() -> None:
    table = st.render(ROWS).split("\n\n")[0]
    assert table in (ROOT / "docs" / "results.md").read_text()


# The experiment's arms on a row's impedance recipe, and the rows' recipes they should be.
# The experiment sets checkpoint_every (20 000) and workers (0) itself.
ARMS = [
    ("lift-oracle-bootstrapped-one-core", "impedance", "lift-oracle-bootstrapped-one-core"),
    ("lift-oracle-bootstrapped", "maple-K400", "lift-maple-oracle-bootstrapped"),
    ("door-oracle-bootstrapped-bc", "impedance", "door-oracle-bootstrapped-bc"),
    ("door-oracle-bootstrapped-bc", "impedance-uncoupled", "door-oracle-bootstrapped-uncoupled"),
    ("door-oracle-bootstrapped-bc", "impedance-nonadaptive",
     "door-oracle-bootstrapped-nonadaptive"),
    ("door-oracle-bootstrapped-bc", "maple-K200", "door-maple-oracle-bootstrapped-bc"),
    ("door-oracle-bootstrapped-dagger", "impedance", "door-oracle-bootstrapped-dagger"),
    ("door-oracle-bootstrapped-dagger", "maple-K200", "door-maple-oracle-bootstrapped-dagger"),
    ("push-oracle-bootstrapped-bc-demos400", "maple-K400", "push-maple-oracle-bootstrapped-bc"),
    ("push-oracle-bootstrapped-dagger", "impedance", "push-oracle-bootstrapped-dagger"),
    ("push-oracle-bootstrapped-dagger", "maple-K400", "push-maple-oracle-bootstrapped-dagger"),
    ("wipe-oracle-bootstrapped", "impedance", "wipe-oracle-bootstrapped"),
    ("wipe-oracle-bootstrapped", "impedance-uncoupled", "wipe-oracle-bootstrapped-uncoupled"),
    ("wipe-oracle-bootstrapped", "impedance-nonadaptive",
     "wipe-oracle-bootstrapped-nonadaptive"),
    ("wipe-oracle-bootstrapped", "maple-K200", "wipe-maple-oracle-bootstrapped"),
]
#: Where an arm differs from the row's recipe beyond that: on door the experiment's MAPLE
#: keeps the impedance recipe's bc_stiffness = false, where MAPLE's door runs (ninth and
#: twenty-second passes) cloned with the default, true.
KNOWN = {"door-maple-oracle-bootstrapped-bc": {"bc_stiffness": (False, True)},
         "door-maple-oracle-bootstrapped-dagger": {"bc_stiffness": (False, True)}}


@pytest.mark.parametrize(("base", "label", "name"), ARMS,
                         ids=[f"{b}:{lab}" for b, lab, _ in ARMS])
def test_the_experiments_arms_are_the_rows_recipes(base: str, label: str, name: str) -> None:
    pytest.importorskip("torch")  # the hrl experiment's module trains with it
    from vistiff.experiments import hrl

    task = load_recipe(base).task
    arm = {a.label: a for a in arms(task, quick=False)}[label]
    got = _flat(hrl._config(task, arm, 0, None, False, recipe=base).to_dict())
    want = _flat(load_recipe(name).config(task, seed=0).to_dict())
    differ = {k: (got[k], want[k]) for k in got if got[k] != want[k]
              and k not in ("checkpoint_every", "workers")}
    assert differ == KNOWN.get(name, {})
    assert name in {r["recipe"] for r in ROWS}
