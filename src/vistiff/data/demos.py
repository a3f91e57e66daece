"""HDF5 demonstration files: a crash-safe recorder and a validating loader.

Layout (robomimic-like, plus stiffness)::

    /data                      attrs: vistiff_version, format
    /data/demo_0               attrs: task, seed, device, control_hz, record_hz, complete
        time           (T,)    s
        cmd_pos        (T, 3)  commanded TCP position, m
        cmd_quat       (T, 4)  commanded orientation w-x-y-z
        cmd_stiffness  (T, 6)  commanded diagonal stiffness, N/m and Nm/rad
        tcp_pos        (T, 3)  measured TCP position, m
        tcp_quat       (T, 4)  measured orientation
        tcp_twist      (T, 6)  measured twist, m/s and rad/s
        wrench         (T, 6)  external wrench at the F/T sensor, N and Nm
        gripper        (T,)    gripper opening, m
      optional, where the recorder knows them (HRL evaluation episodes, vistiff eval --record):
        cmd_gripper    (T,)    commanded gripper opening, m
        primitive      (T,)    index of the primitive running, into attrs["primitive_names"]
        primitive_call (T,)    index of the primitive call running (a row of calls/)
        reward         (T,)    reward of the atomic step (the call's affordance penalty
                               counted at its last step: the rewards sum to the return)
        calls/         one row per primitive call: primitive, params (C, P) (as the action
                       space holds them, in [-1, 1]; zero beyond the primitive's own
                       attrs["param_dims"]), first_step, atomic_steps, affordance,
                       primitive_success, reward
      optional side streams at their own rate (``DemoRecorder.start(streams=...)``), each a
      subgroup with ``attrs["kind"] = "stream"`` of equal-length float columns, e.g.
        sim/           time, qpos (N, nq): the simulation's whole state at each sample
                       (teleoperation and ``eval --record``), for redrawing the scene
        emg_raw/, emg/ the live sEMG of ``vistiff teach --stiffness emg``
                       (:mod:`vistiff.teach.emg_live`)

Each demonstration is recorded with the file in SWMR mode and flushed at least
every ``flush_every`` s: a process killed mid-demonstration leaves a readable
file holding everything up to the last flush. A one-element dataset
``complete`` (written in SWMR mode, so no structural change is needed at the
end) turns 1 only when the demonstration ended normally. The structural changes
(a new demonstration's group and datasets at :meth:`DemoRecorder.start`, attributes
added at :meth:`DemoRecorder.stop`, each :func:`write_demo`) are made in a copy of
the file that replaces it in one rename: a kill meanwhile leaves the file as it was.
Each costs a copy of the file (and as much free disk for a moment).

Every dataset carries HDF5's Fletcher-32 checksum per chunk, and the reader
verifies it: damaged data is refused with its demonstration and field named
(:class:`~vistiff.errors.DamagedFileError`), or left out with ``salvage=True``.
Files are read without SWMR and in bounded time (:mod:`vistiff.data._hdf5`): a
truncated or damaged file raises at once instead of waiting for a writer.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import time as _time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from vistiff._checks import positive_int
from vistiff.data import _streams
from vistiff.data._hdf5 import open_for_reading
from vistiff.errors import (
    DamagedDataWarning,
    DamagedFileError,
    InvalidArgumentError,
    LeftOpenWarning,
    UncheckedDataWarning,
)

FORMAT = "vistiff-demos-1"

#: Field name → per-sample shape.
FIELDS: dict[str, tuple[int, ...]] = {
    "time": (),
    "cmd_pos": (3,),
    "cmd_quat": (4,),
    "cmd_stiffness": (6,),
    "tcp_pos": (3,),
    "tcp_quat": (4,),
    "tcp_twist": (6,),
    "wrench": (6,),
    "gripper": (),
}
REQUIRED_ATTRS = ("task", "seed", "device", "control_hz", "record_hz")
#: Optional per-sample fields → (per-sample shape, dtype).
OPTIONAL_FIELDS: dict[str, tuple[tuple[int, ...], str]] = {
    "cmd_gripper": ((), "f8"), "primitive": ((), "i8"), "primitive_call": ((), "i8"),
    "reward": ((), "f8"),
}
#: Columns of the optional per-call table ``calls/`` → dtype (``params`` is (C, P)).
CALL_FIELDS: dict[str, str] = {
    "primitive": "i8", "params": "f8", "first_step": "i8", "atomic_steps": "i8",
    "affordance": "f8", "primitive_success": "i1", "reward": "f8",
}


@dataclass
class Demo:
    """One demonstration: arrays by field name plus its attributes."""

    name: str
    fields: dict[str, np.ndarray]
    attrs: dict[str, Any]
    #: The per-call table (:data:`CALL_FIELDS`), for demos that hold one.
    calls: dict[str, np.ndarray] | None = None
    #: Side streams: stream name → column → (N, …) array (e.g. ``streams["emg"]["raw"]``).
    streams: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.fields[key]

    def __len__(self) -> int:
        return int(self.fields["time"].shape[0])


class DemoRecorder:
    """Append samples of one demonstration at a time to an HDF5 file, crash-safely.

    Parameters
    ----------
    path : str or Path
        File to create (or extend, if it exists and is a vistiff demo file).
    flush_every : float
        Largest wall-clock gap between flushes, s (default 1).
    chunk : int
        Samples per HDF5 chunk.
    """

    def __init__(self, path: str | Path, flush_every: float = 1.0, chunk: int = 1000) -> None:
        if not np.isfinite(flush_every) or flush_every <= 0:
            raise InvalidArgumentError(f"flush_every must be > 0 s, got {flush_every!r}")
        self.path = Path(path)
        self.flush_every = float(flush_every)
        self.chunk = positive_int("chunk", chunk)
        self._file: h5py.File | None = None
        self._sets: dict[str, h5py.Dataset] = {}
        self._buffer: dict[str, list] = {}
        self._count = 0
        self._last_flush = 0.0
        self._last_time = -np.inf
        self._group: str | None = None
        self._streams: _streams.StreamSpec = {}
        self._stream_sets: dict[str, dict[str, h5py.Dataset]] = {}
        self._stream_buffer: dict[str, list[dict[str, np.ndarray]]] = {}
        if not self.path.exists():
            with _replaced_copy(self.path):
                pass

    def start(self, task: str, seed: int | None, device: str, control_hz: float,
              record_hz: float, streams: _streams.StreamSpec | None = None,
              attrs: dict[str, Any] | None = None) -> str:
        """Open a new demonstration group; returns its name (``demo_<i>``).

        ``streams`` declares side streams (name → column → per-row shape), filled with
        :meth:`append_stream`; ``attrs`` are further group attributes (str, numbers),
        stored at the start so that an interrupted recording keeps them.
        """
        if self._file is not None:
            raise InvalidArgumentError("a demonstration is already being recorded; stop() it")
        for name, value in (("task", task), ("device", device)):
            if not isinstance(value, str) or not value:
                raise InvalidArgumentError(f"{name} must be a non-empty string, got {value!r}")
        if seed is not None:
            positive_int("seed", seed, zero=True)
        for name, value in (("control_hz", control_hz), ("record_hz", record_hz)):
            if isinstance(value, bool) or not np.isfinite(value) or value <= 0:
                raise InvalidArgumentError(f"{name} must be a positive rate (Hz), got {value!r}")
        spec = _streams.check_spec(streams or {}, FIELDS)
        extra = dict(attrs or {})
        clash = sorted(set(extra) & {*REQUIRED_ATTRS, "complete"})
        if clash:
            raise InvalidArgumentError(f"attrs must not set the recorder's own {clash}")
        try:
            with _replaced_copy(self.path) as part:
                name = _new_group(part, self.path, task, seed, device, control_hz,
                                  record_hz, extra, spec, self.chunk)
            f = _open_swmr_writer(self.path)
        except OSError as exc:
            raise InvalidArgumentError(
                f"cannot open {self.path} for recording ({exc}); if another process is "
                "recording to it, stop that one; if a recorder was killed, clear its SWMR "
                f"flag with `h5clear -s {self.path}` (hdf5-tools)") from exc
        g = f["data"][name]
        self._sets = {key: g[key] for key in FIELDS}
        self._stream_sets = {s: {col: g[s][col] for col in cols} for s, cols in spec.items()}
        self._complete = g["complete"]
        self._file, self._group = f, name
        self._last_time = -np.inf
        self._buffer = {k: [] for k in FIELDS}
        self._streams, self._stream_buffer = spec, {n: [] for n in spec}
        self._count = 0
        self._last_flush = _time.monotonic()
        return name

    def append_stream(self, stream: str, **rows: Any) -> None:
        """Add rows (n, …) to every column of side stream ``stream`` (declared at
        :meth:`start`); finite, all columns, the same n."""
        if self._file is None:
            raise InvalidArgumentError("call start() before append_stream()")
        if stream not in self._streams:
            raise InvalidArgumentError(f"unknown stream {stream!r}; this demonstration "
                                       f"declared {sorted(self._streams)}")
        self._stream_buffer[stream].append(
            _streams.check_rows(stream, self._streams[stream], rows))

    def append(self, **sample: Any) -> None:
        """Add one sample; every field of :data:`FIELDS` must be given, finite."""
        if self._file is None:
            raise InvalidArgumentError("call start() before append()")
        missing = set(FIELDS) - set(sample)
        extra = set(sample) - set(FIELDS)
        if missing or extra:
            raise InvalidArgumentError(
                f"sample must have exactly the fields {sorted(FIELDS)}; missing "
                f"{sorted(missing)}, unknown {sorted(extra)}")
        values = {}
        for key, shape in FIELDS.items():
            raw = sample[key]
            if isinstance(raw, bool) or np.asarray(raw).dtype == bool:
                raise InvalidArgumentError(f"sample[{key!r}] must be numeric, got {raw!r}")
            value = np.asarray(raw, dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise InvalidArgumentError(
                    f"sample[{key!r}] must be finite with shape {shape}, got {value!r}")
            values[key] = value
        if values["time"] <= self._last_time:
            raise InvalidArgumentError(
                f"sample time {float(values['time'])} s is not after the previous one "
                f"({self._last_time} s)")
        for key in ("cmd_quat", "tcp_quat"):
            if abs(np.linalg.norm(values[key]) - 1.0) > 1e-3:
                raise InvalidArgumentError(f"sample[{key!r}] must be a unit quaternion")
        if np.any(values["cmd_stiffness"] < 0):
            raise InvalidArgumentError("sample['cmd_stiffness'] must be non-negative")
        self._last_time = float(values["time"])
        for key, value in values.items():  # all checked: append all or nothing
            self._buffer[key].append(value)
        if _time.monotonic() - self._last_flush >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write buffered samples to disk and flush the file."""
        if self._file is None:
            return
        n = len(self._buffer["time"])
        if n:
            for key, ds in self._sets.items():
                ds.resize(self._count + n, axis=0)
                ds[self._count:self._count + n] = np.asarray(self._buffer[key])
                self._buffer[key].clear()
            self._count += n
        for name, blocks in self._stream_buffer.items():
            if blocks:
                for col, ds in self._stream_sets[name].items():
                    rows = np.concatenate([b[col] for b in blocks])
                    ds.resize(ds.shape[0] + rows.shape[0], axis=0)
                    ds[-rows.shape[0]:] = rows
                blocks.clear()
        self._file.flush()
        self._last_flush = _time.monotonic()

    def stop(self, complete: bool = True, attrs: dict[str, Any] | None = None) -> None:
        """Flush and close the demonstration; ``complete`` marks it as recorded to its end.

        ``attrs`` (e.g. the outcome, known only at the end) are added to the group once the
        SWMR writer is closed; a crash before that loses them, never the samples.
        """
        if self._file is None:
            return
        self.flush()
        if complete:
            self._complete[0] = 1
        self._file.flush()
        self._file.close()
        group, self._file, self._group = self._group, None, None
        if attrs:
            with _replaced_copy(self.path) as part, h5py.File(part, "a", libver="latest") as f:
                f["data"][group].attrs.update(attrs)

    def abort(self) -> None:
        """Flush what was recorded and close, leaving the demonstration marked incomplete."""
        self.stop(complete=False)

    def __enter__(self) -> DemoRecorder:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.stop(complete=exc_type is None)


def _is_demo(name: str) -> bool:
    return name.startswith("demo_") and name[5:].isdigit()


def _create_file(path: Path) -> None:
    with h5py.File(path, "w", libver="latest") as f:
        data = f.create_group("data")
        from vistiff import __version__

        data.attrs["vistiff_version"] = __version__
        data.attrs["format"] = FORMAT


@contextlib.contextmanager
def _replaced_copy(path: Path) -> Iterator[Path]:
    """A copy of ``path`` (a new demo file if there is none) to change, put in its place in
    one rename once the block exits whole: HDF5 rewrites a group's header as links are
    added, and a process killed in that write left /data unreadable, every earlier
    demonstration with it (1 file in 40 SIGKILLs under load). Killed meanwhile, the file
    stays as it was."""
    for stale in path.parent.glob(f".{path.name}.*.part"):  # left by a killed writer
        stale.unlink(missing_ok=True)
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        if path.exists():
            shutil.copyfile(path, part)
        else:
            _create_file(part)
        yield part
        with open(part, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)


def _open_swmr_writer(path: Path) -> h5py.File:
    """``path`` opened straight into SWMR writing: no moment of plain writing, in which a
    kill could leave the file's metadata half flushed."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_LATEST, h5py.h5f.LIBVER_LATEST)
    fid = h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDWR | h5py.h5f.ACC_SWMR_WRITE,
                        fapl=fapl)
    return h5py.File(fid)


def _new_group(part: Path, path: Path, task: str, seed: int | None, device: str,
               control_hz: float, record_hz: float, extra: dict[str, Any],
               spec: _streams.StreamSpec, chunk: int) -> str:
    """Create a recorder's empty, extendable demonstration group in ``part`` (the copy of
    ``path``); its name."""
    with h5py.File(part, "a", libver="latest") as f:
        if f.get("data") is None or f["data"].attrs.get("format") != FORMAT:
            raise InvalidArgumentError(f"{path} is not a vistiff demonstration file")
        name = _next_name(f)
        g = f["data"].create_group(name)
        g.attrs.update({"task": task, "seed": -1 if seed is None else int(seed),
                        "device": device, "control_hz": float(control_hz),
                        "record_hz": float(record_hz)})
        for key, shape in FIELDS.items():
            g.create_dataset(key, shape=(0, *shape), maxshape=(None, *shape),
                             chunks=(chunk, *shape), dtype="f8", fletcher32=True)
        g.attrs.update(extra)
        _streams.create(g, spec, chunk)
        g.create_dataset("complete", data=np.zeros(1, dtype="i1"))
    return name


def _next_name(f: h5py.File) -> str:
    used = [int(n.split("_")[1]) for n in f["data"] if _is_demo(n)]
    return f"demo_{max(used, default=-1) + 1}"


def write_demo(path: str | Path, attrs: dict[str, Any], fields: dict[str, np.ndarray],
               calls: dict[str, np.ndarray] | None = None, complete: bool = True,
               streams: dict[str, dict[str, np.ndarray]] | None = None) -> str:
    """Append one complete demonstration held in memory (e.g. an HRL evaluation episode).

    Parameters
    ----------
    path : str or Path
        Demo file to extend, created if missing.
    attrs : dict
        At least :data:`REQUIRED_ATTRS`; further attributes are stored as given.
    fields : dict of ndarray
        Every field of :data:`FIELDS`, (T, …), and any of :data:`OPTIONAL_FIELDS`.
    calls : dict of ndarray, optional
        The per-call table, every column of :data:`CALL_FIELDS`.
    complete : bool
        Whether the recording ran to its end (an episode cut short stores False).
    streams : dict, optional
        Side streams: name → column → (N, …) array (all columns of a stream the same N).

    The file is copied, extended and put back in one rename: a process killed meanwhile
    leaves it as it was (each call costs a copy of the file).

    Returns
    -------
    str
        The new group's name (``demo_<i>``).

    Raises
    ------
    InvalidArgumentError
        On missing or unknown fields, attributes or columns, wrong shapes, non-finite
        values, a time that does not increase, non-unit quaternions or negative stiffness.
    """
    path = Path(path)
    missing = [a for a in REQUIRED_ATTRS if a not in attrs]
    unknown = sorted(set(fields) - set(FIELDS) - set(OPTIONAL_FIELDS))
    if missing or unknown or set(FIELDS) - set(fields):
        raise InvalidArgumentError(
            f"write_demo needs the attrs {list(REQUIRED_ATTRS)} and the fields "
            f"{list(FIELDS)} (optional: {list(OPTIONAL_FIELDS)}); missing attrs {missing}, "
            f"fields {sorted(set(FIELDS) - set(fields))}, unknown fields {unknown}")
    dtypes = {**dict.fromkeys(FIELDS, "f8"), **{k: d for k, (_, d) in OPTIONAL_FIELDS.items()}}
    arrays = {k: np.asarray(v, dtype=dtypes[k]) for k, v in fields.items()}
    _check_block(str(path), arrays)
    if calls is not None:
        if set(calls) != set(CALL_FIELDS):
            raise InvalidArgumentError(f"calls must have exactly the columns "
                                       f"{list(CALL_FIELDS)}, got {sorted(calls)}")
        calls = {k: np.asarray(v, dtype=CALL_FIELDS[k]) for k, v in calls.items()}
        _check_calls(str(path), calls, arrays)
    spec = _streams.check_spec({n: {c: np.shape(v)[1:] for c, v in cols.items()}
                                for n, cols in (streams or {}).items()}, FIELDS)
    blocks = {n: _streams.check_rows(n, spec[n], cols) for n, cols in (streams or {}).items()}
    with _replaced_copy(path) as part:
        name = _append_demo(part, path, attrs, arrays, calls, blocks, complete)
    return name


def _append_demo(part: Path, path: Path, attrs: dict[str, Any], arrays: dict[str, np.ndarray],
                 calls: dict[str, np.ndarray] | None, blocks: dict[str, dict[str, np.ndarray]],
                 complete: bool) -> str:
    """Write one demo group into the file ``part`` (the copy of ``path``); its name."""
    with h5py.File(part, "a", libver="latest") as f:
        if f.get("data") is None or f["data"].attrs.get("format") != FORMAT:
            raise InvalidArgumentError(f"{path} is not a vistiff demonstration file")
        name = _next_name(f)
        g = f["data"].create_group(name)
        g.attrs.update(attrs)
        for key, value in arrays.items():
            g.create_dataset(key, data=value, fletcher32=True)
        for key, value in (calls or {}).items():
            g.create_dataset(f"calls/{key}", data=value, fletcher32=True)
        for stream, cols in blocks.items():
            g.create_group(stream).attrs["kind"] = "stream"
            for key, value in cols.items():
                g.create_dataset(f"{stream}/{key}", data=value, fletcher32=True)
        g.create_dataset("complete", data=np.full(1, int(complete), dtype="i1"))
    return name


def _check_block(where: str, arrays: dict[str, np.ndarray]) -> None:
    """The checks of :meth:`DemoRecorder.append`, over whole (T, …) arrays."""
    shapes = {**FIELDS, **{k: s for k, (s, _) in OPTIONAL_FIELDS.items()}}
    n = arrays["time"].shape[0]
    for key, value in arrays.items():
        if value.shape != (n, *shapes[key]) or not np.all(np.isfinite(value)):
            raise InvalidArgumentError(f"{where}: field {key!r} must be finite with shape "
                                       f"{(n, *shapes[key])}, got shape {value.shape}")
    if n == 0 or np.any(np.diff(arrays["time"]) <= 0):
        raise InvalidArgumentError(f"{where}: time must be non-empty and strictly increasing")
    for key in ("cmd_quat", "tcp_quat"):
        if np.any(np.abs(np.linalg.norm(arrays[key], axis=1) - 1.0) > 1e-3):
            raise InvalidArgumentError(f"{where}: {key!r} must hold unit quaternions")
    if np.any(arrays["cmd_stiffness"] < 0):
        raise InvalidArgumentError(f"{where}: 'cmd_stiffness' must be non-negative")


def load_demos(path: str | Path, allow_incomplete: bool = True,
               salvage: bool = False) -> list[Demo]:
    """Load and validate every demonstration in ``path``.

    Parameters
    ----------
    path : str or Path
        A file written by :class:`DemoRecorder` or :func:`write_demo`.
    allow_incomplete : bool
        Accept demonstrations whose recording was interrupted (kept up to the
        last flush); otherwise they raise.
    salvage : bool
        Leave out damaged demonstrations (a :class:`~vistiff.errors.DamagedDataWarning`
        names each) instead of refusing the file.

    Raises
    ------
    ValueError
        On a missing, truncated or unreadable file, a wrong format, missing fields or
        attributes, fields of unequal length, wrong shapes or non-finite data;
        :class:`~vistiff.errors.DamagedFileError` (a ``ValueError``) on data that fails
        its checksum, naming the demonstration and the field.
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidArgumentError(f"no demonstration file at {path}")
    f, left_open = open_for_reading(path)
    if left_open:
        warnings.warn(f"{path} was left open by its writer (killed mid-recording, or still "
                      "writing): read as of its last flush", LeftOpenWarning, stacklevel=2)
    demos, unchecked = [], []
    with f:
        data = _data_group(f, path)
        try:
            names = sorted((n for n in data if _is_demo(n)), key=lambda n: int(n[5:]))
        except (OSError, RuntimeError) as exc:
            raise DamagedFileError(f"{path}: its list of demonstrations cannot be read "
                                   f"({exc})", str(path)) from exc
        for name in names:
            try:
                demo = _read_demo(data, name, path, allow_incomplete, unchecked)
            except DamagedFileError as exc:
                if not salvage:
                    raise
                warnings.warn(f"left out: {exc}", DamagedDataWarning, stacklevel=2)
                continue
            if demo is not None:
                demos.append(demo)
    if unchecked:
        warnings.warn(f"{path} was written without checksums ({', '.join(unchecked[:3])}"
                      f"{' …' if len(unchecked) > 3 else ''}): damage to its data cannot be "
                      "detected", UncheckedDataWarning, stacklevel=2)
    return demos


def _data_group(f: h5py.File, path: Path) -> h5py.Group:
    try:
        data = f.get("data")
        ok = data is not None and data.attrs.get("format") == FORMAT
    except (OSError, RuntimeError, KeyError) as exc:
        raise DamagedFileError(f"{path}: its /data group cannot be read ({exc})",
                               str(path)) from exc
    if not ok:
        raise InvalidArgumentError(f"{path} is not a vistiff demonstration file "
                                   f"(expected /data with format {FORMAT!r})")
    return data


def _read_demo(data: h5py.Group, name: str, path: Path, allow_incomplete: bool,
               unchecked: list[str]) -> Demo | None:
    """One demonstration group, validated; None if it was interrupted before its first
    flush. Structure that HDF5 cannot read is damage, as is data failing its checksum."""
    where = f"{path}:{name}"
    try:
        g = data[name]
        attrs = dict(g.attrs)
        complete = "complete" in g and bool(g["complete"][0])
    except (OSError, RuntimeError, KeyError, IndexError, ValueError, TypeError) as exc:
        raise DamagedFileError(f"{where} cannot be read ({exc})", str(path), name) from exc
    missing = [a for a in REQUIRED_ATTRS if a not in attrs]
    if missing:
        raise InvalidArgumentError(f"{where} lacks attributes {missing}")
    if not complete and not allow_incomplete:
        raise InvalidArgumentError(f"{where} was not recorded to its end")
    if not complete and any(key not in g for key in FIELDS):
        return None  # write_demo interrupted before its last field: nothing to keep
    fields = _read_fields(where, g, unchecked, complete)
    if len(fields["time"]) == 0:
        if complete:
            raise InvalidArgumentError(f"{where} holds no samples")
        return None  # interrupted before its first flush: nothing to keep
    calls = _read_calls(where, g, fields, unchecked)
    streams = _streams.read(where, g, lambda at, ds, key, rows: _read_dataset(
        at, ds, key, "f8", unchecked, rows), complete)
    return Demo(name, fields, {**attrs, "complete": complete}, calls, streams)


def _dataset(where: str, g: h5py.Group, key: str) -> h5py.Dataset:
    """``g[key]``, which must be a dataset."""
    try:
        ds = g[key]
    except (OSError, RuntimeError, KeyError) as exc:
        path, _, episode = where.rpartition(":")
        raise DamagedFileError(f"{where}/{key} cannot be read ({exc})", path, episode,
                               key) from exc
    if not isinstance(ds, h5py.Dataset):
        raise InvalidArgumentError(f"{where}/{key} is a {type(ds).__name__}, not a dataset")
    return ds


def _read_dataset(where: str, ds: h5py.Dataset, key: str, dtype: str,
                  unchecked: list[str], rows: int | None = None) -> np.ndarray:
    """``ds`` read whole (or its first ``rows``) once its dtype is of ``dtype``'s kind
    (float or integer); a checksum failure or unreadable chunk is damage."""
    want = np.dtype(dtype).kind
    if ds.dtype.kind != want and not (want == "i" and ds.dtype.kind == "u"):
        raise InvalidArgumentError(f"{where}/{key} has dtype {ds.dtype}, expected {dtype}")
    if not ds.fletcher32 and not unchecked:
        unchecked.append(f"{where}/{key}")
    try:
        return ds[()] if rows is None else ds[:rows]
    except (OSError, RuntimeError, MemoryError) as exc:
        path, _, episode = where.rpartition(":")
        raise DamagedFileError(f"{where}/{key} is damaged: it fails its checksum or cannot "
                               f"be read ({type(exc).__name__}: {exc})", path, episode,
                               key) from exc


def _read_fields(where: str, g: h5py.Group, unchecked: list[str],
                 complete: bool = True) -> dict[str, np.ndarray]:
    """The required and the optional per-sample fields of one demo group, validated: shapes,
    dtypes and lengths from the metadata first (nothing huge is read), then the data."""
    specs = {**{k: (s, "f8") for k, s in FIELDS.items()},
             **{k: sd for k, sd in OPTIONAL_FIELDS.items() if k in g}}
    sets = {}
    for key, (shape, _) in specs.items():
        if key not in g:
            raise InvalidArgumentError(f"{where} lacks the field {key!r}")
        ds = sets[key] = _dataset(where, g, key)
        if ds.ndim == 0 or ds.shape[1:] != shape:
            raise InvalidArgumentError(
                f"{where}/{key} has samples of shape {ds.shape[1:]}, expected {shape}")
    lengths = {k: ds.shape[0] for k, ds in sets.items()}
    n = min(lengths.values())
    # A recorder killed mid-flush leaves some fields resized and not others: an
    # interrupted demonstration keeps the samples every field holds.
    if len(set(lengths.values())) != 1 and complete:
        raise InvalidArgumentError(f"{where} fields differ in length: {lengths}")
    fields = {}
    for key, (_, dtype) in specs.items():
        arr = _read_dataset(where, sets[key], key, dtype, unchecked, n)
        if not np.all(np.isfinite(arr)):
            raise InvalidArgumentError(f"{where}/{key} holds NaN or inf")
        fields[key] = arr
    if n and np.any(np.diff(fields["time"]) <= 0):
        raise InvalidArgumentError(f"{where}/time is not strictly increasing")
    return fields


def _read_calls(where: str, g: h5py.Group, fields: dict[str, np.ndarray],
                unchecked: list[str]) -> dict[str, np.ndarray] | None:
    """The per-call table ``calls/`` of one demo group, validated; None if it has none."""
    if "calls" not in g:
        return None
    missing = [k for k in CALL_FIELDS if k not in g["calls"]]
    if missing:
        raise InvalidArgumentError(f"{where}/calls lacks the columns {missing}")
    where_calls = f"{where}/calls"
    calls = {k: _read_dataset(where_calls, _dataset(where_calls, g["calls"], k), k, dtype,
                              unchecked) for k, dtype in CALL_FIELDS.items()}
    _check_calls(where, calls, fields)
    return calls


def _check_calls(where: str, calls: dict[str, np.ndarray],
                 fields: dict[str, np.ndarray]) -> None:
    lengths = {k: v.shape[0] for k, v in calls.items()}
    if len(set(lengths.values())) != 1 or calls["params"].ndim != 2:
        raise InvalidArgumentError(f"{where}/calls columns differ in length {lengths} or "
                                   f"params is not (calls, P): {calls['params'].shape}")
    for key, value in calls.items():
        if not np.all(np.isfinite(value)):
            raise InvalidArgumentError(f"{where}/calls/{key} holds NaN or inf")
    index = fields.get("primitive_call")
    if index is not None and index.size and (index.min() < 0
                                             or index.max() >= lengths["primitive"]):
        raise InvalidArgumentError(f"{where}/primitive_call points outside calls/ "
                                   f"({lengths['primitive']} calls)")
