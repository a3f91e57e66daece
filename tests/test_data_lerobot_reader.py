"""An exported dataset read by the real LeRobot reader, compared with the source frame for frame.

LeRobot imports torchvision, which has no build for the CPU torch pinned in vistiff's own
venv; so ``.ci/run`` builds a second venv, ``.ci-lerobot-venv`` (torch, torchvision and
``lerobot-dataset``), and the test runs ``tests/lerobot_reader.py`` with its Python:
``LeRobotDataset(repo_id, root=DIR)``, offline, item by item. Skipped, with the reason,
where that venv does not exist.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_data_lerobot import _record

from vistiff.data import load_demos
from vistiff.data.lerobot import export_lerobot

ROOT = Path(__file__).resolve().parents[1]
READER = ROOT / ".ci-lerobot-venv" / "bin" / "python"
pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    not READER.exists(), reason=f"no LeRobot reader venv at {READER.parent.parent} (.ci/run "
                                "builds it: torch, torchvision and lerobot-dataset)")]

#: Each feature's source fields, in order (docs/data.md).
SOURCE = {"observation.state": ("tcp_pos", "tcp_quat", "tcp_twist"),
          "observation.wrench": ("wrench",), "action.pose": ("cmd_pos", "cmd_quat"),
          "action.stiffness": ("cmd_stiffness",), "action.gripper": ("gripper",)}


def _read_with_lerobot(source: Path, tmp: Path) -> tuple[list, dict, dict]:
    """Export ``source``, read the dataset with LeRobot in the reader venv; returns the
    source demos and what LeRobot read (frames.npz, read.json)."""
    export_lerobot(source, tmp / "ds")
    out = tmp / "read"
    out.mkdir()
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(tmp / "hf")}
    env.pop("PYTHONPATH", None)  # the reader venv sees nothing of vistiff's
    proc = subprocess.run([str(READER), str(ROOT / "tests" / "lerobot_reader.py"),
                           str(tmp / "ds"), str(out)], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    frames = dict(np.load(out / "frames.npz"))
    return load_demos(source), frames, json.loads((out / "read.json").read_text())


@pytest.fixture(scope="module")
def read(tmp_path_factory):
    """Two lift demonstrations of 0.6 s at 100 Hz, as LeRobot read their export."""
    tmp = tmp_path_factory.mktemp("lerobot_reader")
    _record(tmp / "demos.h5", episodes=2, seconds=0.6)
    return _read_with_lerobot(tmp / "demos.h5", tmp)


def test_lerobot_reads_every_frame_of_every_feature_as_the_source_holds_it(read) -> None:
    demos, frames, meta = read
    print(f"read with {meta['package']} {meta['version']}")
    for key, fields in SOURCE.items():
        expected = np.concatenate([np.column_stack([d[f].reshape(len(d), -1) for f in fields])
                                   for d in demos]).astype(np.float32)
        got = frames[key].reshape(len(expected), -1)
        np.testing.assert_array_equal(got, expected, err_msg=key)
    flat = np.column_stack([frames[k].reshape(len(frames[k]), -1)
                            for k in ("action.pose", "action.stiffness", "action.gripper")])
    np.testing.assert_array_equal(frames["action"], flat)
    # Frame, episode and dataset indices, and time since each episode's start.
    lengths = [len(d) for d in demos]
    np.testing.assert_array_equal(frames["episode_index"], np.repeat([0, 1], lengths))
    np.testing.assert_array_equal(frames["frame_index"],
                                  np.concatenate([np.arange(n) for n in lengths]))
    np.testing.assert_array_equal(frames["index"], np.arange(sum(lengths)))
    t = np.concatenate([d["time"] - d["time"][0] for d in demos])
    np.testing.assert_allclose(frames["timestamp"], t, atol=1e-6)


def test_lerobot_sees_the_source_episodes_rate_features_and_task(read) -> None:
    demos, frames, meta = read
    lengths = [len(d) for d in demos]
    assert meta["fps"] == demos[0].attrs["record_hz"] == 100
    assert meta["num_episodes"] == 2 and meta["num_frames"] == sum(lengths)
    starts = np.cumsum([0, *lengths])
    assert meta["episodes"] == {"episode_index": [0, 1], "length": lengths,
                                "dataset_from_index": starts[:-1].tolist(),
                                "dataset_to_index": starts[1:].tolist()}
    feats = meta["features"]
    assert feats["action.stiffness"]["names"] == ["kx", "ky", "kz", "krx", "kry", "krz"]
    for key, fields in SOURCE.items():
        width = sum(demos[0][f].reshape(len(demos[0]), -1).shape[1] for f in fields)
        assert feats[key]["shape"] == [width] and len(feats[key]["names"]) == width, key
    assert meta["video_keys"] == []
    assert set(meta["tasks"]) == {next(iter(meta["task_index"]))}
    assert meta["tasks"][0].startswith("lift: ")
    k = np.concatenate([d["cmd_stiffness"] for d in demos]).astype(np.float32)
    np.testing.assert_allclose(meta["stats_mean"]["action.stiffness"], k.mean(0), rtol=1e-6)


def test_a_window_of_episode_1_is_padded_at_its_start_as_lerobot_pads(read) -> None:
    """``episodes=[1]`` with stiffness at t−1/fps, t, t+1/fps: the edge frame repeats and
    is flagged; inside the episode the window is the neighbouring source frames."""
    demos, frames, meta = read
    k = demos[1]["cmd_stiffness"].astype(np.float32)
    n = len(k)
    assert meta["subset_frames"] == n
    np.testing.assert_array_equal(frames["window.index"], len(demos[0]) + np.arange(n))
    prev, nxt = np.r_[0, np.arange(n - 1)], np.r_[np.arange(1, n), n - 1]
    np.testing.assert_array_equal(frames["window.action.stiffness"],
                                  np.stack([k[prev], k, k[nxt]], axis=1))
    pad = np.zeros((n, 3), dtype=bool)
    pad[0, 0] = pad[-1, 2] = True
    np.testing.assert_array_equal(frames["window.action.stiffness_is_pad"], pad)


def test_recorded_policy_episodes_keep_primitive_calls_rewards_and_done(tmp_path) -> None:
    """``vistiff eval --record`` episodes (a random policy, 20 atomic steps each): LeRobot
    reads the integer, boolean and per-call features as recorded."""
    from vistiff.rl.evaluate import random_policy
    from vistiff.rl.pamdp import make_env
    from vistiff.rl.record import record_evaluation

    env = make_env("lift", method="impedance", budget=20)
    record_evaluation(env, random_policy(env, seed=0), 2, 7, tmp_path / "episodes.h5")
    demos, frames, meta = _read_with_lerobot(tmp_path / "episodes.h5", tmp_path)
    cat = lambda key: np.concatenate([d[key] for d in demos])  # noqa: E731
    np.testing.assert_array_equal(frames["action.primitive"], cat("primitive"))
    np.testing.assert_array_equal(frames["action.primitive_call"], cat("primitive_call"))
    np.testing.assert_array_equal(frames["next.reward"], cat("reward").astype(np.float32))
    params = np.concatenate([d.calls["params"][d["primitive_call"]] for d in demos])
    np.testing.assert_array_equal(frames["action.primitive_params"], params.astype(np.float32))
    assert frames["next.done"].dtype == bool
    np.testing.assert_array_equal(np.flatnonzero(frames["next.done"]),
                                  np.cumsum([len(d) for d in demos]) - 1)
    assert meta["features"]["action.primitive"]["dtype"] == "int64"


def _variability_k(paths: list[np.ndarray], k_max: float = 2000.0) -> list[np.ndarray]:
    """Calinon's inverse-variance stiffness, written out here from its definition (not
    through vistiff.skills): each path resampled to 400 phase samples, per axis
    k = k_max·σ²_ref/max(σ², σ²_ref) with σ²_ref the 10th percentile (+1e-8), then
    resampled back to each path's length; (T_i, 3) N/m per path."""
    grid = np.linspace(0.0, 1.0, 400)
    on_grid = np.stack([[np.interp(grid, np.linspace(0, 1, len(p)), p[:, j]) for j in range(3)]
                        for p in paths])  # (episodes, 3, 400)
    var = on_grid.var(axis=0)
    ref = np.percentile(var, 10, axis=1, keepdims=True) + 1e-8
    k = k_max * ref / np.maximum(var, ref)
    return [np.stack([np.interp(np.linspace(0, 1, len(p)), grid, kj) for kj in k], axis=1)
            for p in paths]


def test_a_dataset_written_by_lerobot_without_stiffness_imports_and_fits(tmp_path) -> None:
    """LeRobot's own writer (``LeRobotDataset.create``/``add_frame``/``save_episode``) makes
    three circles with ``observation.state`` (ee.x ee.y ee.z) and a flat ``action`` (pose
    and gripper), no stiffness; ``vistiff data import --stiffness variability`` reads them
    back frame for frame, with the variability stiffness, and a periodic DMP fits one."""
    from typer.testing import CliRunner

    from vistiff.cli import app
    from vistiff.skills import PeriodicDMP

    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(tmp_path / "hf")}
    env.pop("PYTHONPATH", None)  # the reader venv sees nothing of vistiff's
    proc = subprocess.run([str(READER), str(ROOT / "tests" / "lerobot_writer.py"),
                           str(tmp_path / "ds"), str(tmp_path / "written.json")], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    written = json.loads((tmp_path / "written.json").read_text())
    print(f"written with {written['package']} {written['version']}")
    assert "stiffness" not in json.dumps(written["features"])
    res = CliRunner().invoke(app, ["data", "import", str(tmp_path / "ds"), "--format",
                                   "lerobot", "--out", str(tmp_path / "x.h5"),
                                   "--stiffness", "variability"])
    assert res.exit_code == 0, res.output
    assert "tcp_twist (= 0)" in res.output and "wrench (= 0)" in res.output
    demos = load_demos(tmp_path / "x.h5")
    eps = written["episodes"]
    assert [len(d) for d in demos] == [e["length"] for e in eps] == [300, 320, 340]
    actions = [np.asarray(e["action"]) for e in eps]
    for d, e, a in zip(demos, eps, actions, strict=True):
        assert d.attrs["task"] == e["task"] and d.attrs["record_hz"] == written["fps"]
        np.testing.assert_allclose(d["time"], np.arange(len(d)) / written["fps"], atol=1e-6)
        np.testing.assert_array_equal(d["tcp_pos"], np.asarray(e["observation.state"]))
        np.testing.assert_array_equal(d["cmd_pos"], a[:, :3])
        np.testing.assert_allclose(d["cmd_quat"], a[:, 3:7], atol=1e-6)  # renormalised
        np.testing.assert_allclose(d["tcp_quat"], d["cmd_quat"])  # the state has none
        np.testing.assert_array_equal(d["gripper"], a[:, 7])
        np.testing.assert_array_equal(d["wrench"], 0.0)
    for d, k in zip(demos, _variability_k([a[:, :3] for a in actions]), strict=True):
        np.testing.assert_allclose(d["cmd_stiffness"][:, :3], k, rtol=1e-9, atol=1e-6)
        np.testing.assert_array_equal(d["cmd_stiffness"][:, 3:], 200.0)
    # The radii differ, so x and y spread (stiffness dips), z never does (stays at the top).
    k = np.concatenate([d["cmd_stiffness"] for d in demos])
    assert k[:, :2].min() < 200.0 and np.all(k[:, 2] == pytest.approx(2000.0))
    # One circle of episode 1 (a period of (T−1)/fps) through the groove's fit: a periodic
    # DMP over position and stiffness, rolled out over the same times.
    d = demos[1]
    y = np.column_stack([d["cmd_pos"], d["cmd_stiffness"][:, :3]])
    period = (len(d) - 1) / written["fps"]
    dmp = PeriodicDMP(6).fit(d["time"], y, omega=2 * np.pi / period)
    out = dmp.rollout(d["time"])
    assert np.abs(out[:, :3] - y[:, :3]).max() < 1e-3  # m, on a 5 cm circle (0.4 mm here)
