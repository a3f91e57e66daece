"""Side streams of a demonstration: extra time series at their own rate (e.g. the raw sEMG
at 2 kHz beside the robot's 100 Hz samples), one HDF5 subgroup per stream.

A stream's group carries ``attrs["kind"] = "stream"``; its columns are float64 datasets of
equal length, (N, …), chunked and checksummed like the demo's own fields, created before
the recorder enters SWMR mode (SWMR forbids new datasets later) and extended in it.
"""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

from vistiff.errors import InvalidArgumentError

#: Stream name → column name → per-row shape.
StreamSpec = dict[str, dict[str, tuple[int, ...]]]
RESERVED = ("calls", "complete")


def check_spec(streams: StreamSpec, fields: dict[str, Any]) -> StreamSpec:
    """``streams`` with every name checked: identifiers that clash with no field or group."""
    if not isinstance(streams, dict):
        raise InvalidArgumentError(f"streams must be a dict of stream → columns, got {streams!r}")
    for name, cols in streams.items():
        if not isinstance(name, str) or not name.isidentifier() or name in RESERVED \
                or name in fields:
            raise InvalidArgumentError(
                f"stream name {name!r} must be an identifier other than {list(RESERVED)} "
                "and the demo's fields")
        if not isinstance(cols, dict) or not cols or not all(
                isinstance(c, str) and c.isidentifier() for c in cols):
            raise InvalidArgumentError(f"stream {name!r} needs a dict of column → shape, "
                                       f"got {cols!r}")
    return {n: {c: tuple(int(d) for d in s) for c, s in cols.items()}
            for n, cols in streams.items()}


def create(g: h5py.Group, streams: StreamSpec, chunk: int) -> dict[str, dict[str, h5py.Dataset]]:
    """Create each stream's empty, extendable columns under ``g``."""
    sets: dict[str, dict[str, h5py.Dataset]] = {}
    for name, cols in streams.items():
        sg = g.create_group(name)
        sg.attrs["kind"] = "stream"
        sets[name] = {c: sg.create_dataset(c, shape=(0, *s), maxshape=(None, *s),
                                           chunks=(chunk, *s), dtype="f8", fletcher32=True)
                      for c, s in cols.items()}
    return sets


def check_rows(name: str, spec: dict[str, tuple[int, ...]],
               rows: dict[str, Any]) -> dict[str, np.ndarray]:
    """``rows`` of stream ``name`` as float arrays (n, …), all columns, finite, equal n."""
    if set(rows) != set(spec):
        raise InvalidArgumentError(f"stream {name!r} takes exactly the columns {sorted(spec)}, "
                                   f"got {sorted(rows)}")
    out = {c: np.array(v, dtype=np.float64) for c, v in rows.items()}  # a copy: rows are buffered
    n = {c: v.shape[0] if v.ndim else -1 for c, v in out.items()}
    for c, v in out.items():
        if v.shape[1:] != spec[c] or v.ndim != 1 + len(spec[c]):
            raise InvalidArgumentError(f"stream {name!r} column {c!r} must be (n, *{spec[c]}), "
                                       f"got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InvalidArgumentError(f"stream {name!r} column {c!r} holds NaN or inf")
    if len(set(n.values())) != 1:
        raise InvalidArgumentError(f"stream {name!r} columns differ in rows: {n}")
    return out


def read(where: str, g: h5py.Group, read_dataset, complete: bool) -> dict[str, dict]:
    """Every stream subgroup of demo group ``g``: name → column → array, validated.

    ``read_dataset(where, ds, key, rows)`` reads one column (checksums verified). A
    recording interrupted mid-flush keeps the rows every column holds.
    """
    out: dict[str, dict[str, np.ndarray]] = {}
    for name in g:
        sg = g[name]
        if not isinstance(sg, h5py.Group) or sg.attrs.get("kind") != "stream":
            continue
        at = f"{where}/{name}"
        sets = {c: sg[c] for c in sg if isinstance(sg[c], h5py.Dataset)}
        lengths = {c: ds.shape[0] for c, ds in sets.items()}
        if not lengths:
            raise InvalidArgumentError(f"{at} is a stream without columns")
        if len(set(lengths.values())) != 1 and complete:
            raise InvalidArgumentError(f"{at} columns differ in length: {lengths}")
        n = min(lengths.values())
        cols = {c: read_dataset(at, ds, c, n) for c, ds in sets.items()}
        for c, v in cols.items():
            if not np.all(np.isfinite(v)):
                raise InvalidArgumentError(f"{at}/{c} holds NaN or inf")
        out[name] = cols
    return out
