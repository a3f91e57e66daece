"""HRL evaluation episodes as demonstrations: ``vistiff eval --record`` and its exports.

The file is checked against what ``run_episode`` summarises of the same episodes from the
environment's own ``info`` dicts (not from the recorder), and against the scene itself.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from vistiff.data import load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.rl.evaluate import random_policy
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env
from vistiff.rl.primitives import ORIENTATION_STIFFNESS
from vistiff.rl.record import EpisodeRecorder, record_evaluation

SEED = 3


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two lift episodes of the scripted oracle, adaptive impedance primitives."""
    tmp = tmp_path_factory.mktemp("record")
    env = make_env("lift", method="impedance")
    res = record_evaluation(env, PrimitiveOracle(env), 2, SEED, tmp / "episodes.h5")
    return tmp, env, res


def test_every_atomic_step_is_recorded_as_run_episode_saw_it(recorded) -> None:
    tmp, env, res = recorded
    demos = load_demos(tmp / "episodes.h5", allow_incomplete=False)
    assert [d.attrs["seed"] for d in demos] == [SEED, SEED + 1]
    for demo, ep in zip(demos, res["episodes"], strict=True):
        names = list(demo.attrs["primitive_names"])
        assert names == list(env.names) and len(demo) == env.budget == 150
        np.testing.assert_array_equal(demo["cmd_stiffness"][:, :3], ep["stiffness_steps"])
        np.testing.assert_array_equal(demo["cmd_stiffness"][:, 3:], ORIENTATION_STIFFNESS)
        assert [names[i] for i in demo["primitive"]] == ep["primitive_steps"]
        assert [names[i] for i in demo.calls["primitive"]] == ep["sequence"]
        np.testing.assert_allclose(demo.calls["affordance"], ep["affordance"])
        assert demo.calls["primitive_success"].astype(bool).tolist() == ep["primitive_success"]
        assert demo["reward"].sum() == pytest.approx(ep["return"], rel=1e-12)
        assert demo.calls["reward"].sum() == pytest.approx(ep["return"], rel=1e-12)
        assert bool(demo.attrs["success"]) == ep["success"]
        np.testing.assert_allclose(demo["time"], 0.05 * np.arange(1, 151), atol=1e-9)
        # the call index counts up by one at each call's first step
        first = demo.calls["first_step"]
        assert first[0] == 0 and np.all(np.diff(first) == demo.calls["atomic_steps"][:-1])
        np.testing.assert_array_equal(np.repeat(np.arange(len(first)),
                                                demo.calls["atomic_steps"]),
                                      demo["primitive_call"])
        # a lift: the TCP travelled, the gripper was commanded shut and opened
        assert np.ptp(demo["tcp_pos"], axis=0).max() > 0.05
        assert set(np.round(demo["cmd_gripper"], 3)) == {0.0, 0.08}
    assert np.ptp(np.concatenate([d["cmd_stiffness"][:, :3] for d in demos])) > 1.0
    # the last sample is the scene as the evaluation left it
    np.testing.assert_array_equal(demos[-1]["tcp_pos"][-1], env.task.robot.tcp_pose()[0])
    assert env.observers == []  # the recorder let go of the environment


def test_open_close_and_atomic_calls_hold_the_stiffness_run_episode_says(tmp_path) -> None:
    """A random policy calls every primitive; open and close hold the commanded stiffness."""
    env = make_env("lift", method="impedance")
    res = record_evaluation(env, random_policy(env, seed=0), 1, 7, tmp_path / "r.h5")
    (demo,), (ep,) = load_demos(tmp_path / "r.h5"), res["episodes"]
    assert {"open", "close", "atomic", "reach"} <= set(ep["sequence"])
    np.testing.assert_array_equal(demo["cmd_stiffness"][:, :3], ep["stiffness_steps"])
    assert [env.names[i] for i in demo["primitive"]] == ep["primitive_steps"]
    assert demo["reward"].sum() == pytest.approx(ep["return"], rel=1e-12)


def test_an_episode_cut_short_is_kept_marked_incomplete(tmp_path) -> None:
    env = make_env("lift", method="impedance")
    oracle = PrimitiveOracle(env)
    obs, _ = env.reset(seed=0)
    with EpisodeRecorder(env, tmp_path / "e.h5") as rec:
        obs, *_ = env.step(oracle(obs))  # attached mid-episode: not recorded
        obs, _ = env.reset(seed=1)
        for _ in range(3):
            obs, *_ = env.step(oracle(obs))
        steps = env.steps
    assert rec.written == ["demo_0"]
    (demo,) = load_demos(tmp_path / "e.h5")
    assert not demo.attrs["complete"] and len(demo) == steps and len(demo.calls["params"]) == 3
    assert demo.attrs["seed"] == 1
    with pytest.raises(InvalidArgumentError, match="not recorded to its end"):
        load_demos(tmp_path / "e.h5", allow_incomplete=False)


def test_recorded_episodes_export_to_lerobot_and_robomimic(recorded, tmp_path) -> None:
    datasets = pytest.importorskip("datasets")
    lerobot = pytest.importorskip("vistiff.data.lerobot")
    from vistiff.data.robomimic import export_robomimic

    tmp, env, res = recorded
    demos = load_demos(tmp / "episodes.h5")
    info = lerobot.export_lerobot(tmp / "episodes.h5", tmp_path / "ds")
    assert info["fps"] == 20 and info["vistiff"]["primitive_names"] == list(env.names)
    paths = sorted(str(p) for p in (tmp_path / "ds" / "data").glob("*/*.parquet"))
    ds = datasets.Dataset.from_parquet(paths, features=lerobot.hf_features(info["features"]))
    ds = ds.with_format("numpy")
    cat = {k: np.concatenate([d[k] for d in demos]) for k in ("primitive", "primitive_call",
                                                              "reward", "cmd_stiffness")}
    np.testing.assert_array_equal(ds["action.primitive"], cat["primitive"])
    np.testing.assert_array_equal(ds["action.primitive_call"], cat["primitive_call"])
    np.testing.assert_array_equal(ds["action.stiffness"], cat["cmd_stiffness"].astype("f4"))
    np.testing.assert_array_equal(ds["next.reward"], cat["reward"].astype("f4"))
    assert np.asarray(ds["next.done"]).sum() == 2
    np.testing.assert_array_equal(
        np.asarray(ds["action.primitive_params"])[:150],
        demos[0].calls["params"][demos[0]["primitive_call"]].astype("f4"))
    import pandas as pd

    calls = pd.read_parquet(tmp_path / "ds" / lerobot.CALLS_PATH)
    assert len(calls) == sum(len(e["sequence"]) for e in res["episodes"])

    export_robomimic(tmp / "episodes.h5", tmp_path / "rm.hdf5")
    with h5py.File(tmp_path / "rm.hdf5") as f:
        env_args = json.loads(f["data"].attrs["env_args"])
        assert env_args["env_kwargs"]["primitive_names"] == list(env.names)
        for i, ep in enumerate(res["episodes"]):
            g = f[f"data/demo_{i}"]
            assert g["rewards"][()].sum() == pytest.approx(ep["return"], rel=1e-12)
            assert [env.names[j] for j in g["calls/primitive"][()]] == ep["sequence"]
            np.testing.assert_array_equal(g["action_dict/stiffness"][:, :3],
                                          ep["stiffness_steps"])


def test_eval_record_writes_episodes_that_data_info_summarises(tmp_path) -> None:
    pytest.importorskip("torch")
    from typer.testing import CliRunner

    from vistiff.cli import app
    from vistiff.rl.train import TrainConfig, train

    run = CliRunner().invoke
    train(tmp_path / "run", TrainConfig(task="lift", steps=300, random_steps=300,
                                        eval_every=10_000, eval_episodes=1,
                                        sac={"hidden": 32, "batch_size": 16}),
          show_progress=False)
    out = tmp_path / "rec"
    args = ["eval", str(tmp_path / "run"), "--episodes", "1", "--record", str(out), "--json"]
    result = run(app, args)
    assert result.exit_code == 0, result.output
    figures = json.loads(result.output)
    assert json.loads((out / "eval.json").read_text()) == figures
    (demo,) = load_demos(out / "episodes.h5")
    assert demo.attrs["device"] == "policy:impedance"
    assert len(demo.calls["primitive"]) == figures["mean_calls"]
    summary = json.loads(run(app, ["data", "info", str(out / "episodes.h5"), "--json"]).output)
    assert summary["calls"] == len(demo.calls["primitive"])
    assert summary["mean_return"] == pytest.approx(figures["mean_return"], rel=1e-9)
    again = run(app, args)
    assert again.exit_code == 2 and "--force" in again.output
    assert run(app, [*args, "--force"]).exit_code == 0
