"""The hrl grid as Ray Tune trials: a 2-trial grid on local Ray, a failed trial restored
from its checkpoint, and clear errors for a wrong address or a missing Ray."""

from __future__ import annotations

import csv
import sys
import time

import pytest
from helpers import TINY
from typer.testing import CliRunner

pytest.importorskip("torch")

from vistiff.cli import app  # noqa: E402
from vistiff.rl.train import TrainConfig, load_checkpoint  # noqa: E402

pytestmark = pytest.mark.slow



def _episodes(path) -> list[float]:
    with open(path) as f:
        return [float(r["episode"]) for r in csv.DictReader(f)]


def test_a_two_trial_grid_trains_and_tune_restores_a_failed_trial(tmp_path) -> None:
    pytest.importorskip("ray.tune")
    import ray

    from vistiff.rl import ray_grid

    runs = {f"lift-impedance-s{s}": TrainConfig(
        task="lift", steps=450, seed=s, random_steps=150, eval_every=10**6, eval_episodes=1,
        checkpoint_every=150, sac=TINY) for s in (0, 1)}
    ray_grid.connect("local")
    try:
        res = ray_grid.run_grid(runs, tmp_path / "runs", tmp_path / "ray",
                                crash_after_checkpoints=1)
    finally:
        ray.shutdown()
    for name, cfg in runs.items():
        run = tmp_path / "runs" / name
        # Each trial crashed after its first checkpoint; Tune restarted it from there.
        assert res[name]["restored"] is True and res[name]["done"] is True
        assert _episodes(run / "train.csv") == [1.0, 2.0, 3.0]  # none repeated or lost
        state = load_checkpoint(run / "checkpoint.pt")
        assert state["counters"]["atomic"] == cfg.steps
        assert (run / "policy.npz").is_file()
    assert any((tmp_path / "ray" / "hrl").iterdir())


def test_an_unreachable_address_is_an_error_not_a_hang() -> None:
    pytest.importorskip("ray.tune")
    from vistiff.rl import ray_grid

    t = time.perf_counter()
    with pytest.raises(ray_grid.RayUnavailableError, match="127.0.0.1:1"):
        ray_grid.connect("127.0.0.1:1")
    assert time.perf_counter() - t < 30.0
    with pytest.raises(ValueError, match="HOST:PORT"):
        ray_grid.connect("no-port-here")


def test_ray_missing_names_the_extra(monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
    monkeypatch.setitem(sys.modules, "ray.tune", None)
    result = CliRunner().invoke(app, ["experiment", "hrl", "--ray", "local", "--quick",
                                      "--out", str(tmp_path / "x")])
    assert result.exit_code == 1
    assert 'pip install "vistiff[distributed]"' in " ".join(result.output.split())
