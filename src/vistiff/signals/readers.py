"""Readers for real sEMG recordings; the formats' packages are optional extras."""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from vistiff.errors import InvalidArgumentError


def read_csv(path: str | Path, columns: Mapping[str, str], time_column: str | None = None,
             fs: float | None = None, delimiter: str = ",") -> tuple[np.ndarray, float, list]:
    """Read a Noraxon/Delsys-style CSV export.

    Parameters
    ----------
    path : path
        The file.
    columns : mapping
        Output channel name → column header in the file (the column map).
    time_column : str, optional
        Header of the time column (s); the rate is derived from it if ``fs`` is None.
    fs : float, optional
        Sampling rate, Hz.

    Returns
    -------
    data : (T, channels) array
    fs : float
    names : list of str
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidArgumentError(f"no file at {path}")
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f, delimiter=delimiter))
    except (UnicodeDecodeError, csv.Error) as exc:  # binary damage, NUL bytes
        raise InvalidArgumentError(f"{path} is not a readable CSV text file: {exc}") from exc
    if len(rows) < 3:
        raise InvalidArgumentError(f"{path} has fewer than 2 data rows")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in [*columns.values(), *([time_column] if time_column else [])]
               if c not in header]
    if missing:
        raise InvalidArgumentError(f"{path} lacks the columns {missing}; it has {header}")
    try:
        body = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=np.float64)
    except ValueError as exc:  # a word, or rows of unequal length
        raise InvalidArgumentError(f"{path} holds non-numeric or ragged data: {exc}") from exc
    if not np.all(np.isfinite(body)):
        raise InvalidArgumentError(f"{path} holds NaN or inf")
    data = body[:, [header.index(c) for c in columns.values()]]
    if fs is None:
        if time_column is None:
            raise InvalidArgumentError("give fs or a time_column to derive it from")
        t = body[:, header.index(time_column)]
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise InvalidArgumentError(f"{path}: the time column is not increasing")
        fs = float(1.0 / np.median(dt))
    return data, float(fs), list(columns)


def read_c3d(path: str | Path, channels: list[str] | None = None) -> tuple[np.ndarray, float, list]:
    """Analog channels of a C3D file (needs ``ezc3d``)."""
    import importlib.util

    if importlib.util.find_spec("ezc3d") is None:
        raise InvalidArgumentError("reading C3D needs the optional package ezc3d "
                                   "(pip install ezc3d)")
    if not Path(path).is_file():
        raise InvalidArgumentError(f"no file at {path}")
    labels, fs, analog = _isolated(_parse_c3d, str(path), what=f"{path} (C3D)")
    if analog.ndim != 2 or analog.shape[0] != len(labels):
        raise InvalidArgumentError(f"{path} declares {len(labels)} analog labels but holds "
                                   f"analog data of shape {analog.shape}")
    _finite_signal(path, analog, fs)
    names = labels if channels is None else channels
    missing = [c for c in names if c not in labels]
    if missing:
        raise InvalidArgumentError(f"{path} lacks analog channels {missing}; it has {labels}")
    return analog[[labels.index(c) for c in names]].T, fs, names


C3D_TIMEOUT = 10.0  # s: the longest a C3D file may take to parse (a whole one: ms)


def _parse_c3d(path: str) -> tuple[list, float, np.ndarray]:
    """Labels, rate and (channels, frames) analog data of a C3D file, via ezc3d."""
    import ezc3d  # type: ignore[import-not-found]

    try:
        c3d = ezc3d.c3d(path)
        labels = list(c3d["parameters"]["ANALOG"]["LABELS"]["value"])
        fs = float(c3d["parameters"]["ANALOG"]["RATE"]["value"][0])
        analog = np.asarray(c3d["data"]["analogs"], dtype=np.float64)[0]
    except (OSError, RuntimeError, IndexError, KeyError, ValueError, TypeError) as exc:
        raise InvalidArgumentError(f"{path} is not a readable C3D file: "
                                   f"{type(exc).__name__}: {exc}") from exc
    return labels, fs, analog


def _child(conn, fn, args) -> None:
    try:
        conn.send((True, fn(*args)))
    except Exception as exc:  # every failure goes back to the parent as a message
        conn.send((False, str(exc)))
    finally:
        conn.close()


def _isolated(fn, *args, what: str, timeout: float = C3D_TIMEOUT):
    """``fn(*args)`` in a forked process: ezc3d crashes the process (SIGSEGV) on some
    damaged files and takes tens of seconds on others, so a crash or a timeout becomes
    an :class:`~vistiff.errors.InvalidArgumentError` naming ``what``."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, fn, args), daemon=True)
    proc.start()
    send.close()
    try:
        if not recv.poll(timeout):
            proc.kill()
            raise InvalidArgumentError(f"{what}: parsing took more than {timeout:.0f} s")
        try:
            ok, value = recv.recv()
        except EOFError:
            proc.join()
            raise InvalidArgumentError(f"{what}: the parser crashed (exit code "
                                       f"{proc.exitcode}): the file is damaged") from None
    finally:
        recv.close()
        proc.join(1.0)
    if not ok:
        raise InvalidArgumentError(value)
    return value


def read_edf(path: str | Path, channels: list[str] | None = None) -> tuple[np.ndarray, float, list]:
    """Signals of an EDF/BDF file (needs ``pyedflib``); all channels at the first's rate."""
    try:
        import pyedflib  # type: ignore[import-not-found]
    except ImportError as exc:
        raise InvalidArgumentError("reading EDF/BDF needs the optional package pyedflib "
                                   "(pip install pyedflib)") from exc
    if not Path(path).is_file():
        raise InvalidArgumentError(f"no file at {path}")
    try:
        with pyedflib.EdfReader(str(path)) as f:
            labels = f.getSignalLabels()
            names = labels if channels is None else channels
            missing = [c for c in names if c not in labels]
            if missing:
                raise InvalidArgumentError(f"{path} lacks signals {missing}; it has {labels}")
            idx = [labels.index(c) for c in names]
            fs = float(f.getSampleFrequency(idx[0]))
            data = np.column_stack([f.readSignal(i) for i in idx])
    except (OSError, RuntimeError, IndexError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, InvalidArgumentError):
            raise
        raise InvalidArgumentError(f"{path} is not a readable EDF/BDF file: "
                                   f"{type(exc).__name__}: {exc}") from exc
    _finite_signal(path, data, fs)
    return data, fs, list(names)


def _finite_signal(path: str | Path, data: np.ndarray, fs: float) -> None:
    """Refuse NaN or inf samples and a rate that is not a positive finite number."""
    if not np.all(np.isfinite(data)):
        raise InvalidArgumentError(f"{path} holds NaN or inf samples")
    if not (np.isfinite(fs) and fs > 0):
        raise InvalidArgumentError(f"{path} declares a sampling rate of {fs} Hz")
