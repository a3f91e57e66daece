"""Exact resume, tested once for every feature a checkpoint carries.

One small run with every learner feature on (demonstrations and their batch share,
behaviour cloning, layer-normed critics, an averaged actor, oracle labels) trains whole,
and the same run trains in three legs: stopped by its clock at the end of the
demonstration, extended by steps, then resumed from a checkpoint rewritten as version 1
wrote it (counters as a plain dict, no digest). Each test checks one thing the split run
must share with the whole one. Two more runs differ from the whole one in one feature
each, to show what that feature changes and what it leaves alone.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from helpers import TINY, check_lift_labels

torch = pytest.importorskip("torch")

from vistiff.errors import UncheckedDataWarning  # noqa: E402
from vistiff.rl.pamdp import make_env  # noqa: E402
from vistiff.rl.train import TrainConfig, load_agent, load_checkpoint, train  # noqa: E402

pytestmark = pytest.mark.slow

FEATURES = {"demo_episodes": 1, "demo_fraction": 0.5, "oracle_labels": 0.25,
            "sac": {**TINY, "critic_layer_norm": True, "bc_weight": 1.0, "actor_ema": 0.1}}


def _config(**kw) -> TrainConfig:
    base = dict(task="lift", steps=600, seed=3, random_steps=150, eval_every=10_000,
                eval_episodes=1, checkpoint_every=150, **FEATURES)
    return TrainConfig(**{**base, **kw})


def _as_version_1(path: Path) -> None:
    """Rewrite a checkpoint as version 1 wrote it: counters as a plain dict in another
    order, and no digest (its ten train columns: see the test of the rows)."""
    state = torch.load(path, weights_only=True)
    c = state["counters"]
    state["counters"] = {k: c[k] for k in ("next_ckpt", "next_eval", "wall", "episodes",
                                           "calls", "atomic")}
    state["version"] = 1
    del state["digest"]
    torch.save(state, path)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("resume")
    out = {"clock_stop": None}
    train(root / "whole", _config(), show_progress=False)
    out["clock_stop"] = train(root / "split", _config(max_wall_s=1e-3), show_progress=False)
    train(root / "split", resume=True, steps=300, max_wall_s=1e4, show_progress=False)
    _as_version_1(root / "split" / "checkpoint.pt")
    with pytest.warns(UncheckedDataWarning, match="without a digest"):
        train(root / "split", resume=True, steps=600, show_progress=False)
    train(root / "no_average", _config(sac={**FEATURES["sac"], "actor_ema": None}),
          show_progress=False)
    train(root / "no_labels", _config(oracle_labels=0.0), show_progress=False)
    out.update({name: root / name for name in ("whole", "split", "no_average", "no_labels")})
    return out


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "train.csv") as f:
        return list(csv.DictReader(f))


def test_the_clock_stops_the_first_leg_at_an_episode_end(runs) -> None:
    steps = runs["clock_stop"]["atomic_steps"]
    assert steps < 600 and steps % 150 == 0  # lift's episodes end on their 150-step budget
    config, _ = load_agent(runs["split"])
    assert config.max_wall_s == 1e4 and config.steps == 600


def test_the_split_run_ends_with_the_whole_runs_parameters(runs) -> None:
    _, whole = load_agent(runs["whole"])
    _, split = load_agent(runs["split"])
    assert whole.updates == split.updates > 0
    np.testing.assert_array_equal(whole.parameters_vector(), split.parameters_vector())


def test_the_split_run_ends_with_the_whole_runs_actor_average(runs) -> None:
    _, whole = load_agent(runs["whole"])
    _, split = load_agent(runs["split"])
    assert split.acting_policy is split.policy_average
    for w, s in zip(whole.policy_average.parameters(), split.policy_average.parameters(),
                    strict=True):
        np.testing.assert_array_equal(w.detach().numpy(), s.detach().numpy())


@pytest.mark.parametrize("part", ["buffer", "labels"])
def test_the_split_run_ends_with_the_whole_runs_buffers(runs, part: str) -> None:
    whole, split = (load_checkpoint(runs[r] / "checkpoint.pt")[part] for r in ("whole",
                                                                              "split"))
    assert set(whole) == set(split)
    for key in whole:
        a, b = whole[key], split[key]
        if isinstance(a, torch.Tensor):
            np.testing.assert_array_equal(a.numpy(), b.numpy())
        else:
            assert a == b, key


def test_the_demonstrations_stay_in_the_buffer_once(runs) -> None:
    state = load_checkpoint(runs["split"] / "checkpoint.pt")
    demo_rows = [r for r in _rows(runs["split"]) if r["demo"] == "1.0"]
    assert len(demo_rows) == 1  # played once, not again on resume
    assert int(state["buffer"]["kept"]) == int(float(demo_rows[0]["calls"])) > 0


def test_the_split_runs_log_neither_repeats_nor_loses_rows(runs) -> None:
    rows, whole = _rows(runs["split"]), _rows(runs["whole"])
    assert [float(r["atomic_steps"]) for r in rows] == [150.0, 300.0, 450.0, 600.0]
    for a, b in zip(whole, rows, strict=True):
        assert {k: v for k, v in a.items() if k != "wall_s"} == \
            {k: v for k, v in b.items() if k != "wall_s"}


def test_version_1_rows_come_back_with_the_later_columns_empty(runs) -> None:
    from vistiff.rl.checkpoint import restore
    from vistiff.rl.runlog import TRAIN_COLUMNS
    from vistiff.rl.train import _learner

    config, _ = load_agent(runs["no_labels"])
    state = load_checkpoint(runs["no_labels"] / "checkpoint.pt")
    full = state["rows"]["train"].numpy()
    state["rows"]["train"] = state["rows"]["train"][:, :10]  # version 1's ten columns
    env = make_env(**config.env_kwargs())
    agent, buffer, rng = _learner(env, config, state)
    _, rows = restore(state, agent, buffer, rng, None)
    got = np.array(rows["train"])
    assert got.shape == (len(full), len(TRAIN_COLUMNS))
    np.testing.assert_array_equal(got[:, :10], full[:, :10])
    assert np.isnan(got[:, 10:]).all()


def test_acting_with_the_average_changes_no_update(runs) -> None:
    _, whole = load_agent(runs["whole"])
    _, plain = load_agent(runs["no_average"])
    assert plain.acting_policy is plain.policy
    np.testing.assert_array_equal(whole.parameters_vector(), plain.parameters_vector())


def test_the_labels_change_what_is_learned(runs) -> None:
    _, whole = load_agent(runs["whole"])
    _, none = load_agent(runs["no_labels"])
    assert not np.array_equal(whole.parameters_vector(), none.parameters_vector())
    assert "labels" not in load_checkpoint(runs["no_labels"] / "checkpoint.pt")


def test_every_own_call_is_labelled_at_its_state(runs) -> None:
    """Every call after the demonstrations is labelled, at its own state, and each grasp
    label aims 5 mm below the cube the observation shows."""
    check_lift_labels(load_checkpoint(runs["split"] / "checkpoint.pt"))


def test_bad_resume_limits_are_refused_before_anything_changes(runs) -> None:
    before = (runs["split"] / "checkpoint.pt").read_bytes()
    for bad in (0.0, float("nan")):
        with pytest.raises(ValueError, match="max_wall_s"):
            train(runs["split"], resume=True, max_wall_s=bad, show_progress=False)
    assert (runs["split"] / "checkpoint.pt").read_bytes() == before
    with pytest.raises(ValueError, match="resumed run"):
        train(runs["split"].parent / "new", _config(), max_wall_s=10.0, show_progress=False)
