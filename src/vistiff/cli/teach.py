"""`vistiff teach`: record a demonstration."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.markup import escape

import vistiff
from vistiff.cli import _emg
from vistiff.cli._app import RerunOption, _check_task, _live_rerun, app, console
from vistiff.cli._viewer import _open_viewer, _paced, _require_display, _ViewerClosed
from vistiff.errors import StreamLostError, VistiffError

DEVICES = ("keyboard", "spacemouse", "gamepad", "scripted", "tracker")
STIFFNESS = ("channel", "emg")
SCRIPTED_TASKS = ("cut",)


@app.command()
def teach(
    task: Annotated[str, typer.Argument(help="Task name, see `vistiff tasks`.")],
    device: Annotated[str, typer.Option(help=f"Input device: {', '.join(DEVICES)} (the "
                                        "teacher path of the cut experiment, cut only).")]
    = "keyboard",
    out: Annotated[Path, typer.Option(help="HDF5 file the demonstration is appended to.")]
    = Path("demos.h5"),
    seconds: Annotated[float, typer.Option(min=1.0, help="Length of the demonstration, s.")]
    = 30.0,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the scene.")] = 0,
    stiffness: Annotated[str, typer.Option(help="Stiffness source: channel (the device's "
                                           "own) or emg (your muscles, live).")] = "channel",
    emg: Annotated[str | None, typer.Option(help="With --stiffness emg: lsl:TYPE (an LSL "
                                            "outlet) or file:PATH (a recording replayed at "
                                            "real time).")] = None,
    emg_channels: Annotated[str, typer.Option(help="The muscles, in the stream's channel "
                                              "order (an antagonist pair).")]
    = "flexor,extensor",
    calibration: Annotated[Path | None, typer.Option(help="Reuse this calibration instead "
                                                     "of calibrating now.")] = None,
    rest_s: Annotated[float, typer.Option(min=0.2, help="Calibration: seconds of rest.")]
    = 5.0,
    mvc_s: Annotated[float, typer.Option(min=0.2, help="Calibration: seconds of each "
                                         "maximal contraction.")] = 3.0,
    k_min: Annotated[float, typer.Option(min=0.0, help="Stiffness at rest, N/m.")] = 300.0,
    k_max: Annotated[float, typer.Option(min=0.0, help="Stiffness at full activation, N/m.")]
    = 2500.0,
    emg_timeout: Annotated[float, typer.Option(min=0.1, help="Seconds to wait for the LSL "
                                               "outlet.")] = 5.0,
    tracker: Annotated[str | None, typer.Option(help="With --device tracker: the hand's "
                                                "poses, udp:PORT (docs/robot.md's format, "
                                                "object 'hand') or file:PATH (JSONL).")]
    = None,
    motion: Annotated[Path | None, typer.Option(
        help="With --device tracker: reuse this motion calibration instead of the strokes.")]
    = None,
    headless: Annotated[bool, typer.Option("--headless", help="No viewer: real time, the "
                                           "state printed every second (not with the "
                                           "keyboard).")] = False,
    rerun: RerunOption = None,
) -> None:
    """Teleoperate TASK and record a demonstration (motion + stiffness).

    keyboard: arrows and PgUp/PgDn move the target (5 mm per press), +/- set the
    stiffness channel (0.25 V per press); the keys and the stiffness are on screen; Ctrl+Q
    closes the viewer and ends the demonstration early.
    spacemouse / gamepad need their optional packages (pip install 'vistiff\\[devices]').

    --stiffness emg: the stiffness follows your muscles (sEMG paper): rest, then a maximal
    contraction per muscle calibrate the channel (saved beside OUT), then the antagonist
    activation a in [0, 1] sets K = k_min + a (k_max - k_min). Needs pip install
    'vistiff\\[emg]' for LSL.
    """
    _check_options(task, device, stiffness, emg, headless, k_min, k_max)
    if (device == "tracker") != (tracker is not None):
        console.print("[red]--device tracker and --tracker udp:PORT|file:PATH go together[/red]")
        raise typer.Exit(2)
    t = vistiff.make(task, seed=seed)
    try:
        if device == "tracker":
            dev, interface = _tracked_hand(tracker, motion, out), None
        else:
            dev, interface = _device(device, t, seed, k_min, k_max)
        if stiffness == "emg":
            dev = _with_emg(dev, emg, emg_channels, calibration, out, rest_s, mvc_s, k_min,
                            k_max, emg_timeout)
            from vistiff.teach.emg_live import emg_interface

            interface = emg_interface(k_min, k_max)
    except VistiffError as exc:
        raise _emg.fail(exc) from exc
    from vistiff.data import DemoRecorder
    from vistiff.teach import TeleopLoop

    loop = TeleopLoop(t, dev, interface, recorder=DemoRecorder(out), record_every=10)
    live = _live_rerun(t, rerun, emg=getattr(dev, "emg", None))
    try:
        (_run_headless if headless else _run_viewer)(loop, t, dev, task, seconds, out)
    except StreamLostError as exc:
        console.print(f"[red]{escape(str(exc))}[/red]: the demonstration ended after "
                      f"{t.time:.1f} s and is kept in [bold]{out}[/bold], marked incomplete")
    finally:
        if live is not None:
            live.close()
    _closing(dev, out)


def _check_options(task: str, device: str, stiffness: str, emg: str | None, headless: bool,
                   k_min: float, k_max: float) -> None:
    _check_task(task)
    problems = []
    if device not in DEVICES:
        problems.append(f"unknown device {device!r}; choose one of: {', '.join(DEVICES)}")
    if device == "scripted" and task not in SCRIPTED_TASKS:
        problems.append(f"--device scripted follows a teacher path, which exists for "
                        f"{', '.join(SCRIPTED_TASKS)}, not {task!r}")
    if stiffness not in STIFFNESS:
        problems.append(f"unknown --stiffness {stiffness!r}; choose one of: "
                        f"{', '.join(STIFFNESS)}")
    if stiffness == "emg" and not emg:
        problems.append("--stiffness emg needs --emg lsl:TYPE or --emg file:PATH")
    if headless and device == "keyboard":
        problems.append("--headless has no window to read keys from: use --device "
                        "spacemouse, gamepad or scripted")
    if k_min > k_max:
        problems.append(f"--k-min ({k_min:g}) must not exceed --k-max ({k_max:g})")
    if problems:
        for p in problems:
            console.print(f"[red]{escape(p)}[/red]")
        raise typer.Exit(2)


def _device(device: str, task, seed: int, k_min: float, k_max: float):
    """The input device and the stiffness interface its channel needs (None: default)."""
    from vistiff.teach import (
        DeviceUnavailableError,
        GamepadDevice,
        KeyboardDevice,
        SpaceMouseDevice,
        VirtualTutor,
    )

    if device == "scripted":
        from vistiff.experiments.cut import cut_path
        from vistiff.teach.emg_live import emg_interface

        interface = emg_interface(k_min, k_max)
        return VirtualTutor(cut_path(task), interface, np.random.default_rng(seed)), interface
    try:
        return {"keyboard": KeyboardDevice, "spacemouse": SpaceMouseDevice,
                "gamepad": GamepadDevice}[device](), None
    except DeviceUnavailableError as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(1) from exc


def _tracked_hand(spec: str, reuse: Path | None, out: Path):
    """The tracked-hand device: its pose stream and the paper's motion calibration (reused,
    or from two strokes along the robot's x and y, saved beside OUT)."""
    from vistiff.signals.poses import RecordedObjectSource, UDPObjectSource
    from vistiff.teach.tracked_hand import (
        TrackedHandDevice,
        load_motion,
        record_stroke,
        save_motion,
        stroke_calibration,
    )

    kind, _, arg = spec.partition(":")
    if kind == "udp" and arg.isdigit():
        source = UDPObjectSource(int(arg))
    elif kind == "file" and arg:
        source = RecordedObjectSource(arg)
    else:
        from vistiff.errors import InvalidArgumentError

        raise InvalidArgumentError(f"--tracker must be udp:PORT or file:PATH, got {spec!r}")
    if reuse is not None:
        cal = load_motion(reuse)
    else:
        strokes = {}
        for axis in ("x", "y"):
            console.print(f"[bold]motion calibration: move your hand 10-20 cm along the "
                          f"robot's +{axis} within 3 s, now[/bold]")
            strokes[axis] = record_stroke(source, 3.0)
        cal = stroke_calibration(strokes)
        save_motion(cal, out.with_suffix(".motion.json"))
        console.print(f"motion calibration saved to {out.with_suffix('.motion.json')}")
    return TrackedHandDevice(source, cal)


def _with_emg(dev, spec, channels, reuse, out, rest_s, mvc_s, k_min, k_max, timeout):
    """``dev`` with its stiffness channel from the live sEMG: source, calibration, chain."""
    from vistiff.teach.emg_live import EMGStiffnessDevice, LiveEMG

    names = _emg.parse_channels(channels)
    source = _emg.open_source(spec, names, timeout)
    console.print(f"sEMG from {source.name} ({source.channels} channels at {source.fs:g} Hz)")
    cal = _emg.calibration(source, names, reuse, out.with_suffix(".calibration.json"),
                           rest_s, mvc_s)
    return EMGStiffnessDevice(dev, LiveEMG(source, cal, k_min, k_max))


def _run_viewer(loop, t, dev, task: str, seconds: float, out: Path) -> None:
    from vistiff.teach import KeyboardDevice
    from vistiff.teach.overlay import LiveOverlay, teach_overlay

    _require_display("teach")
    inner = getattr(dev, "device", dev)
    callback = inner.key_callback if isinstance(inner, KeyboardDevice) else None
    with _open_viewer(t, key_callback=callback) as viewer:
        overlay = LiveOverlay(viewer)

        def started() -> None:
            console.print(f"recording {seconds:g} s of {task} with the {dev.name} (keys, "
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
            raise typer.Exit(0) from None


def _run_headless(loop, t, dev, task: str, seconds: float, out: Path) -> None:
    emg = getattr(dev, "emg", None)

    def status(task_) -> str:
        line = f"{task_.time:5.1f} / {seconds:g} s  "
        if emg is not None:
            return line + emg.status_line()
        return line + f"K = {np.diag(task_.controller.stiffness)[2]:.0f} N/m"

    console.print(f"recording {seconds:g} s of {task} with the {dev.name}, headless")
    loop.run(seconds, on_tick=_emg.paced_headless(status))


def _closing(dev, out: Path) -> None:
    for when, why in getattr(getattr(dev, "device", dev), "holds", []):
        console.print(f"  tracker at {when:.2f} s: target held ({escape(why)})")
    emg = getattr(dev, "emg", None)
    if emg is not None:
        console.print(_emg.latency_summary(emg))
        for when, what in emg.events:
            console.print(f"  sEMG at {when:.2f} s: {escape(what)}")
    console.print(f"demonstration appended to [bold]{out}[/bold]")
