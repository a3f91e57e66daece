"""Progress when the output is piped: plain lines, one per tenth and per new stage."""

from __future__ import annotations

import io

from vistiff._progress import PlainProgress, progress


def test_plain_progress_writes_a_line_per_tenth_and_per_stage() -> None:
    out = io.StringIO()
    with PlainProgress(out) as p:
        task = p.add_task("groove: teaching", total=20)
        for i in range(20):
            if i == 5:
                p.update(task, description="groove: trials")
            p.advance(task)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("groove: teaching 0/20")
    assert sum(line.startswith("groove: trials") for line in lines) == 1 + 8  # stage + 8 tenths
    assert lines[-1].startswith("groove: trials 20/20")
    assert len(lines) == 1 + 2 + 1 + 8  # start, 2 tenths, new stage, the other 8 tenths


def test_a_pipe_gets_plain_lines_and_a_hidden_bar_gets_nothing(capsys) -> None:
    assert isinstance(progress(True), PlainProgress)  # pytest's capture is not a terminal
    with progress(False) as p:
        p.advance(p.add_task("x", total=3), 3)
    assert capsys.readouterr().out == ""
