"""`vistiff tasks` and `vistiff expert`."""

from __future__ import annotations

import json
from contextlib import nullcontext
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

import vistiff
from vistiff.cli._app import (
    VideoOption,
    _check_task,
    _check_video_path,
    _finite,
    _write_video,
    app,
    console,
)
from vistiff.cli._metrics import metrics_table


@app.command()
def tasks() -> None:
    """List the registered tasks with a one-line description."""
    table = Table(title="vistiff tasks: vistiff.make(name), gymnasium.make('vistiff/<Name>-v0')")
    table.add_column("name")
    table.add_column("tool")
    table.add_column("description")
    for name in vistiff.tasks.names():
        cls = vistiff.tasks.registry.task_class(name)
        table.add_row(name, cls.tool, cls.description)
    console.print(table)


@app.command()
def expert(
    task: Annotated[str, typer.Argument(help="Task name, see `vistiff tasks`.")],
    episodes: Annotated[int, typer.Option(min=1, help="Randomised episodes.")] = 20,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the first episode.")] = 0,
    primitives: Annotated[bool, typer.Option(
        "--primitives", help="Run the primitive oracle instead: scripted primitives and "
        "parameters from the privileged object state, through the same primitive "
        "environment a learner uses (lift, door, push, wipe).")] = False,
    method: Annotated[str | None, typer.Option(
        help="With --primitives: impedance (stiffness in the action, the default) or "
             "maple (static).")] = None,
    stiffness: Annotated[float | None, typer.Option(
        help="With --primitives: the oracle's stiffness, N/m (impedance: what it "
             "commands, default the top of the task's range; maple: the static "
             "stiffness, default make_env's).")] = None,
    noise: Annotated[float, typer.Option(
        min=0.0, help="With --primitives: std of the noise on the oracle's motion "
                      "parameters, in [-1, 1] action units (what --demo-noise of "
                      "`vistiff train` plays).")] = 0.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    video: VideoOption = None,
) -> None:
    """Run TASK's scripted expert (or, with --primitives, its primitive oracle) over
    randomised episodes: success rate and mean metrics. --video films the scripted
    expert's first episode (seed SEED)."""
    _check_task(task)
    _check_video_path(video)
    if video is not None and primitives:
        console.print("[red]--video films the scripted expert; leave out --primitives[/red]")
        raise typer.Exit(2)
    if not primitives:
        _refuse_oracle_options(method=method, stiffness=stiffness, noise=noise or None)
    method = method or "impedance"
    if video is not None:
        _film_expert(task, seed, video)
    if primitives:
        result = _oracle(task, method, episodes, seed, stiffness, noise, json_out)
    else:
        result = _scripted_expert(task, episodes, seed, json_out)
    if json_out:
        typer.echo(json.dumps(_finite(result), indent=2))
        return
    kind = f"primitive oracle ({method})" if primitives else "scripted expert"
    values = result if primitives else {"success_rate": result["success_rate"],
                                        **result["metrics"]}
    console.print(metrics_table(f"{task}: {kind}, mean over {episodes} episodes from seed "
                                f"{seed}", values))


def _refuse_oracle_options(**given: object) -> None:
    """Exit 2 naming the first option given that only the primitive oracle reads: the
    scripted expert would ignore it and the user would misread the figures."""
    for name, value in given.items():
        if value is not None:
            console.print(f"[red]--{name} {value} sets the primitive oracle; add "
                          "--primitives (the scripted expert has no such setting)[/red]")
            raise typer.Exit(2)


def _film_expert(task: str, seed: int, path: Path) -> None:
    """Film one episode of TASK's scripted expert from ``seed`` to ``path``."""
    from vistiff.tasks.expert import run_policy
    from vistiff.video import VideoRecorder

    t = vistiff.make(task, seed=seed)
    recorder = VideoRecorder(t)
    with recorder, console.status(f"{task}: filming the expert's episode (seed {seed})"):
        run_policy(t, t.expert())
    _write_video(recorder, path)


def _scripted_expert(task: str, episodes: int, seed: int, quiet: bool) -> dict:
    from rich.progress import Progress

    from vistiff.tasks.expert import evaluate

    with Progress(disable=quiet, transient=True, console=console) as progress:
        bar = progress.add_task(f"{task}: expert episodes", total=episodes)
        return evaluate(task, episodes, seed, on_episode=lambda i, m: progress.advance(bar))


def _oracle(task: str, method: str, episodes: int, seed: int, stiffness: float | None,
            noise: float, quiet: bool) -> dict:
    from vistiff.errors import VistiffError
    from vistiff.rl.oracle import evaluate_oracle

    try:
        with console.status(f"{task}: primitive oracle, {episodes} episodes",
                            spinner="dots") if not quiet else nullcontext():
            if method == "maple" and stiffness is not None:
                # MAPLE's stiffness is the environment's, not the oracle's action.
                return evaluate_oracle(task, method=method, episodes=episodes, seed=seed,
                                       noise=noise, static_stiffness=stiffness)
            return evaluate_oracle(task, method=method, episodes=episodes, seed=seed,
                                   stiffness=stiffness, noise=noise)
    except (VistiffError, ValueError) as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(2) from None
