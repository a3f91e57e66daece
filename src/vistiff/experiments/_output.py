"""Writing an experiment's output folder: metrics.json, figures, report.md."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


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
