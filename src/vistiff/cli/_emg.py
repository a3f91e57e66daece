"""`vistiff teach --stiffness emg`: the live sEMG source, the calibration and the pacing."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer
from rich.markup import escape

from vistiff.cli._app import console
from vistiff.errors import InvalidArgumentError, VistiffError

MIN_RATE = 1000.0  # the conditioning's 500 Hz low-pass needs a Nyquist frequency above it


def parse_channels(text: str) -> tuple[str, ...]:
    """``"flexor,extensor"`` → names; at least two (an antagonist pair)."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if len(names) < 2 or len(set(names)) != len(names):
        raise InvalidArgumentError(f"--emg-channels must name ≥ 2 distinct muscles, comma "
                                   f"separated (an antagonist pair), got {text!r}")
    return names


def open_source(spec: str, names: tuple[str, ...], timeout: float):
    """``lsl:TYPE`` or ``file:PATH`` (CSV with those columns and ``time``, EDF/BDF, C3D)."""
    from vistiff.signals import FileReplaySource, LSLSource

    kind, _, arg = spec.partition(":")
    if kind == "lsl" and arg:
        return LSLSource(arg, timeout=timeout, channels=len(names), min_rate=MIN_RATE)
    if kind == "file" and arg:
        data, fs = _read_file(Path(arg), names)
        if fs <= MIN_RATE:
            raise InvalidArgumentError(f"{arg} is sampled at {fs:g} Hz; the sEMG conditioning "
                                       f"needs > {MIN_RATE:g} Hz")
        src = FileReplaySource(data, fs, realtime=True)
        src.name = f"file:{Path(arg).name}"
        return src
    raise InvalidArgumentError(f"--emg must be lsl:TYPE (an LSL outlet's type, e.g. lsl:EMG) "
                               f"or file:PATH (a recording replayed at real time), got {spec!r}")


def _read_file(path: Path, names: tuple[str, ...]) -> tuple[np.ndarray, float]:
    from vistiff.signals import read_c3d, read_csv, read_edf

    suffix = path.suffix.lower()
    if suffix == ".csv":
        data, fs, _ = read_csv(path, {n: n for n in names}, time_column="time")
    elif suffix in (".edf", ".bdf"):
        data, fs, _ = read_edf(path, list(names))
    elif suffix == ".c3d":
        data, fs, _ = read_c3d(path, list(names))
    else:
        raise InvalidArgumentError(f"--emg file:{path}: a .csv, .edf, .bdf or .c3d recording "
                                   f"is needed, got {suffix or 'no suffix'!r}")
    return data, float(fs)


def calibration(source, names: tuple[str, ...], reuse: Path | None, save: Path,
                rest_s: float, mvc_s: float):
    """Reuse ``reuse`` (checked against the stream's layout), or calibrate now with
    prompts and save the result to ``save``."""
    from vistiff.signals.emg_calibration import EMGCalibration, guided

    if reuse is not None:
        cal = EMGCalibration.load(reuse)
        cal.check_layout(source.channels, source.fs, names)
        console.print(f"calibration from {reuse}: MVC {np.round(cal.mvc, 4).tolist()}, rest "
                      f"{np.round(cal.rest, 4).tolist()}")
        return cal
    cal = guided(source, names, lambda text: console.print(f"[bold]{escape(text)}[/bold]"),
                 rest_s=rest_s, mvc_s=mvc_s)
    cal.save(save)
    console.print(f"calibrated: MVC {np.round(cal.mvc, 4).tolist()}, rest "
                  f"{np.round(cal.rest, 4).tolist()}; saved to {save} (reuse it with "
                  f"--calibration {save})")
    return cal


def fail(exc: VistiffError) -> typer.Exit:
    """Print ``exc`` and give the exit to raise."""
    console.print(f"[red]{escape(str(exc))}[/red]")
    return typer.Exit(1)


def paced_headless(status, every: float = 1.0):
    """A per-physics-step callback holding the simulation to real time without a viewer,
    printing ``status()`` every ``every`` s of wall clock."""
    start: float | None = None
    shown = 0.0

    def tick(task) -> None:
        nonlocal start, shown
        now = time.perf_counter()
        if start is None:
            start = now - task.time
        if now - shown >= every:
            console.print(status(task))
            shown = now
        lag = task.time - (now - start)
        if lag > 0.002:  # sleep in ≥ 2 ms steps: finer sleeps overshoot
            time.sleep(lag)

    return tick


def latency_summary(emg) -> str:
    """Sample-to-Command latency's median and 95th percentile, for the closing line."""
    lat = emg.latencies()
    if not lat.size:
        return "no stiffness from the muscles was applied"
    return (f"sample-to-Command latency median {1000 * np.median(lat):.1f} ms, 95th "
            f"percentile {1000 * np.percentile(lat, 95):.1f} ms over {lat.size} stiffness "
            "updates")
