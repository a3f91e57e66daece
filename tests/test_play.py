"""``vistiff play``: a saved skill replayed on a backend through the safety layer."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from vistiff.backends import SimBackend
from vistiff.backends.factory import make_backend
from vistiff.backends.play import dry_run, play, producer
from vistiff.cli import app
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer, load_skill, save_skill

PERIOD = 2.0
CENTRE = np.array([0.45, 0.0, 0.30])


def _circle_skill(path) -> PeriodicSkillPlayer:
    """A 4 cm circle in the horizontal plane at 800 N/m, learned by a periodic DMP."""
    t = np.arange(0.0, 2 * PERIOD, 0.002)
    phase = 2 * np.pi * t / PERIOD
    y = np.column_stack([CENTRE[0] + 0.04 * np.cos(phase), CENTRE[1] + 0.04 * np.sin(phase),
                         np.full_like(t, CENTRE[2]), *(np.full_like(t, 800.0),) * 3])
    player = PeriodicSkillPlayer(PeriodicDMP(6).fit(t, y, omega=2 * np.pi / PERIOD),
                                 TOOL_DOWN, (100.0, 2000.0), 50.0)
    save_skill(path, player)
    return player


def test_play_reaches_the_start_then_follows_the_learned_circle(tmp_path) -> None:
    path = tmp_path / "skill.npz"
    _circle_skill(path)
    with SimBackend("empty") as robot:
        radii = []
        robot.task.add_step_hook(lambda task: radii.append(
            np.linalg.norm(task.robot.tcp_pose()[0][:2] - CENTRE[:2])))
        result = play(path, robot, duration=6.0)
    assert result["ticks"] == 6000
    # Over the last full period the TCP circles the centre at the learned 4 cm radius.
    last = np.array(radii[-int(PERIOD * 1000):])
    assert abs(last.mean() - 0.04) < 0.004 and last.std() < 0.004


def test_dry_run_moves_nothing_and_shows_the_limited_commands(tmp_path) -> None:
    path = tmp_path / "skill.npz"
    _circle_skill(path)
    with SimBackend("empty") as robot:
        before = robot.state().position
        pairs = dry_run(load_skill(path), robot, n=3)
        after = robot.state().position
    np.testing.assert_array_equal(before, after)
    requested, sent = pairs[0]
    assert np.linalg.norm(requested.position - before) > 0.1  # the start is far away
    # What would be sent moves one period's worth at most (0.5 m/s × 1 ms).
    assert np.linalg.norm(sent.position - before) <= 0.5 * 0.001 + 1e-9


def test_cli_play_and_dry_run(tmp_path) -> None:
    path = tmp_path / "skill.npz"
    _circle_skill(path)
    runner = CliRunner()
    result = runner.invoke(app, ["play", str(path), "--dry-run", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert len(rows) == 5 and set(rows[0]) == {"requested", "sent"}
    result = runner.invoke(app, ["play", str(path), "--duration", "0.5", "--json"])
    assert result.exit_code == 0 and json.loads(result.output)["ticks"] == 500


def test_bad_backends_and_unplayable_skills_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="sim.*franky.*panda-py"):
        make_backend("ur5")
    with pytest.raises(ValueError, match="--host"):
        make_backend("franky")
    dmp = PeriodicDMP(2).fit(np.linspace(0, 1, 100), np.zeros((100, 2)), omega=6.0)
    with pytest.raises(ValueError, match="periodic-skill"):
        producer(dmp, 0.001)
    result = CliRunner().invoke(app, ["play", str(tmp_path / "x.npz"), "--backend", "ur5"])
    assert result.exit_code == 2 and "sim" in result.output
