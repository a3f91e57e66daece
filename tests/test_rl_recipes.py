"""Recipes and the typed training configuration: every shipped policy rebuilds from its
recipe, the earlier command lines still mean what they meant, and bad recipes or
settings are refused by name before anything is written."""

from __future__ import annotations

import json
import shlex
from dataclasses import asdict
from pathlib import Path

import pytest
from typer.testing import CliRunner

from vistiff.cli import app
from vistiff.errors import InvalidArgumentError
from vistiff.rl.config import EnvOptions, SACConfig, TrainConfig, apply_settings, setting_keys
from vistiff.rl.recipes import RECIPES, RecipeError, default_recipe, load_recipe

PROVENANCE = json.loads((Path(__file__).parents[1] / "src/vistiff/rl/pretrained/"
                         "provenance.json").read_text())
SHIPPED = {load_recipe(name).shipped: name for name in RECIPES if load_recipe(name).shipped}
runner = CliRunner()


def _dry_run(*args: str) -> dict:
    result = runner.invoke(app, ["train", *args, "--dry-run"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout[result.stdout.index("{"):])


def test_every_shipped_policy_has_a_recipe() -> None:
    assert sorted(SHIPPED) == sorted(PROVENANCE)


@pytest.mark.parametrize("policy", sorted(PROVENANCE))
def test_each_recipe_rebuilds_its_shipped_policys_configuration(policy: str) -> None:
    recorded = PROVENANCE[policy]["config"]
    recipe = load_recipe(SHIPPED[policy])
    rebuilt = recipe.config(recipe.task, seed=recorded["seed"])
    assert rebuilt.to_dict() == TrainConfig.from_dict(recorded).to_dict()
    assert f"{rebuilt.task}-{rebuilt.method}" == policy


@pytest.mark.parametrize("policy", sorted(PROVENANCE))
def test_the_shipped_command_lines_still_give_the_same_configuration(policy: str) -> None:
    # The provenance's command used the options of the earlier CLI (--preset, --demos, ...).
    command = PROVENANCE[policy]["command"].split(" (at ")[0]
    legacy = _dry_run(*shlex.split(command)[2:])
    task = PROVENANCE[policy]["config"]["task"]
    seed = str(PROVENANCE[policy]["seed"])
    assert legacy == _dry_run(task, "--out", "unused", "--recipe", SHIPPED[policy],
                              "--seed", seed)


def test_the_paper_recipes_learn_from_reward_alone_with_maples_settings() -> None:
    for name, method in (("paper-impedance", "impedance"), ("paper-maple", "maple")):
        config = load_recipe(name).config("lift")
        assert config.method == method and load_recipe(name).imitates.startswith("nothing")
        assert (config.demo_episodes, config.oracle_labels, config.sac.bc_weight) == (0, 0, 0)
        # MAPLE's public code: hidden 256, batch 1024, lr 3e-5, tau 1e-3, reward scale 5.
        assert (config.sac.hidden, config.sac.batch_size, config.sac.lr, config.sac.tau,
                config.sac.reward_scale) == (256, 1024, 3e-5, 1e-3, 5.0)
        assert config.env_options.aff_penalty == 15.0 and config.max_wall_s == 7200.0
        assert not config.env_options.terminate_on_success
    # robosuite's OSC default kp, MAPLE's fixed stiffness:
    assert load_recipe("paper-maple").config("door").env_options.static_stiffness == 150.0


def test_the_default_recipe_is_the_shipped_policys() -> None:
    assert default_recipe("push", "impedance").name == "push-oracle-bootstrapped-dagger"
    assert default_recipe("wipe", "maple").name == "wipe-maple-oracle-bootstrapped"
    assert _dry_run("door", "--out", "x") == _dry_run("door", "--out", "x", "--recipe",
                                                      "door-oracle-bootstrapped-bc")


def test_an_unknown_recipe_lists_the_shipped_ones(tmp_path: Path) -> None:
    with pytest.raises(RecipeError, match="paper-maple"):
        load_recipe("no-such-recipe")
    result = runner.invoke(app, ["train", "lift", "--out", str(tmp_path / "run"),
                                 "--recipe", "nope"])
    assert result.exit_code == 2 and "lift-oracle-bootstrapped" in result.output
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("body", "says"), [
    ("[train]\nstepz = 3\n", "stepz"),
    ("[train]\nsteps = \"many\"\n", "'steps' must be int"),
    ("[train]\nsteps = 2.5e5\n", "'steps' must be int"),
    ("[train.sac]\nlr = true\n", "'lr' must be float"),
    ("[train.env_options]\nfriction = 1.0\n", "friction"),
    ("[train]\nseed = 3\n", "must not set task or seed"),
    ("[cooking]\nsalt = 1\n", "unknown table"),
])
def test_a_bad_recipe_file_is_named_before_anything_is_written(tmp_path: Path, body: str,
                                                               says: str) -> None:
    recipe = tmp_path / "mine.toml"
    recipe.write_text('[recipe]\ndescription = "d"\nimitates = "nothing"\n' + body)
    with pytest.raises(RecipeError, match="mine.toml") as err:
        load_recipe(recipe).config("lift")
    assert says in str(err.value)
    result = runner.invoke(app, ["train", "lift", "--out", str(tmp_path / "run"),
                                 "--recipe", str(recipe)])
    assert result.exit_code == 2 and says in " ".join(result.output.split())
    assert not (tmp_path / "run").exists()


def test_a_recipe_that_is_its_own_base_is_refused(tmp_path: Path) -> None:
    for a, b in (("a", "b"), ("b", "a")):
        (tmp_path / f"{a}.toml").write_text(f'[recipe]\ndescription = "d"\nimitates = "n"\n'
                                            f'base = "{tmp_path / b}.toml"\n')
    with pytest.raises(RecipeError, match="its own base"):
        load_recipe(tmp_path / "a.toml")


def test_a_recipe_is_for_its_task_only() -> None:
    with pytest.raises(RecipeError, match="is for task 'lift'"):
        load_recipe("lift-oracle-bootstrapped").config("door")


def test_bases_carry_over_and_are_overridden() -> None:
    door, door_maple = (load_recipe(n).config("door") for n in
                        ("door-oracle-bootstrapped-bc", "door-maple-oracle-bootstrapped-bc"))
    assert door_maple.random_steps == door.random_steps == 14_400
    assert door_maple.sac == door.sac and door_maple.sac.bc_weight == 5.0
    assert (door.bc_stiffness, door_maple.bc_stiffness) == (False, True)
    assert door_maple.env_options.static_stiffness == 200.0


def test_settings_parse_as_toml_and_find_their_section() -> None:
    data = apply_settings({"sac": {"hidden": 64}}, ["lr=1e-4", "env_options.budget=200",
                                                    "demo_stiffness=none",
                                                    "task_options.tool=gripper",
                                                    "terminate_on_success=true"])
    assert data == {"sac": {"hidden": 64, "lr": 1e-4}, "env_options": {
        "budget": 200, "terminate_on_success": True}, "demo_stiffness": None,
        "task_options": {"tool": "gripper"}}
    with pytest.raises(InvalidArgumentError, match="did you mean sac.bc_weight"):
        apply_settings({}, ["bc_wieght=1"])
    with pytest.raises(InvalidArgumentError, match="key=value"):
        apply_settings({}, ["lr"])
    keys = setting_keys()
    assert keys["sac.lr"] == ("float", 3e-5) and keys["env_options.budget"][0] == "int | None"
    assert "task" not in keys and len(keys) == 20 + 15 + 7 + 4 + 7


@pytest.mark.parametrize(("settings", "says"), [
    (["env_options.static_stiffness=200"], "needs method='maple'"),
    (["sac.bc_weight=1"], "needs demo_episodes > 0"),
    (["oracle_labels=0.25"], "needs sac.bc_weight > 0"),
    (["method=maple", "env_options.coupled_affordance=false"], "needs method='impedance'"),
    (["method=maple", "demo_episodes=3", "demo_stiffness=300"], "MAPLE's demonstrations"),
    (["method=maple", "adaptive=true"], "adaptive stiffness needs method='impedance'"),
])
def test_a_setting_the_method_does_not_use_is_refused(tmp_path: Path, settings: list[str],
                                                      says: str) -> None:
    args = [a for s in settings for a in ("--set", s)]
    result = runner.invoke(app, ["train", "lift", "--out", str(tmp_path / "run"), "--recipe",
                                 "paper-impedance", *args])
    assert result.exit_code == 2 and says in " ".join(result.output.split()), result.output
    assert not (tmp_path / "run").exists()


def test_the_typed_sections_check_their_values() -> None:
    with pytest.raises(InvalidArgumentError, match="'terminate_on_success' must be bool"):
        EnvOptions(terminate_on_success=1)
    assert EnvOptions(aff_penalty=3).aff_penalty == 3.0 and isinstance(
        EnvOptions(aff_penalty=3).aff_penalty, float)
    config = TrainConfig(task="lift", sac={"hidden": 64}, env_options={"budget": 90})
    assert config.sac == SACConfig(hidden=64) and config.env_options.budget == 90
    assert config.env_kwargs()["budget"] == 90 and TrainConfig.from_dict(
        json.loads(json.dumps(config.to_dict()))) == config
    # A task's own options (door's friction) reach vistiff.make; so do those of a
    # config.json written before the typed sections, where they sat at the top.
    door = TrainConfig(task="door", task_options={"options": {"friction": 0.5}})
    assert door.env_kwargs()["friction"] == 0.5
    assert TrainConfig.from_dict({"task": "door", "task_options": {"friction": 0.5}}) == door
    # A config.json of before the typed sections lists only the keys that were set.
    old = TrainConfig.from_dict({"task": "lift", "sac": {"lr": 1e-3},
                                 "env_options": {"aff_penalty": 3.0}, "task_options": {}})
    assert old.sac.hidden == 256 and asdict(old.env_options) == {
        **asdict(EnvOptions()), "aff_penalty": 3.0}


def test_resume_keeps_the_runs_configuration(tmp_path: Path) -> None:
    result = runner.invoke(app, ["train", "lift", "--out", str(tmp_path), "--resume",
                                 "--set", "sac.lr=1"])
    assert result.exit_code == 2 and "cannot change a resumed run" in result.output


def test_recipes_lists_and_shows() -> None:
    listed = runner.invoke(app, ["recipes"], env={"COLUMNS": "200"})
    assert listed.exit_code == 0 and all(name in listed.output for name in RECIPES)
    shown = runner.invoke(app, ["recipes", "paper-maple"])
    assert json.loads(shown.output)["train"]["env_options"]["static_stiffness"] == 150.0
    keys = runner.invoke(app, ["recipes", "--keys"], env={"COLUMNS": "200"})
    assert "sac.critic_layer_norm" in keys.output and "env_options.budget" in keys.output


@pytest.mark.parametrize(("args", "says"), [
    (["--demos"], "--demos needs a value"),
    (["--demos", "2.5"], "not a valid value for demo_episodes"),
    (["--preset", "huge"], "unknown preset 'huge'"),
    (["--set", "env_options.aff_penalty=nan"], "aff_penalty"),
    (["--set", "potential_shaping=inf"], "potential_shaping"),
    (["--set", "budget=-5"], "budget"),
])
def test_bad_earlier_options_and_values_are_refused_by_name(args: list[str], says: str) -> None:
    result = runner.invoke(app, ["train", "lift", "--out", "unused", *args, "--dry-run"])
    assert result.exit_code == 2 and says in " ".join(result.output.split()), result.output


def test_an_earlier_option_may_carry_its_value_after_an_equals_sign() -> None:
    # Earlier options start from the library's defaults: paper-impedance with its budget
    # set back to them is the same configuration.
    assert _dry_run("lift", "--out", "x", "--bc-weight=0.5", "--demos", "3") == _dry_run(
        "lift", "--out", "x", "--recipe", "paper-impedance",
        "--set", "steps=100000", "--set", "max_wall_s=none", "--set", "sac.bc_weight=0.5",
        "--set", "demo_episodes=3")


@pytest.mark.parametrize("name", sorted(n for n in RECIPES if "-maple150-" in n))
def test_the_paper_baseline_recipes_are_the_shipped_maple_ones_at_150(name) -> None:
    """Each task's paper's baseline differs from its shipped MAPLE recipe (the sweep's best)
    only in the fixed stiffness, robosuite OSC's default kp of 150 N/m."""
    task = name.split("-")[0]
    shipped = SHIPPED[f"{task}-maple"]
    got, want = (load_recipe(n).config(task, seed=0).to_dict() for n in (name, shipped))
    assert got["env_options"].pop("static_stiffness") == 150.0
    assert want["env_options"].pop("static_stiffness") > 150.0
    assert got == want and load_recipe(name).shipped is None


#: What each ablation recipe removes from its task's shipped impedance recipe: the key
#: of the typed configuration and the value that removes it.
ABLATIONS = {"nonadaptive": (("adaptive",), False),
             "uncoupled": (("env_options", "coupled_affordance"), False)}


@pytest.mark.parametrize("name", sorted(n for n in RECIPES
                                        if n.rsplit("-", 1)[-1] in ABLATIONS))
def test_the_ablation_recipes_are_the_shipped_impedance_ones_less_one_part(name) -> None:
    """Each ablation arm differs from its task's shipped impedance recipe in the one part
    it removes, which the shipped recipe keeps."""
    task, kind = name.split("-")[0], name.rsplit("-", 1)[-1]
    (*path, key), off = ABLATIONS[kind]
    got, want = (load_recipe(n).config(task, seed=0).to_dict()
                 for n in (name, SHIPPED[f"{task}-impedance"]))
    section_got, section_want = got, want
    for part in path:
        section_got, section_want = section_got[part], section_want[part]
    assert section_got.pop(key) is off and section_want.pop(key) is not off
    assert got == want and load_recipe(name).shipped is None


def test_every_task_has_both_ablation_recipes() -> None:
    tasks = {load_recipe(n).task for n in SHIPPED.values()}
    assert {f"{t}-oracle-bootstrapped-{k}" for t in tasks for k in ABLATIONS} <= set(RECIPES)
