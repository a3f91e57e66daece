"""Output folders are never half-written: experiments and ``vistiff demo`` write into a
staging folder beside ``--out`` and rename it when done; an existing ``--out`` is
replaced only with ``--force``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from vistiff.cli import app
from vistiff.errors import InvalidArgumentError
from vistiff.experiments.output import staged_output


@staged_output
def _writer(out, fail: bool = False):
    (out / "metrics.json").write_text("{}")
    if fail:
        raise RuntimeError("interrupted")
    (out / "report.md").write_text("done")
    return sorted(p.name for p in out.iterdir())


def test_a_run_is_renamed_into_place_only_when_it_returns(tmp_path) -> None:
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="interrupted"):
        _writer(out, fail=True)
    assert not out.exists() and list(tmp_path.iterdir()) == []  # no staging left behind
    assert _writer(out) == ["metrics.json", "report.md"]
    assert (out / "report.md").read_text() == "done"
    with pytest.raises(InvalidArgumentError, match="exists; pass force=True"):
        _writer(out)
    (out / "report.md").write_text("old")
    _writer(out, force=True)
    assert (out / "report.md").read_text() == "done"


@pytest.mark.parametrize("command", [["experiment", "cut", "--quick"], ["demo", "--quick"]])
def test_the_cli_refuses_an_existing_out_before_running(tmp_path, command) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    res = CliRunner().invoke(app, [*command, "--out", str(out)])
    assert res.exit_code == 2 and "--force" in res.output, res.output
    assert (out / "keep.txt").read_text() == "mine"


@pytest.mark.slow
def test_an_experiment_killed_mid_run_leaves_no_out(tmp_path) -> None:
    """SIGKILL during `vistiff experiment force --quick`: nothing carries the final name
    (only the hidden staging folder beside it remains)."""
    out = tmp_path / "force"
    child = subprocess.Popen([sys.executable, "-c", "from vistiff.cli import app; app()",
                              "experiment", "force", "--quick", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not any(p.name.startswith(".force.") for p in tmp_path.iterdir()):
        assert time.monotonic() < deadline and child.poll() is None
        time.sleep(0.1)
    time.sleep(3.0)  # well into the run
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    assert not out.exists()
    assert all(p.name.startswith(".force.") for p in tmp_path.iterdir())
