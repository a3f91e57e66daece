"""LeRobot v3 export and import: the layout, the frames as LeRobot's parquet reading sees them.

This file needs only vistiff's own venv: it reads the dataset the way LeRobotDataset reads
it (``datasets.Dataset.from_parquet`` on ``data/*/*.parquet`` with the feature types LeRobot
derives from ``meta/info.json``). The real LeRobot reader, which needs torchvision and so a
venv of its own, reads the same export in ``test_data_lerobot_reader.py``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import vistiff
from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import InvalidArgumentError

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
lerobot = pytest.importorskip("vistiff.data.lerobot")


def _record(path, episodes=2, seconds=0.6) -> None:
    """Real rollouts of the lift expert, sampled at 100 Hz like ``vistiff teach``."""
    rec = DemoRecorder(path)
    for e in range(episodes):
        task = vistiff.make("lift", seed=e)
        policy = task.expert()
        rec.start("lift", e, "expert", 1000.0, 100.0)
        for _ in range(int(seconds * 100)):
            cmd = policy(task)
            task.controller.command(cmd)
            task.step(10)
            pos, quat = task.robot.tcp_pose()
            rec.append(time=task.time, cmd_pos=cmd.position, cmd_quat=cmd.orientation,
                       cmd_stiffness=np.diag(task.controller.stiffness), tcp_pos=pos,
                       tcp_quat=quat, tcp_twist=task.robot.tcp_twist(),
                       wrench=task.robot.wrench(), gripper=0.04 + 0.001 * e)
        rec.stop()


def _lerobot_hf_features(features: dict):
    """LeRobot v3.0's get_hf_features_from_features, restated for numeric features."""
    out = {}
    for key, ft in features.items():
        if ft["shape"] == [1]:
            out[key] = datasets.Value(ft["dtype"])
        else:
            out[key] = datasets.Sequence(length=ft["shape"][0],
                                         feature=datasets.Value(ft["dtype"]))
    return datasets.Features(out)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lerobot")
    _record(tmp / "demos.h5")
    lerobot.export_lerobot(tmp / "demos.h5", tmp / "ds")
    return tmp


def test_layout_is_lerobot_v3(exported) -> None:
    root = exported / "ds"
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 100
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["total_episodes"] == 2 and info["total_frames"] == 120
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert key in info["features"]
    assert info["features"]["action.stiffness"]["names"] == ["kx", "ky", "kz", "krx", "kry",
                                                             "krz"]
    tasks = pq.read_table(root / "meta" / "tasks.parquet").to_pandas()
    assert tasks["task_index"].tolist() == [0] and tasks.index[0].startswith("lift")
    eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pandas()
    assert eps["dataset_from_index"].tolist() == [0, 60]
    assert eps["dataset_to_index"].tolist() == [60, 120]
    assert eps["length"].tolist() == [60, 60]
    # The parquet's own schema is the one LeRobot derives from info.json.
    paths = sorted(str(p) for p in (root / "data").glob("*/*.parquet"))
    assert datasets.Dataset.from_parquet(paths).features == _lerobot_hf_features(
        info["features"])


def test_frames_match_the_source_frame_for_frame(exported) -> None:
    root = exported / "ds"
    info = json.loads((root / "meta" / "info.json").read_text())
    paths = sorted(str(p) for p in (root / "data").glob("*/*.parquet"))
    ds = datasets.Dataset.from_parquet(paths, features=_lerobot_hf_features(info["features"]))
    ds = ds.with_format("numpy")
    demos = load_demos(exported / "demos.h5")
    source = {key: np.concatenate([np.column_stack([d[f].reshape(len(d), -1) for f in fs])
                                   for d in demos])
              for key, fs in (("observation.state", ("tcp_pos", "tcp_quat", "tcp_twist")),
                              ("observation.wrench", ("wrench",)),
                              ("action.pose", ("cmd_pos", "cmd_quat")),
                              ("action.stiffness", ("cmd_stiffness",)),
                              ("action.gripper", ("gripper",)))}
    for key, expected in source.items():
        got = np.asarray(ds[key]).reshape(len(expected), -1)
        np.testing.assert_array_equal(got, expected.astype(np.float32), err_msg=key)
    np.testing.assert_array_equal(np.asarray(ds["action"]), np.column_stack(
        [source[k] for k in ("action.pose", "action.stiffness", "action.gripper")])
        .astype(np.float32))
    assert np.asarray(ds["index"]).tolist() == list(range(120))
    np.testing.assert_allclose(np.asarray(ds["timestamp"])[60:63], [0.0, 0.01, 0.02],
                               atol=1e-6)
    stats = json.loads((root / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["action.stiffness"]["mean"],
                               source["action.stiffness"].astype(np.float32).mean(0), rtol=1e-6)
    # Integer features keep integer min and max, in stats.json and per episode (LeRobot's
    # writer does; a float64 column there would not concatenate with its episodes).
    assert stats["index"]["min"] == [0] and stats["index"]["max"] == [119]
    assert isinstance(stats["frame_index"]["max"][0], int)
    eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet")
    assert str(eps.schema.field("stats/index/max").type) == "list<element: int64>"
    assert eps.column("stats/index/min").to_pylist() == [[0], [60]]
    assert str(eps.schema.field("stats/timestamp/min").type) == "list<element: double>"


def test_import_round_trips_and_never_overwrites(exported) -> None:
    back = exported / "back.h5"
    res = lerobot.import_lerobot(exported / "ds", back)
    assert res == {"episodes": 2, "frames": 120, "filled": [], "stiffness": "dataset"}
    for a, b in zip(load_demos(exported / "demos.h5"), load_demos(back), strict=True):
        assert b.attrs["task"] == "lift" and b.attrs["record_hz"] == 100.0
        for key in ("cmd_pos", "cmd_stiffness", "tcp_pos", "wrench", "gripper"):
            np.testing.assert_allclose(b[key], a[key].astype(np.float32), rtol=1e-6,
                                       atol=1e-6, err_msg=key)
    with pytest.raises(InvalidArgumentError, match="exists"):
        lerobot.import_lerobot(exported / "ds", back)
    with pytest.raises(InvalidArgumentError, match="exists"):
        lerobot.export_lerobot(exported / "demos.h5", exported / "ds")


def test_a_dataset_without_stiffness_gets_one_from_variability(exported, tmp_path) -> None:
    import shutil

    root = tmp_path / "foreign"
    shutil.copytree(exported / "ds", root)
    info = json.loads((root / "meta" / "info.json").read_text())
    del info["vistiff"]["info_sha256"]  # a foreign dataset: no vistiff digest
    keep = {"action.pose", "timestamp", "frame_index", "episode_index", "index", "task_index"}
    info["features"] = {k: v for k, v in info["features"].items() if k in keep}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    data = root / "data/chunk-000/file-000.parquet"
    pq.write_table(pq.read_table(data, columns=sorted(keep)), data)
    with pytest.raises(InvalidArgumentError, match="variability"):
        lerobot.import_lerobot(root, tmp_path / "a.h5")
    res = lerobot.import_lerobot(root, tmp_path / "b.h5", stiffness="variability")
    assert "wrench (= 0)" in res["filled"]
    k = np.concatenate([d["cmd_stiffness"][:, :3] for d in load_demos(tmp_path / "b.h5")])
    assert k.min() >= 0.0 and k.max() == pytest.approx(2000.0) and k.std() > 0


def test_a_dataset_without_a_tcp_pose_is_refused_by_name(exported, tmp_path) -> None:
    """A joint-space dataset (SO-100 style ``action`` names): the error says what is
    read and lists the features the dataset has."""
    import shutil

    root = tmp_path / "joints"
    shutil.copytree(exported / "ds", root)
    info = json.loads((root / "meta" / "info.json").read_text())
    del info["vistiff"]["info_sha256"]  # a foreign dataset: no vistiff digest
    joints = ["shoulder_pan.pos", "shoulder_lift.pos", "elbow_flex.pos", "gripper.pos"]
    info["features"] = {"action": {"dtype": "float32", "shape": [4], "names": joints},
                        **{k: v for k, v in info["features"].items() if k in lerobot._INDEX}}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(InvalidArgumentError, match=r"no commanded TCP pose: vistiff reads "
                       r"'action.pose' or 'action' with values named x y z .*shoulder_pan"):
        lerobot.import_lerobot(root, tmp_path / "a.h5", stiffness="variability")
    assert not (tmp_path / "a.h5").exists()


def test_foreign_and_truncated_inputs_are_named(tmp_path) -> None:
    with pytest.raises(InvalidArgumentError, match="info.json is missing"):
        lerobot.read_lerobot(tmp_path)
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 50)
    with pytest.raises(InvalidArgumentError, match="not a readable HDF5"):
        lerobot.export_lerobot(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.*"))


def test_data_cli_exports_summarises_and_imports(exported, tmp_path) -> None:
    from typer.testing import CliRunner

    from vistiff.cli import app

    run = CliRunner().invoke
    src = str(exported / "demos.h5")
    assert run(app, ["data", "export", src, "--out", str(tmp_path / "ds")]).exit_code == 0
    again = run(app, ["data", "export", src, "--out", str(tmp_path / "ds")])
    assert again.exit_code == 2 and "--force" in again.output
    res = run(app, ["data", "info", str(tmp_path / "ds"), "--json"])
    summary = json.loads(res.output)
    k = np.concatenate([d["cmd_stiffness"] for d in load_demos(src)])
    assert summary["episodes"] == 2 and summary["frames"] == 120 and summary["rate_hz"] == 100
    assert summary["stiffness_range"]["translational_N_per_m"] == pytest.approx(
        [k[:, :3].min(), k[:, :3].max()])
    back = run(app, ["data", "import", str(tmp_path / "ds"), "--out", str(tmp_path / "b.h5")])
    assert back.exit_code == 0 and len(load_demos(tmp_path / "b.h5")) == 2


def test_an_interrupted_export_leaves_no_dataset_and_keeps_the_old_one(exported, tmp_path,
                                                                       monkeypatch) -> None:
    """Ctrl-C after the frames are written, before the tasks: no folder under the final
    name, no staging folder left, and a --force over an existing dataset keeps it whole."""
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lerobot, "_write_tasks", interrupted)
    with pytest.raises(KeyboardInterrupt):
        lerobot.export_lerobot(exported / "demos.h5", tmp_path / "new")
    assert list(tmp_path.iterdir()) == []
    before = sorted(p.relative_to(exported / "ds") for p in (exported / "ds").rglob("*"))
    with pytest.raises(KeyboardInterrupt):
        lerobot.export_lerobot(exported / "demos.h5", exported / "ds", force=True)
    after = sorted(p.relative_to(exported / "ds") for p in (exported / "ds").rglob("*"))
    assert after == before and lerobot.read_lerobot(exported / "ds") is not None
    assert not [p for p in exported.iterdir() if p.name.endswith(".part")]
