"""The container of a skill file: named NumPy arrays plus one JSON header, in an ``.npz``.

Writing is atomic (a temporary file in the same folder, then a rename); reading
never unpickles (``allow_pickle=False``), reads every entry before anything is
built, and checks the header, its manifest of entries, their dtypes and each
entry's SHA-256 digest (the zip's CRC-32 catches most damage; the digest also
an edited entry). Files written before the digests load with a
:class:`~vistiff.errors.UncheckedDataWarning`.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import tokenize
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from vistiff.errors import InvalidArgumentError, SkillFileError, UncheckedDataWarning

#: The ``format`` every vistiff skill file declares in its header.
SKILL_FORMAT = "vistiff-skill"
#: The version this vistiff writes; it reads exactly the versions in ``READ_VERSIONS``.
SKILL_VERSION = 1
READ_VERSIONS = frozenset({1})
#: The entry holding the JSON header (a 0-d unicode array).
HEADER_ENTRY = "header"
#: Dtypes an entry may have: nothing that needs pickle.
ENTRY_DTYPES = frozenset({"float64", "float32", "int64", "bool"})
_HEADER_KEYS = ("format", "version", "kind", "params", "metadata", "entries")


@dataclass
class SkillData:
    """What a skill file holds, between a skill object and the ``.npz`` on disk.

    Attributes
    ----------
    kind : str
        The skill's kind, e.g. ``"periodic-skill"``.
    params : dict
        JSON scalars and lists needed to rebuild the skill (gains, sizes, Ω, …).
    arrays : dict of str to ndarray
        Named numeric arrays (weights, start state, GMM parameters, tensors, …).
    metadata : dict
        Descriptive JSON: channel names and units, stiffness range, orientation,
        provenance. Not needed to rebuild the skill.
    path : Path, optional
        The file it was read from, for error messages.
    """

    kind: str
    params: dict[str, Any]
    arrays: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def fail(self, problem: str) -> SkillFileError:
        """A :class:`SkillFileError` naming the file and the ``problem``."""
        return SkillFileError(f"{self.path}: {problem}")

    def param(self, name: str, kinds: tuple[type, ...] = (int, float)) -> Any:
        """The parameter ``name``, an instance of one of ``kinds`` (a bool only if listed)."""
        if name not in self.params:
            raise self.fail(f"this {self.kind} file lacks the parameter {name!r}")
        value = self.params[name]
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            expected = " or ".join(k.__name__ for k in kinds)
            raise self.fail(f"parameter {name!r} must be {expected}, got {value!r}")
        return value

    def shape(self, name: str, ndim: int) -> tuple[int, ...]:
        """The shape of the entry ``name``, checked to have ``ndim`` dimensions."""
        if name not in self.arrays:
            raise self.fail(f"this {self.kind} file lacks the entry {name!r}")
        shape = self.arrays[name].shape
        if len(shape) != ndim:
            raise self.fail(f"entry {name!r} must have {ndim} dimension(s), got shape {shape}")
        return shape

    def array(self, name: str, shape: tuple[int, ...], dtype: str = "float64") -> np.ndarray:
        """A copy of the entry ``name``, checked to have ``shape`` and ``dtype``."""
        if name not in self.arrays:
            raise self.fail(f"this {self.kind} file lacks the entry {name!r}")
        a = self.arrays[name]
        if a.shape != tuple(shape) or a.dtype != np.dtype(dtype):
            raise self.fail(f"entry {name!r} must be {dtype} of shape {tuple(shape)}, "
                            f"got {a.dtype} of shape {a.shape}")
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise self.fail(f"entry {name!r} holds NaN or inf")
        return a.copy()


def plain_json(what: str, value: Any) -> Any:
    """``value`` as it reads back from strict JSON (tuples become lists); an
    :class:`InvalidArgumentError` naming ``what`` if it is not plain JSON (or holds NaN/inf)."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"the skill's {what} must be plain JSON (str, int, finite "
                                   f"float, bool, None, lists and dicts): {exc}") from None


def digest(a: np.ndarray) -> str:
    """SHA-256 of an array's C-ordered bytes, dtype and shape (hex)."""
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _header(data: SkillData) -> str:
    """The JSON header of ``data``: format, version, kind, params, metadata, the manifest of
    entries and provenance."""
    from vistiff import __version__

    entries = {}
    for name, a in data.arrays.items():
        if name == HEADER_ENTRY or a.dtype.name not in ENTRY_DTYPES:
            raise InvalidArgumentError(
                f"entry {name!r} ({a.dtype}) cannot be saved: an entry needs a name other "
                f"than {HEADER_ENTRY!r} and one of the dtypes {sorted(ENTRY_DTYPES)}")
        entries[name] = {"shape": list(a.shape), "dtype": a.dtype.name, "sha256": digest(a)}
    header = {"format": SKILL_FORMAT, "version": SKILL_VERSION, "kind": data.kind,
              "params": data.params, "metadata": data.metadata, "entries": entries,
              "vistiff_version": __version__, "numpy_version": np.__version__,
              "created": datetime.now(UTC).isoformat(timespec="seconds")}
    plain_json("parameters", data.params)
    plain_json("metadata", data.metadata)
    return json.dumps(header, allow_nan=False, sort_keys=True, indent=1)


def write(path: Path | str, data: SkillData) -> Path:
    """Write ``data`` to ``path`` (an ``.npz``; replaced atomically) and return the path."""
    path = Path(path)
    arrays = {HEADER_ENTRY: np.array(_header(data))}
    arrays.update({k: np.ascontiguousarray(v) for k, v in data.arrays.items()})
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# What zipfile and numpy raise on damaged archives: a damaged version field gives
# NotImplementedError, a set encryption bit RuntimeError, a huge declared size
# MemoryError or OverflowError, a damaged .npy header SyntaxError or TokenError (numpy
# parses it as a Python literal).
_UNREADABLE = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error,
               NotImplementedError, RuntimeError, struct.error, OverflowError, MemoryError,
               SyntaxError, tokenize.TokenError)


def _entries(path: Path) -> dict[str, np.ndarray]:
    """Every entry of the archive at ``path``, read in full (so the zip CRCs are checked)."""
    if not path.is_file():
        raise SkillFileError(f"{path}: no such skill file")
    with open(path, "rb") as f:
        if f.read(6) == b"\x93NUMPY":
            raise SkillFileError(f"{path}: a single .npy array, not a vistiff skill file (.npz)")
    if not zipfile.is_zipfile(path):
        raise SkillFileError(f"{path}: not a readable .npz archive (no zip directory: "
                             "another kind of file, or a truncated one)")
    try:
        npz = np.load(path, allow_pickle=False)
    except _UNREADABLE as exc:
        raise SkillFileError(f"{path}: not a readable .npz archive ({exc})") from None
    out = {}
    with npz:
        for name in npz.files:
            try:
                out[name] = npz[name]
            except ValueError as exc:
                if "allow_pickle" in str(exc):
                    raise SkillFileError(f"{path}: entry {name!r} is a pickled object array; "
                                         "vistiff skill files never hold pickles") from None
                raise SkillFileError(f"{path}: entry {name!r} is unreadable ({exc})") from None
            except _UNREADABLE as exc:
                raise SkillFileError(f"{path}: corrupted entry {name!r} "
                                     f"({type(exc).__name__}: {exc})") from None
    return out


def _parse_header(path: Path, entries: dict[str, np.ndarray]) -> dict[str, Any]:
    """The header entry as a dict, checked for format, version and the required keys."""
    raw = entries.get(HEADER_ENTRY)
    if raw is None or raw.ndim != 0 or raw.dtype.kind != "U":
        raise SkillFileError(f"{path}: a foreign .npz, not a vistiff skill file "
                             f"(no {HEADER_ENTRY!r} text entry)")
    try:
        header = json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise SkillFileError(f"{path}: the header is not valid JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != SKILL_FORMAT:
        fmt = header.get("format") if isinstance(header, dict) else None
        raise SkillFileError(f"{path}: not a vistiff skill file (format {fmt!r}, "
                             f"expected {SKILL_FORMAT!r})")
    if header.get("version") not in READ_VERSIONS or isinstance(header.get("version"), bool):
        raise SkillFileError(f"{path}: skill file version {header.get('version')!r}; this "
                             f"vistiff reads version(s) {sorted(READ_VERSIONS)}")
    missing = [k for k in _HEADER_KEYS if k not in header]
    if missing:
        raise SkillFileError(f"{path}: the header lacks {missing}")
    return header


def _check_manifest(path: Path, header: dict, entries: dict[str, np.ndarray]) -> None:
    """The entries are exactly those the header lists, with its shapes and dtypes."""
    manifest = header["entries"]
    names = set(entries) - {HEADER_ENTRY}
    if not isinstance(manifest, dict) or set(manifest) != names:
        listed = set(manifest) if isinstance(manifest, dict) else set()
        raise SkillFileError(f"{path}: entries do not match the header: missing "
                             f"{sorted(listed - names)}, unlisted {sorted(names - listed)}")
    unchecked = []
    for name in sorted(names):
        a, spec = entries[name], manifest[name]
        if (a.dtype.name not in ENTRY_DTYPES or not isinstance(spec, dict)
                or spec.get("dtype") != a.dtype.name or spec.get("shape") != list(a.shape)):
            raise SkillFileError(f"{path}: entry {name!r} is {a.dtype} {a.shape}; the header "
                                 f"lists {spec}")
        if "sha256" not in spec:
            unchecked.append(name)
        elif spec["sha256"] != digest(a):
            raise SkillFileError(f"{path}: entry {name!r} does not match its SHA-256 digest "
                                 "(damaged or edited)")
    if unchecked:
        warnings.warn(f"{path} was written without digests (an older vistiff): its entries "
                      "are checked by the zip's CRC only", UncheckedDataWarning, stacklevel=3)


def read(path: Path | str) -> tuple[dict[str, Any], SkillData]:
    """The header and :class:`SkillData` of the skill file at ``path``, fully checked.

    Raises
    ------
    SkillFileError
        Missing, not an ``.npz``, corrupted, holding a pickled entry, foreign, of an
        unknown version, or entries that disagree with the header.
    """
    path = Path(path)
    entries = _entries(path)
    header = _parse_header(path, entries)
    _check_manifest(path, header, entries)
    if not isinstance(header["kind"], str) or not isinstance(header["params"], dict):
        raise SkillFileError(f"{path}: the header's kind and params are malformed")
    arrays = {k: v for k, v in entries.items() if k != HEADER_ENTRY}
    meta = header["metadata"] if isinstance(header["metadata"], dict) else {}
    return header, SkillData(header["kind"], header["params"], arrays, meta, path)


def read_header(path: Path | str) -> dict[str, Any]:
    """The JSON header of the skill file at ``path`` (format, version, kind, params,
    metadata, entries, provenance), after the same checks as :func:`read`."""
    return read(path)[0]
