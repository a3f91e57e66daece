"""The command line's metric tables: every measurement a task reports has a unit, and
settings stay apart from measurements."""

from __future__ import annotations

import pytest
from rich.console import Console

import vistiff
from vistiff.cli._metrics import SETTINGS, UNITS, metrics_table
from vistiff.tasks import names


@pytest.mark.parametrize("task", names())
def test_every_metric_a_task_reports_has_a_unit_or_is_a_setting(task: str) -> None:
    t = vistiff.make(task, seed=0)
    t.step(20)
    unknown = [k for k, v in t.metrics().items()
               if isinstance(v, float) and k != "success" and k not in UNITS | SETTINGS]
    assert not unknown


def _rendered(table) -> str:
    console = Console(width=100, record=True)
    console.print(table)
    return console.export_text()


def test_settings_go_to_the_caption_and_units_stay_visible() -> None:
    table = metrics_table("t", {"success_rate": 0.5, "peak_force": 12.0, "sim_time": 3.0,
                                "thickness": 0.03, "episodes": 3, "success": 1.0})
    text = _rendered(table)
    rows = [r for r in text.splitlines() if "│" in r]
    assert any("peak_force [N]" in r and "12" in r for r in rows)
    assert any("sim_time [s]" in r for r in rows)  # "[s]" is not eaten as rich markup
    assert any("success rate [%]" in r and "50" in r for r in rows)
    assert not any("thickness" in r for r in rows) and "thickness 0.03 m" in text
    assert "episodes" not in text and len(rows) == 3
