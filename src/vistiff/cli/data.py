"""`vistiff data export|import|info`."""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from vistiff.cli._app import console, data_app

FORMATS = ("lerobot", "robomimic")


@contextmanager
def _warnings_shown() -> Iterator[None]:
    """Print each warning raised inside the block as one plain line (what was left out,
    unchecked or left open), not as Python's source-line report."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                console.print(f"[yellow]warning:[/yellow] {escape(str(w.message))}")


@data_app.command("export")
def data_export(
    demos: Annotated[Path, typer.Argument(help="A vistiff demo file (HDF5).")],
    out: Annotated[Path, typer.Option(help="Dataset folder (lerobot) or HDF5 file (robomimic).")],
    format_: Annotated[str, typer.Option("--format", help="lerobot (v3.0) or robomimic.")]
    = "lerobot",
    force: Annotated[bool, typer.Option(help="Replace an existing OUT.")] = False,
    salvage: Annotated[bool, typer.Option(help="Export the undamaged demonstrations of a "
                                               "damaged file, naming those left out.")]
    = False,
) -> None:
    """Export demonstrations, stiffness as its own feature (action.stiffness; robomimic:
    action_dict/stiffness). Written beside OUT and renamed when complete."""
    import time

    from vistiff.errors import VistiffError

    if format_ not in FORMATS:
        console.print(f"[red]unknown format {format_!r}[/red]; choose one of: "
                      + ", ".join(FORMATS))
        raise typer.Exit(2)
    start = time.perf_counter()
    try:
        with _warnings_shown(), console.status(f"exporting {demos} as {format_}"):
            if format_ == "lerobot":
                from vistiff.data.lerobot import export_lerobot

                res = export_lerobot(demos, out, force=force, salvage=salvage)
                n, frames = res["total_episodes"], res["total_frames"]
            else:
                from vistiff.data.robomimic import export_robomimic

                res = export_robomimic(demos, out, force=force, salvage=salvage)
                n, frames = res["demos"], res["frames"]
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    console.print(f"{n} episodes, {frames} frames → [bold]{out}[/bold] ({format_}, "
                  f"{time.perf_counter() - start:.1f} s)")


@data_app.command("import")
def data_import(
    root: Annotated[Path, typer.Argument(help="A LeRobot v3 dataset folder.")],
    out: Annotated[Path, typer.Option(help="vistiff demo file (HDF5) to write.")],
    format_: Annotated[str, typer.Option("--format", help="lerobot.")] = "lerobot",
    stiffness: Annotated[str, typer.Option(help="dataset (its action.stiffness) or "
                                                "variability (estimated across episodes).")]
    = "dataset",
    task: Annotated[str | None, typer.Option(help="Task name stored with each demo.")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing OUT.")] = False,
) -> None:
    """Read a LeRobot dataset back into a vistiff demo file (for `fit` and the skills)."""
    from vistiff.errors import VistiffError

    if format_ != "lerobot":
        console.print(f"[red]unknown format {format_!r}[/red]; import reads: lerobot")
        raise typer.Exit(2)
    from vistiff.data.lerobot import import_lerobot

    try:
        res = import_lerobot(root, out, stiffness=stiffness, task=task, force=force)
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    console.print(f"{res['episodes']} episodes, {res['frames']} frames → [bold]{out}[/bold]; "
                  f"stiffness: {stiffness}; filled: {', '.join(res['filled']) or 'nothing'}")


@data_app.command("info")
def data_info(
    path: Annotated[Path, typer.Argument(help="Demo file, robomimic file or LeRobot folder.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    salvage: Annotated[bool, typer.Option(help="Summarise the undamaged demonstrations of "
                                               "a damaged demo file.")] = False,
) -> None:
    """Episodes, duration, rates, features with units, stiffness range, completeness."""
    from vistiff.data.info import info
    from vistiff.errors import VistiffError

    try:
        with _warnings_shown():
            res = info(path, salvage=salvage)
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    if json_out:
        typer.echo(json.dumps(res, indent=2))
        return
    console.print(f"[bold]{path}[/bold] ({res['kind']}): {res['episodes']} episodes, "
                  f"{res['frames']} frames at {res['rate_hz']:g} Hz ({res['duration_s']:.1f} s); "
                  f"all complete: {res['all_complete']}")
    for key, units in res["features"].items():
        console.print(f"  {key:<23} {escape(units)}")
    if "calls" in res:  # recorded policy episodes
        usage = ", ".join(f"{n} {c}" for n, c in res["calls_per_primitive"].items() if c)
        console.print(f"  primitive calls: {res['calls']} ({usage}); mean return "
                      f"{res['mean_return']:.4g}")
    r = res["stiffness_range"]
    console.print(f"  stiffness: {r['translational_N_per_m'][0]:.0f}–"
                  f"{r['translational_N_per_m'][1]:.0f} N/m, {r['rotational_Nm_per_rad'][0]:.0f}–"
                  f"{r['rotational_Nm_per_rad'][1]:.0f} Nm/rad")


@data_app.command("view")
def data_view(
    path: Annotated[Path, typer.Argument(help="Demo file, eval --record folder, experiment "
                                              "output folder or LeRobot folder.")],
    episode: Annotated[int, typer.Option(help="Which episode (0 = the first).")] = 0,
    out: Annotated[Path | None, typer.Option(help="Rerun recording to write (.rrd); default "
                                                  "PATH's name + -<episode>.rrd.")] = None,
    spawn: Annotated[bool, typer.Option(help="Open the Rerun viewer instead of writing a "
                                             "file (needs a display).")] = False,
    force: Annotated[bool, typer.Option(help="Replace an existing OUT.")] = False,
) -> None:
    """One episode in Rerun: the scene moving, the commanded and actual TCP, the stiffness
    ellipsoid, the wrench, the primitive calls and the sEMG on one timeline (needs
    pip install 'vistiff\\[viz]'; open the file with `rerun FILE.rrd`)."""
    from vistiff.errors import VistiffError
    from vistiff.viz import files

    if out is None and not spawn:
        out = Path(f"{path.stem if path.is_file() else path.name}-{episode}.rrd")
    if out is not None and out.exists() and not force:
        console.print(f"[red]error:[/red] {escape(str(out))} exists; pass --force to replace it")
        raise typer.Exit(2)
    try:
        with _warnings_shown():
            chosen = files.pick(files.load_episodes(path), episode, path)
            stats = files.write_recording(chosen, None if spawn else out, spawn, str(path))
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    scene = {"moving": "the scene moving (recorded joint positions)",
             "static": "the scene at its start (this file has no joint positions)",
             "none": "no scene (a task vistiff does not know)"}[stats["scene"]]
    where = "the viewer" if spawn else f"[bold]{out}[/bold] ({stats['bytes'] / 1e6:.2f} MB)"
    console.print(f"{chosen.name}: {stats['steps']} steps, {stats['geoms']} geoms, {scene} → "
                  f"{where} in {stats['seconds']:.2f} s")
    from vistiff.robot.panda import MESHES_ENV, meshes_on

    if stats["scene"] != "none" and not meshes_on():
        console.print(f"the arm is drawn as its collision capsules; {MESHES_ENV}=1 draws the "
                      "Panda's meshes")
