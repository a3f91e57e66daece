"""Writing an experiment's output folder: metrics.json, figures, report.md.

An experiment writes everything into a staging folder beside ``out`` and renames it
to ``out`` when it has finished (:func:`staged_output`): an interrupted run leaves no
half-written folder under the final name, and an existing ``out`` is replaced only
with ``force=True`` (``--force``).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from vistiff._staging import staged

F = TypeVar("F", bound=Callable[..., Any])


def staged_output(run: F) -> F:
    """Decorate an experiment's ``run(out, …)``: it runs on a fresh staging folder beside
    ``out``, renamed to ``out`` when it returns; it takes ``force`` (bool, default False:
    an existing ``out`` is refused before anything runs)."""

    @functools.wraps(run)
    def wrapper(out: Path | str, *args: Any, force: bool = False, **kwargs: Any) -> Any:
        with staged(Path(out), force) as tmp:
            tmp.mkdir()
            return run(tmp, *args, **kwargs)

    return wrapper  # type: ignore[return-value]


def prepare(out: Path | str) -> Path:
    """Create the output folder (and parents) and return it as a Path."""
    path = Path(out)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):  # numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN/inf
    return value


def write_metrics(out: Path, metrics: dict[str, Any]) -> Path:
    """Write ``metrics`` as pretty JSON to ``out/metrics.json``."""
    path = out / "metrics.json"
    path.write_text(json.dumps(_clean(metrics), indent=2, sort_keys=True) + "\n")
    return path


def write_report(out: Path, text: str) -> Path:
    """Write ``text`` (Markdown) to ``out/report.md``."""
    path = out / "report.md"
    path.write_text(text.rstrip() + "\n")
    return path
