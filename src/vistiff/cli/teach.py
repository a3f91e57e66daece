"""`vistiff teach`: record a demonstration."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

import vistiff
from vistiff.cli._app import _check_task, app, console
from vistiff.cli._viewer import _open_viewer, _paced, _require_display, _ViewerClosed

DEVICES = ("keyboard", "spacemouse", "gamepad")


@app.command()
def teach(
    task: Annotated[str, typer.Argument(help="Task name, see `vistiff tasks`.")],
    device: Annotated[str, typer.Option(help=f"Input device: {', '.join(DEVICES)}.")]
    = "keyboard",
    out: Annotated[Path, typer.Option(help="HDF5 file the demonstration is appended to.")]
    = Path("demos.h5"),
    seconds: Annotated[float, typer.Option(min=1.0, help="Length of the demonstration, s.")]
    = 30.0,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the scene.")] = 0,
) -> None:
    """Teleoperate TASK in the viewer and record a demonstration (motion + stiffness).

    keyboard: arrows and PgUp/PgDn move the target (5 mm per press), +/- set the
    stiffness channel (0.25 V per press); the keys and the stiffness are on screen; Ctrl+Q
    closes the viewer and ends the demonstration early.
    spacemouse / gamepad need their optional packages (pip install 'vistiff\\[devices]').
    """
    _check_task(task)
    if device not in DEVICES:
        console.print(f"[red]unknown device {device!r}[/red]; choose one of: "
                      + ", ".join(DEVICES))
        raise typer.Exit(2)
    from vistiff.data import DemoRecorder
    from vistiff.teach import (
        DeviceUnavailableError,
        GamepadDevice,
        KeyboardDevice,
        SpaceMouseDevice,
        TeleopLoop,
    )

    try:
        dev = {"keyboard": KeyboardDevice, "spacemouse": SpaceMouseDevice,
               "gamepad": GamepadDevice}[device]()
    except DeviceUnavailableError as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(1) from exc
    _require_display("teach")
    t = vistiff.make(task, seed=seed)
    loop = TeleopLoop(t, dev, recorder=DemoRecorder(out), record_every=10)
    callback = dev.key_callback if isinstance(dev, KeyboardDevice) else None
    from vistiff.teach.overlay import LiveOverlay, teach_overlay

    with _open_viewer(t, key_callback=callback) as viewer:
        overlay = LiveOverlay(viewer)

        def started() -> None:
            console.print(f"recording {seconds:g} s of {task} with the {device} (keys, "
                          "stiffness and force on screen)")

        def draw(task_) -> None:
            if not viewer.is_running():
                raise _ViewerClosed(task_.time)
            overlay.show(teach_overlay(task_, dev, task_.time, seconds))

        try:
            loop.run(seconds, on_tick=_paced(viewer, draw, started))
        except _ViewerClosed as closed:
            console.print(f"viewer closed after {closed.args[0]:.1f} s: the demonstration is "
                          f"kept in [bold]{out}[/bold], marked incomplete")
            return
    console.print(f"demonstration appended to [bold]{out}[/bold]")
