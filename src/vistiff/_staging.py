"""Write a dataset file, a dataset folder or an output folder completely or not at all."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from vistiff.errors import InvalidArgumentError


@contextmanager
def staged(out: Path, force: bool) -> Iterator[Path]:
    """Yield a temporary path beside ``out``; on success it replaces ``out``.

    An exception (or a kill) leaves ``out`` as it was: nothing half-written ever
    carries the final name.

    Raises
    ------
    InvalidArgumentError
        When ``out`` exists (other than as an empty folder) and ``force`` is False.
    """
    out = Path(out)
    empty_dir = out.is_dir() and not any(out.iterdir())  # nothing there to lose
    if out.exists() and not force and not empty_dir:
        raise InvalidArgumentError(f"out={str(out)!r} exists; pass force=True (--force) to "
                                   "replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
    target = tmp / out.name
    try:
        yield target
        if out.is_dir():
            shutil.rmtree(out)
        elif out.exists():
            out.unlink()
        target.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
