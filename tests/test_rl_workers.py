"""Experience collection in worker processes: what the learner stores and logs, resume
without repeated or lost rows, and failures that surface instead of hanging."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import TINY

torch = pytest.importorskip("torch")

from vistiff.rl.sac import HybridPolicy  # noqa: E402
from vistiff.rl.train import TrainConfig, load_checkpoint, train  # noqa: E402
from vistiff.rl.workers import (  # noqa: E402
    RolloutWorkers,
    WorkerError,
    check_workers,
    usable_cores,
    worker_seed,
)

pytestmark = pytest.mark.slow



def _config(**kw) -> TrainConfig:
    base = dict(task="lift", steps=450, random_steps=150, eval_every=10_000,
                eval_episodes=1, checkpoint_every=300, workers=2, sac=TINY)
    return TrainConfig(**{**base, **kw})


def _rows(path) -> list[dict[str, float]]:
    with open(path) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def test_a_worker_run_stores_every_call_and_updates_once_per_call(tmp_path) -> None:
    train(tmp_path / "run", _config(), show_progress=False)
    rows = _rows(tmp_path / "run" / "train.csv")
    state = load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    calls = int(rows[-1]["calls"])
    # Every call of every episode reached the buffer; each 150-step lift episode ends on
    # its budget, so the atomic steps are whole episodes.
    assert int(state["buffer"]["size"]) == calls
    assert [r["episode"] for r in rows] == list(range(1, len(rows) + 1))
    assert [r["atomic_steps"] for r in rows] == [150.0 * (i + 1) for i in range(len(rows))]
    # One update per call from the call that filled the first batch on.
    assert int(rows[-1]["updates"]) == calls - TINY["batch_size"] + 1
    # The per-primitive counts of each episode add up to its calls.
    per_episode = np.diff([0.0] + [r["calls"] for r in rows])
    used = [sum(v for k, v in r.items() if k.startswith("n_")) for r in rows]
    np.testing.assert_array_equal(used, per_episode)


def test_a_resumed_worker_run_neither_repeats_nor_loses_rows(tmp_path) -> None:
    run = tmp_path / "run"
    train(run, _config(steps=300), show_progress=False)
    first = _rows(run / "train.csv")
    train(run, resume=True, steps=750, show_progress=False)
    rows = _rows(run / "train.csv")
    np.testing.assert_array_equal([list(r.values()) for r in rows[:len(first)]],
                                  [list(r.values()) for r in first])  # NaNs compare equal
    assert [r["episode"] for r in rows] == list(range(1, 6))
    assert all(b["calls"] > a["calls"] and b["updates"] >= a["updates"]
               for a, b in zip(rows, rows[1:], strict=False))
    state = load_checkpoint(run / "checkpoint.pt")
    assert int(state["buffer"]["size"]) == int(rows[-1]["calls"])
    # The resumed workers draw new random streams: their first episode is not a replay.
    assert worker_seed(0, 2, 0) not in {worker_seed(0, 0, i) for i in range(2)}


def test_a_failing_worker_raises_with_its_traceback() -> None:
    dims = (15, 6, 9, 8)
    with (RolloutWorkers(1, {"task": "lift", "no_such_option": 1}, dims, seed=0) as workers,
          pytest.raises(WorkerError, match="no_such_option")):
        workers.next_episode()


def test_workers_play_the_published_policy() -> None:
    """A policy whose task head always picks "close" makes every call a close."""
    dims = (15, 6, 9, 8)
    policy = HybridPolicy(*dims)
    with torch.no_grad():
        last = policy.task[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0, 0, 0, 0, 0, 50.0]))
    with RolloutWorkers(1, {"task": "lift"}, dims, seed=0) as workers:
        workers.publish(policy)
        first = workers.next_episode()  # may have started before the weights came
        second = workers.next_episode()
    assert len(first.transitions) > 0
    assert {t[1] for t in second.transitions} == {5}
    assert sum(second.atomic) == 150


def test_worker_counts_are_checked() -> None:
    with pytest.raises(ValueError, match="workers"):
        check_workers(0)
    with pytest.warns(RuntimeWarning, match="usable CPU cores"):
        check_workers(usable_cores() + 1)
    with pytest.raises(ValueError, match="workers"):
        TrainConfig(task="lift", workers=-1)
    assert worker_seed(3, 10, 1) == worker_seed(3, 10, 1) != worker_seed(3, 10, 0)


def test_workers_exit_when_their_learner_is_killed(tmp_path) -> None:
    script = ("import time\n"
              "from vistiff.rl.workers import RolloutWorkers\n"
              "if __name__ == '__main__':\n"
              "    w = RolloutWorkers(1, {'task': 'lift'}, (15, 6, 9, 8), seed=0)\n"
              "    print(w.procs[0].pid, flush=True)\n"
              "    time.sleep(120)\n")
    (tmp_path / "learner.py").write_text(script)
    learner = subprocess.Popen([sys.executable, str(tmp_path / "learner.py")],
                               stdout=subprocess.PIPE, text=True)
    worker = int(learner.stdout.readline())
    learner.send_signal(signal.SIGKILL)  # no clean-up runs in the learner
    learner.wait()
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and _alive(worker):
        time.sleep(0.5)
    assert not _alive(worker)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False
