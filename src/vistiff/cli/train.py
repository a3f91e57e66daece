"""`vistiff train` and `vistiff eval`: the HRL learner."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from vistiff.cli._app import (
    RerunOption,
    VideoOption,
    WorkersOption,
    _check_video_path,
    _check_workers,
    _finite,
    _live_rerun,
    _rl_or_exit,
    _write_video,
    app,
    console,
)
from vistiff.cli._metrics import metrics_table

_RUN, _RECIPE, _BUDGET = "Run folder", "What it trains", "Budget"
#: Notes (the recipe, translated options) go to stderr, so that --dry-run's JSON is clean.
notes = Console(stderr=True, highlight=False)


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def train(
    ctx: typer.Context,
    task: Annotated[str, typer.Argument(help="lift, door, push or wipe.")],
    out: Annotated[Path, typer.Option(
        help="Run folder: config, checkpoint, logs, metrics.json, policy.npz.",
        rich_help_panel=_RUN)],
    recipe: Annotated[str | None, typer.Option(
        metavar="NAME|FILE", rich_help_panel=_RECIPE,
        help="A shipped recipe or a TOML file (`vistiff recipes` lists them). Default: "
             "the recipe of vistiff's pretrained TASK-METHOD policy, which imitates the "
             "scripted oracle; paper-impedance learns from reward alone.")] = None,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", metavar="KEY=VALUE", rich_help_panel=_RECIPE,
        help="Override one setting of the recipe, e.g. sac.lr=3e-4 or demo_episodes=0; "
             "repeatable (`vistiff recipes --keys` lists the keys).")] = None,
    method: Annotated[str | None, typer.Option(
        rich_help_panel=_RECIPE, help="impedance (stiffness in the action, HRL paper) or "
                                      "maple (static stiffness). Default: the recipe's.")]
    = None,
    seed: Annotated[int | None, typer.Option(
        min=0, rich_help_panel=_RECIPE, help="Default: the configuration's.")] = None,
    steps: Annotated[int | None, typer.Option(
        min=1, rich_help_panel=_BUDGET,
        help="Atomic steps (50 ms each); the run stops at the first episode end past "
             "them. Default: the recipe's; with --resume, a new total.")] = None,
    max_wall_s: Annotated[float | None, typer.Option(
        min=0.0, rich_help_panel=_BUDGET,
        help="Also stop past this wall-clock time, s over all resumes.")] = None,
    workers: WorkersOption = None,
    resume: Annotated[bool, typer.Option(
        "--resume", rich_help_panel=_RUN,
        help="Continue the run in OUT from its checkpoint.")] = False,
    force: Annotated[bool, typer.Option("--force", rich_help_panel=_RUN,
                                        help="Overwrite an existing run folder.")] = False,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", rich_help_panel=_RUN,
        help="Print the configuration as JSON and exit; nothing is written.")] = False,
) -> None:
    """Train hybrid SAC over impedance primitives (or MAPLE's static ones) on TASK.

    Steps count atomic steps (50 ms of the 1 kHz controller each), as in MAPLE.
    Evaluation uses the deterministic policy on seeds 10000, 10001, ...; checkpoints
    are written at episode ends, so --resume continues exactly (bit for bit without
    --workers). The options of earlier versions (--demos, --preset, --bc-weight, ...)
    still work: each is translated to its --set and the translation is printed.
    """
    from vistiff.errors import VistiffError

    try:
        if resume:
            _check_resume(out, task, recipe, settings, method, dry_run, ctx.args)
            config = None
        else:
            config = _config(task, recipe, _legacy_settings(ctx.args), settings or [],
                             method, seed, steps, max_wall_s, workers)
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    if dry_run:
        typer.echo(json.dumps(config.to_dict(), indent=2))
        return
    _run(task, out, config, resume, force, steps, max_wall_s)


def _run(task: str, out: Path, config, resume: bool, force: bool, steps: int | None,
         max_wall_s: float | None) -> None:
    """Train (or resume) and print where the run stopped."""
    _rl_or_exit()
    if config is not None:
        _check_workers(config.workers or None)
    from vistiff.errors import VistiffError
    from vistiff.rl.train import train as run_training

    try:
        res = run_training(out, config, resume=resume, force=force,
                           steps=steps if resume else None,  # None keeps the run's total
                           max_wall_s=max_wall_s if resume else None)
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        console.print(f"interrupted; continue with: vistiff train {task} --out {out} --resume")
        raise typer.Exit(130) from None
    from vistiff.rl.runlog import read_run_config

    console.print(f"{task} ({read_run_config(out).method}): success "
                  f"{100 * res['success_rate']:.0f} % after "
                  f"{res['atomic_steps']} atomic steps (runs stop at the first episode end "
                  f"past their budget), {res['wall_s']:.0f} s; run in [bold]{out}[/bold]")


def _config(task: str, recipe: str | None, legacy: list[str], settings: list[str],
            method: str | None, seed: int | None, steps: int | None, max_wall_s: float | None,
            workers: int | None):
    """The configuration of a new run: the recipe, then the earlier versions' options,
    then --set, then the named options. With earlier options and no --recipe, the
    recipe is the library's defaults, as those options assumed."""
    from vistiff.errors import InvalidArgumentError
    from vistiff.rl.config import METHODS
    from vistiff.rl.recipes import DEFAULTS, default_recipe, load_recipe
    from vistiff.rl.spec import TASKS

    for name, value, allowed in (("task", task, TASKS), ("--method", method, METHODS)):
        if value is not None and value not in allowed:
            raise InvalidArgumentError(f"{name} must be one of {', '.join(allowed)}, got "
                                       f"{value!r}")
    if recipe is not None:
        chosen = load_recipe(recipe)
    else:
        chosen = DEFAULTS if legacy else default_recipe(task, method or "impedance")
    settings = [*legacy, *settings]
    explicit = {k: v for k, v in (("method", method), ("seed", seed), ("steps", steps),
                                  ("max_wall_s", max_wall_s), ("workers", workers))
                if v is not None}
    config = chosen.config(task, settings=settings, **explicit)
    notes.print(f"recipe [bold]{escape(chosen.name)}[/bold]: {escape(chosen.description)}; "
                f"imitates {escape(chosen.imitates)}")
    return config


def _check_resume(out: Path, task: str, recipe: str | None, settings: list[str] | None,
                  method: str | None, dry_run: bool, extra: list[str]) -> None:
    """A resumed run keeps its configuration: only --steps and --max-wall-s extend it."""
    from vistiff.errors import InvalidArgumentError
    from vistiff.rl.runlog import read_run_config

    given = [name for name, v in (("--recipe", recipe), ("--set", settings),
                                  ("--method", method), ("--dry-run", dry_run or None))
             if v]
    legacy = [t for t in extra if t.startswith("--")]
    if given or legacy:
        raise InvalidArgumentError(f"{', '.join(given + legacy)} cannot change a resumed run; "
                                   "--resume keeps the run's config.json (only --steps and "
                                   "--max-wall-s extend it)")
    run = read_run_config(out)
    if run.task != task:
        raise InvalidArgumentError(f"TASK is {task!r}, but {out} holds a {run.task!r} run; "
                                   f"resume it with: vistiff train {run.task} --out {out} "
                                   "--resume")


#: Options of earlier versions of `vistiff train` whose names differ from their fields:
#: each gives the ``--set`` key, and a function of its value (flags: a bool).
_RENAMED: dict[str, tuple[str, Any]] = {
    "demos": ("demo_episodes", int),
    "minutes": ("max_wall_s", lambda v: 60.0 * float(v)),
    "uncoupled": ("env_options.coupled_affordance", lambda v: not v),
    "coupled": ("env_options.coupled_affordance", bool),
}
#: Those of them that take a value.
_VALUED = ("demos", "minutes", "preset")


def _legacy_settings(args: list[str]) -> list[str]:
    """``--set`` strings for the earlier options in ``args`` (``--name value``,
    ``--name=value``, ``--flag``, ``--no-flag``, ``--preset NAME``); each translation is
    printed."""
    out: list[str] = []
    tokens = list(args)
    while tokens:
        token = tokens.pop(0)
        name, value = _legacy_option(token, tokens)
        these = _translate(token, name, value)
        shown = token if "=" in token or value in ("true", "false") else f"{token} {value}"
        notes.print(f"note: {shown} is " + " ".join(f"--set {t}" for t in these) + " now")
        out += these
    return out


def _legacy_option(token: str, rest: list[str]) -> tuple[str, str]:
    """The field-like name and the value of one earlier option, its value taken from
    ``rest`` when it follows; a flag's value is "true" or "false"."""
    from vistiff.errors import InvalidArgumentError

    if not token.startswith("--"):
        raise InvalidArgumentError(f"unexpected argument {token!r}; see vistiff train --help")
    name, eq, value = token[2:].replace("-", "_").partition("=")
    if eq:
        return name, value
    if name.startswith("no_"):
        return name[3:], "false"
    if rest and not rest[0].startswith("--"):
        return name, rest.pop(0)
    if name in _VALUED:
        raise InvalidArgumentError(f"{token} needs a value, e.g. {token} 100")
    return name, "true"


def _translate(token: str, name: str, value: str) -> list[str]:
    """The ``--set`` strings of one earlier option."""
    from vistiff.errors import InvalidArgumentError
    from vistiff.rl.config import SAC_PRESETS

    if name == "preset":
        if value not in SAC_PRESETS:
            raise InvalidArgumentError(f"unknown preset {value!r} ({token}); choose one of "
                                       f"{', '.join(SAC_PRESETS)}")
        return [f"sac.{k}={str(v).lower()}" for k, v in SAC_PRESETS[value].items()]
    if name not in _RENAMED:
        return [f"{name}={value}"]
    key, convert = _RENAMED[name]
    try:
        parsed = convert(value == "true" if value in ("true", "false") else value)
    except ValueError:
        raise InvalidArgumentError(f"{token} {value!r} is not a valid value for {key}") from None
    return [f"{key}={str(parsed).lower() if isinstance(parsed, bool) else parsed}"]


@app.command()
def recipes(
    name: Annotated[str | None, typer.Argument(
        metavar="[NAME|FILE]", help="Show this recipe's settings (resolved through its "
                                    "base) instead of the list.")] = None,
    keys: Annotated[bool, typer.Option("--keys", help="List every key a recipe or --set "
                                                      "may set, with its type and default.")]
    = False,
) -> None:
    """List the training recipes that ship with vistiff, or show one."""
    from vistiff.errors import VistiffError
    from vistiff.rl.config import setting_keys
    from vistiff.rl.recipes import RECIPES, load_recipe

    if keys:
        table = Table("key", "type", "default")
        for key, (kind, default) in setting_keys().items():
            table.add_row(key, kind, repr(default))
        console.print(table)
        return
    try:
        shown = [load_recipe(r) for r in ([name] if name else RECIPES)]
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    if name:
        typer.echo(json.dumps({"name": shown[0].name, "description": shown[0].description,
                               "imitates": shown[0].imitates, "task": shown[0].task,
                               "shipped": shown[0].shipped, "train": shown[0].train},
                              indent=2))
        return
    table = Table("recipe", "task", "imitates", title="vistiff train TASK --recipe NAME")
    for r in shown:
        table.add_row(r.name, r.task or "any", r.imitates)
    console.print(table)


@app.command("eval")
def eval_run(
    run: Annotated[Path | None, typer.Argument(
        help="A run folder written by `vistiff train`, or its policy.npz.")] = None,
    pretrained: Annotated[str | None, typer.Option(
        "--pretrained", metavar="TASK",
        help="Evaluate the policy shipped with vistiff for TASK instead of a run.")] = None,
    method: Annotated[str, typer.Option(help="With --pretrained: impedance or maple.")]
    = "impedance",
    episodes: Annotated[int, typer.Option(min=1, help="Evaluation episodes.")] = 20,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the first episode.")] = 10_000,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    video: VideoOption = None,
    record: Annotated[Path | None, typer.Option(
        "--record", help="Also save every evaluation episode (per atomic step: TCP state, "
        "wrench, commanded pose, stiffness and gripper, primitive, call index, reward; per "
        "call: primitive and parameters) as demos to DIR/episodes.h5, for `vistiff data "
        "export|info`; the figures go to DIR/eval.json.")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing DIR/episodes.h5.")] = False,
    disturb: Annotated[str | None, typer.Option(
        "--disturb", metavar="KIND", help="Disturb every episode once, inside a random "
        "primitive call: object-shift (1-3 cm), arm-push (10-30 N for 0.2 s) or obstacle "
        "(a 4 cm box in the arm's path); adds the forces while it acts.")] = None,
    disturb_range: Annotated[str | None, typer.Option(
        "--disturb-range", metavar="LOW:HIGH", help="With --disturb: the magnitude range "
        "(m for object-shift within 0.01:0.03 and obstacle's half-side within 0.01:0.04, "
        "N for arm-push within 1:60).")] = None,
    disturb_seed: Annotated[int, typer.Option(
        min=0, help="With --disturb: seed of the disturbances' stream.")] = 0,
    plant: Annotated[list[str] | None, typer.Option(
        "--plant", metavar="FIELD=VALUE", show_default=False,
        help="Evaluate on a plant that is not the model (repeat per field): mass_scale, "
        "payload_kg, joint_friction_nm, ft_noise_n, ft_bias_n (one value, or 3 or 7 "
        "comma-separated), latency_steps; see PlantMismatch.")] = None,
    rerun: RerunOption = None,
) -> None:
    """Evaluate a trained policy's deterministic actions (a run, or --pretrained TASK):
    success rate, return, primitive usage, mean stiffness, contact force and controller
    energy, and the force metrics of compliance (impact, unintended contact, object force
    beyond need), optionally under a disturbance."""
    _check_video_path(video)
    if (run is None) == (pretrained is None):
        _exit_with("give either RUN or --pretrained TASK")
    from vistiff.rl.disturb import disturbed_env, from_options

    try:  # bad options are named before the PyTorch check: they need no torch to judge
        disturbance = from_options(disturb, disturb_range, disturb_seed)
    except ValueError as exc:
        _exit_with(str(exc))
    if disturbance is not None and record is not None:
        _exit_with("--disturb and --record do not go together yet")
    episodes_file = None if record is None else record / "episodes.h5"
    if episodes_file is not None and episodes_file.exists() and not force:
        _exit_with(f"{episodes_file} exists; pass --force to replace it")
    _rl_or_exit()
    from vistiff.backends.policy import policy_env

    try:
        mismatch = _plant(plant or [])
    except ValueError as exc:
        _exit_with(str(exc))
    settings, agent, run = _policy(run, pretrained, method)
    on_plant = {} if mismatch is None else {"plant": mismatch}  # the obstacle twin's too
    env = disturbed_env(policy_env(settings, plant=mismatch), disturbance,
                        **settings["task_options"], **on_plant)
    policy = lambda o: agent.act(o, deterministic=True)  # noqa: E731
    if video is not None:
        _film(env, policy, seed, video)
    live = _live_rerun(env.task, rerun, env=env)
    try:
        res = _evaluate_or_record(env, policy, episodes, seed, disturbance, episodes_file,
                                  force, settings, run)
    finally:
        if live is not None:
            live.close()
    res.pop("episodes")
    if episodes_file is not None:
        (episodes_file.parent / "eval.json").write_text(json.dumps(_finite(res), indent=2))
    if json_out:
        typer.echo(json.dumps(_finite(res), indent=2))
        return
    if episodes_file is not None:
        console.print(f"episodes: [bold]{escape(str(episodes_file))}[/bold] ({episodes}; "
                      f"`vistiff data export {escape(str(episodes_file))} --format lerobot`)")
    console.print(_eval_table(res, f"{settings['task']} ({settings['method']}), mean over "
                                   f"{episodes} episodes from seed {seed}"))


def _evaluate_or_record(env, policy, episodes: int, seed: int, disturbance, episodes_file,
                        force: bool, settings: dict, run) -> dict:
    """:func:`~vistiff.rl.evaluate.evaluate`, or with ``episodes_file`` the same recorded."""
    if episodes_file is None:
        from vistiff.rl.evaluate import evaluate

        return evaluate(env, policy, episodes, seed=seed, disturbance=disturbance)
    from vistiff.rl.record import record_evaluation

    return record_evaluation(env, policy, episodes, seed, episodes_file, force=force,
                             device=f"policy:{settings['method']}", attrs={"run": str(run)})


def _plant(fields: list[str]):
    """``--plant FIELD=VALUE`` options as a PlantMismatch (None for none)."""
    if not fields:
        return None
    from dataclasses import fields as dataclass_fields

    from vistiff.errors import InvalidArgumentError
    from vistiff.tasks.mismatch import PlantMismatch

    known = [f.name for f in dataclass_fields(PlantMismatch) if not f.name.startswith("_")]
    given: dict[str, Any] = {}
    for item in fields:
        key, sep, value = item.partition("=")
        if not sep or key not in known:
            raise InvalidArgumentError(f"--plant {item!r}: give FIELD=VALUE with FIELD one "
                                       f"of {known}")
        try:
            numbers = [float(v) for v in value.split(",")]
        except ValueError:
            raise InvalidArgumentError(f"--plant {item!r}: VALUE must be numbers, "
                                       "comma-separated") from None
        if key in ("latency_steps", "seed"):
            if len(numbers) != 1 or not numbers[0].is_integer():
                raise InvalidArgumentError(f"--plant {item!r}: {key} is a whole number")
            given[key] = int(numbers[0])
        else:
            given[key] = numbers[0] if len(numbers) == 1 else tuple(numbers)
    return PlantMismatch(**given)


def _exit_with(message: str) -> NoReturn:
    console.print(f"[red]error:[/red] {escape(message)}")
    raise typer.Exit(2)


def _policy(run: Path | None, pretrained: str | None, method: str) -> tuple[dict, Any, Path]:
    """The settings and actor of a run, a policy file or a shipped policy, and its path."""
    from vistiff.backends.policy import load_policy
    from vistiff.errors import VistiffError
    from vistiff.rl.pretrained import pretrained_policy

    try:
        source = pretrained_policy(pretrained, method) if pretrained is not None else run
        assert source is not None  # eval_run checked that one of the two is given
        settings, agent = load_policy(source)
    except (ValueError, VistiffError, OSError) as exc:
        _exit_with(str(exc))
    return settings, agent, source


def _film(env, policy, seed: int, video: Path) -> None:
    """Write one evaluation episode from ``seed`` to ``video``."""
    from vistiff.rl.evaluate import run_episode
    from vistiff.video import VideoRecorder

    recorder = VideoRecorder(env.task)
    with recorder:
        run_episode(env, policy, seed)
    _write_video(recorder, video)


def _eval_table(res: dict, title: str) -> Table:
    """The evaluation's figures with their units, then the primitives' usage."""
    from vistiff.rl.evaluate import DISTURBED_KEYS, FORCE_KEYS

    keys = ("success_rate", "mean_return", "mean_stiffness", "peak_force", "mean_force",
            "controller_energy", "mean_calls", *FORCE_KEYS, "disturbed_rate", *DISTURBED_KEYS)
    table = metrics_table(title, {k: float(res[k]) for k in keys if k in res})
    for name, share in res["primitive_usage"].items():
        table.add_row(escape(f"usage: {name} [%]"), f"{100 * share:.0f}")
    return table
