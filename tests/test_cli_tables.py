"""The command line reads well: every help page fits 80 columns with no option name cut
and booleans shown as flags; every measurement a task reports has a unit, and settings
stay apart from measurements."""

from __future__ import annotations

import pytest
import typer
from rich.console import Console
from typer.testing import CliRunner

import vistiff
from vistiff.cli import app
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


def _commands(command, path: list[str]):
    if hasattr(command, "commands"):  # a group
        for name, sub in command.commands.items():
            yield from _commands(sub, [*path, name])
    else:
        yield path


COMMANDS = list(_commands(typer.main.get_command(app), []))


@pytest.mark.parametrize("path", COMMANDS, ids=" ".join)
def test_every_help_page_reads_at_80_columns(path: list[str]) -> None:
    page = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "80"}).output
    assert "Usage:" in page and "<bool>" not in page and "…" not in page
    assert max(len(line) for line in page.splitlines()) <= 80


def test_the_walk_finds_the_groups_commands() -> None:
    assert {"train", "recipes", "eval"} <= {p[0] for p in COMMANDS}
    assert ["runs", "findings"] in COMMANDS and ["data", "export"] in COMMANDS


def test_every_figure_vistiff_eval_prints_has_a_unit() -> None:
    from vistiff.rl.evaluate import DISTURBED_KEYS, FORCE_KEYS

    keys = ("mean_return", "mean_stiffness", "peak_force", "mean_force", "controller_energy",
            "mean_calls", *FORCE_KEYS, "disturbed_rate", *DISTURBED_KEYS)
    assert not [k for k in keys if k not in UNITS]
