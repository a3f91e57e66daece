"""Opening HDF5 files for reading in bounded time.

h5py's SWMR reader retries unreadable metadata for as long as a writer might still be
fixing it: on a truncated or damaged file it waits forever. So files are read without
SWMR. A file whose SWMR writer was killed (or is still writing) keeps the superblock's
"open for writing" flags, which a plain open refuses ("already open for write"); such a
file is read through a view whose superblock has those flags cleared, which is what
``h5clear -s`` does on disk, without touching the file.

The superblock (versions 2 and 3, the layout of ``libver="latest"``) is 48 bytes with
8-byte offsets: signature, version, offset and length sizes, the consistency flags at
byte 11, the base, extension, end-of-file and root addresses, and a Jenkins lookup3
checksum of the first 44 bytes (HDF5 file format specification 3.0, §II.A).
"""

from __future__ import annotations

import io
import struct
from pathlib import Path

import h5py

from vistiff.errors import InvalidArgumentError

SIGNATURE = b"\x89HDF\r\n\x1a\n"
_SUPERBLOCK = 48  # bytes of a version 2/3 superblock with 8-byte offsets
_MASK = 0xFFFFFFFF


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _MASK


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle`` of ``data``, the checksum HDF5 stores on its
    metadata (``H5_checksum_lookup3``), as an unsigned 32-bit int."""
    a = b = c = (0xDEADBEEF + len(data) + initval) & _MASK
    k, n = data, len(data)
    while n > 12:
        x, y, z = struct.unpack_from("<3I", k, len(data) - n)
        a, b, c = (a + x) & _MASK, (b + y) & _MASK, (c + z) & _MASK
        a = (a - c) & _MASK; a ^= _rot(c, 4); c = (c + b) & _MASK  # noqa: E702
        b = (b - a) & _MASK; b ^= _rot(a, 6); a = (a + c) & _MASK  # noqa: E702
        c = (c - b) & _MASK; c ^= _rot(b, 8); b = (b + a) & _MASK  # noqa: E702
        a = (a - c) & _MASK; a ^= _rot(c, 16); c = (c + b) & _MASK  # noqa: E702
        b = (b - a) & _MASK; b ^= _rot(a, 19); a = (a + c) & _MASK  # noqa: E702
        c = (c - b) & _MASK; c ^= _rot(b, 4); b = (b + a) & _MASK  # noqa: E702
        n -= 12
    if n == 0:
        return c
    # The tail's missing bytes add nothing: pad with zeros and add whole words.
    x, y, z = struct.unpack("<3I", k[len(data) - n:] + bytes(12 - n))
    a, b, c = (a + x) & _MASK, (b + y) & _MASK, (c + z) & _MASK
    c ^= b; c = (c - _rot(b, 14)) & _MASK  # noqa: E702
    a ^= c; a = (a - _rot(c, 11)) & _MASK  # noqa: E702
    b ^= a; b = (b - _rot(a, 25)) & _MASK  # noqa: E702
    c ^= b; c = (c - _rot(b, 16)) & _MASK  # noqa: E702
    a ^= c; a = (a - _rot(c, 4)) & _MASK  # noqa: E702
    b ^= a; b = (b - _rot(a, 14)) & _MASK  # noqa: E702
    c ^= b; c = (c - _rot(b, 24)) & _MASK  # noqa: E702
    return c


def _superblock(path: Path) -> bytes | None:
    """The file's first 48 bytes if they are a version 2/3 superblock with 8-byte offsets
    and a valid checksum; None for other HDF5 layouts. Refuses what is not HDF5."""
    with open(path, "rb") as fh:
        head = fh.read(_SUPERBLOCK)
    if not head.startswith(SIGNATURE):
        raise InvalidArgumentError(f"{path} is not a readable HDF5 file (no HDF5 signature)")
    if len(head) < _SUPERBLOCK or head[8] not in (2, 3) or head[9:11] != b"\x08\x08":
        return None
    if lookup3(head[:44]) != struct.unpack_from("<I", head, 44)[0]:
        raise InvalidArgumentError(f"{path}: the HDF5 superblock's checksum does not match "
                                   "(the file's first 48 bytes are damaged)")
    return head


class _FlagsCleared(io.RawIOBase):
    """A read-only view of a file whose superblock reads with its consistency flags 0."""

    def __init__(self, path: Path, head: bytes) -> None:
        patched = bytearray(head)
        patched[11] = 0
        struct.pack_into("<I", patched, 44, lookup3(bytes(patched[:44])))
        self._head, self._fh = bytes(patched), open(path, "rb")  # noqa: SIM115

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        return self._fh.seek(offset, whence)

    def tell(self) -> int:
        return self._fh.tell()

    def readinto(self, buffer) -> int:
        pos = self._fh.tell()
        n = self._fh.readinto(buffer)
        if pos < len(self._head) and n:
            end = min(len(self._head), pos + n)
            memoryview(buffer)[:end - pos] = self._head[pos:end]
        return n

    def close(self) -> None:
        self._fh.close()
        super().close()


def open_for_reading(path: str | Path) -> tuple[h5py.File, bool]:
    """Open ``path`` read-only in bounded time: the file and whether its writer left it
    open (killed mid-recording, or still writing).

    Raises
    ------
    InvalidArgumentError
        Not a file, not HDF5, truncated (shorter than the end its superblock records), a
        damaged superblock, or any other error HDF5 raises on opening; the message names
        the file.
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidArgumentError(f"no file at {path}")
    head = _superblock(path)
    if head is not None:
        eof = struct.unpack_from("<Q", head, 28)[0]
        size = path.stat().st_size
        if size < eof:
            raise InvalidArgumentError(f"{path} is truncated: {size} of the {eof} bytes its "
                                       "superblock records")
    left_open = head is not None and head[11] != 0
    try:
        if left_open:
            return h5py.File(_FlagsCleared(path, head), "r"), True
        return h5py.File(path, "r"), False
    except (OSError, RuntimeError, ValueError) as exc:
        raise InvalidArgumentError(f"{path} is not a readable HDF5 file: {exc}") from exc
