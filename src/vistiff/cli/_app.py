"""The Typer applications, the console and what several commands share."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperOption

import vistiff

_display_type = TyperOption.display_type_rich


def _flag_shows_no_type(self: TyperOption, ctx: typer.Context) -> str | None:
    # Typer 0.29 writes "<bool>" after every flag, as if it took a value.
    return None if self.is_flag and self.metavar is None else _display_type(self, ctx)


TyperOption.display_type_rich = _flag_shows_no_type  # type: ignore[method-assign]

app = typer.Typer(
    help="vistiff: teach a simulated Franka Panda when to be stiff and when to be compliant.",
    no_args_is_help=True,
    add_completion=False,
)
bench_app = typer.Typer(help="Measure performance.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")
robot_app = typer.Typer(help="Talk to a robot (or its simulator).", no_args_is_help=True)
app.add_typer(robot_app, name="robot")
data_app = typer.Typer(help="Demonstration datasets: export to LeRobot / robomimic, import, "
                            "summarise (docs/data.md).", no_args_is_help=True)
app.add_typer(data_app, name="data")
runs_app = typer.Typer(help="Training runs and results records: tables, learning curves, the "
                            "success table, failed episodes, shipping a policy.",
                       no_args_is_help=True)
app.add_typer(runs_app, name="runs")
console = Console()


def unwrap_help(typer_app: typer.Typer) -> None:
    """Give every command of ``typer_app`` (and of its groups) without an explicit help
    its docstring with each paragraph on one line: Typer keeps the line breaks of every
    paragraph but the first, and they then read broken mid-sentence once rewrapped to
    the terminal."""
    for command in typer_app.registered_commands:
        if command.help is None and command.callback is not None:
            paragraphs = inspect.cleandoc(command.callback.__doc__ or "").split("\n\n")
            command.help = "\n\n".join(" ".join(p.splitlines()) for p in paragraphs)
    for group in typer_app.registered_groups:
        if group.typer_instance is not None:
            unwrap_help(group.typer_instance)


def _version(value: bool) -> None:
    if value:
        console.print(f"vistiff {vistiff.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """vistiff: variable-impedance skills on a simulated Franka Panda (MuJoCo, 1 kHz)."""


#: ``--video FILE.mp4`` of expert, play and eval.
VideoOption = Annotated[Path | None, typer.Option(
    "--video", help="Also write an MP4 (25 fps, with time, commanded stiffness and contact "
    "force drawn in) of the first episode to this file (needs vistiff\\[video]).")]


RerunOption = Annotated[str | None, typer.Option(
    "--rerun", metavar="spawn|FILE.rrd", help="Also stream the run to Rerun at 30 Hz of "
    "simulated time (or each atomic step): spawn a viewer, or write FILE.rrd (needs "
    "vistiff\\[viz]).")]


def _live_rerun(task, target: str | None, env=None, emg=None):
    """A :class:`~vistiff.viz.live.LiveRerun` of ``task`` (on ``env``'s atomic steps when
    given, else a step hook), or None without ``target``; exit 2 when it cannot start."""
    if target is None:
        return None
    from vistiff.errors import VistiffError
    from vistiff.viz.live import LiveRerun

    try:
        live = LiveRerun(task, target, emg=emg)
    except (VistiffError, ValueError, OSError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    return live.attach_env(env) if env is not None else live.attach()


WorkersOption = Annotated[int | None, typer.Option(
    help="Collect experience in N worker processes beside the learner (default: in the "
         "learner's own process). One per free core; the learner needs one too.")]


def _check_video_path(path: Path | None) -> None:
    if path is not None and path.suffix.lower() != ".mp4":
        console.print(f"[red]--video must name an .mp4 file, got {escape(str(path))}[/red]")
        raise typer.Exit(2)


def _write_video(recorder, path: Path) -> None:
    """Render and encode ``recorder``'s snapshots to ``path``; exit 1 when it cannot."""
    from vistiff.errors import VistiffError

    try:
        info = recorder.write(path, console=console)
    except (VistiffError, ValueError) as exc:
        console.print(f"[red]no video:[/red] {escape(str(exc))}")
        raise typer.Exit(1) from None
    console.print(f"video: [bold]{path}[/bold] ({info.frames} frames, {info.seconds:.1f} s, "
                  f"{info.bytes / 1e3:.0f} kB, rendered and encoded in {info.encode_s:.1f} s)")


def _finite(value: object) -> object:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, float) and value != value:
        return None
    return value


def _check_task(task: str) -> None:
    if task not in vistiff.tasks.names():
        console.print(f"[red]unknown task {task!r}[/red]; choose one of: "
                      + ", ".join(vistiff.tasks.names()))
        raise typer.Exit(2)


def _ray_or_exit() -> None:
    try:
        import ray.tune  # noqa: F401
    except ImportError:
        from vistiff.rl.ray_grid import INSTALL

        console.print("[red]--ray needs Ray Tune[/red]: " + escape(INSTALL))
        raise typer.Exit(1) from None


def _check_workers(workers: int | None) -> None:
    if workers is None:
        return
    import warnings

    from vistiff.rl.workers import check_workers

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            check_workers(workers)
        except ValueError as exc:
            console.print(f"[red]error:[/red] --{escape(str(exc))} (leave --workers out to "
                          "collect in the learner's own process)")
            raise typer.Exit(2) from None
    for w in caught:
        console.print(f"[yellow]warning:[/yellow] {escape(str(w.message))}")


def _rl_or_exit() -> None:
    try:
        import torch  # noqa: F401
    except ImportError:
        # escape(): the console's markup would swallow "[rl]" and print "pip install 'vistiff'".
        console.print("[red]training needs PyTorch[/red]: " + escape(
            "pip install 'vistiff[rl]' (on a CPU machine: pip install torch==2.13.0 first, for "
            "the CPU build)"))
        raise typer.Exit(1) from None
