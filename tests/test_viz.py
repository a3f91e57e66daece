"""`vistiff data view` (vistiff.viz): a recorded episode written as a Rerun recording and read
back with Rerun's own reader (rerun.chunk.RrdReader), against the source file."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

rr = pytest.importorskip("rerun", reason="rerun-sdk (the vistiff[viz] extra) is not installed")

import vistiff  # noqa: E402
from vistiff.cli import app  # noqa: E402
from vistiff.data import DemoRecorder, load_demos  # noqa: E402
from vistiff.robot.robot import TCP_SITE  # noqa: E402
from vistiff.viz import maps  # noqa: E402


def read(path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """(sim times s, values) of one component of one entity, in time order."""
    from rerun.chunk import RrdReader

    times, values = [], []
    for chunk in RrdReader(str(path)).store().stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        col = batch.column(component).to_pylist()
        ts = (batch.column("sim_time").to_numpy().astype("int64") / 1e9
              if "sim_time" in batch.schema.names else np.full(len(col), np.nan))
        times += list(ts)
        values += col
    order = np.argsort(times, kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def entities(path) -> set[str]:
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(str(path)).store().stream()}


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    """A 2 s teleoperated cut demonstration (the scripted teacher path), recorded."""
    from vistiff.experiments.cut import cut_path
    from vistiff.teach import TeleopLoop, VirtualTutor
    from vistiff.teach.emg_live import emg_interface

    path = tmp_path_factory.mktemp("viz") / "demos.h5"
    task = vistiff.make("cut", seed=3)
    tutor = VirtualTutor(cut_path(task), emg_interface(), np.random.default_rng(0))
    TeleopLoop(task, tutor, emg_interface(), recorder=DemoRecorder(path),
               record_every=10).run(2.0)
    return path, load_demos(path)[0], task.model


def test_the_recording_holds_the_episode(taught, tmp_path):
    path, demo, model = taught
    out = tmp_path / "rec.rrd"
    result = CliRunner().invoke(app, ["data", "view", str(path), "--out", str(out)])
    assert result.exit_code == 0, result.output
    t, tcp = read(out, "/world/tcp/actual", "Points3D:positions")
    assert len(tcp) == len(demo) == 200  # every step
    for i in (0, len(demo) // 2, len(demo) - 1):
        np.testing.assert_allclose(t[i], demo["time"][i] - demo["time"][0], atol=1e-9)
        np.testing.assert_allclose(tcp[i][0], demo["tcp_pos"][i], atol=1e-6)
    _, half = read(out, "/world/stiffness", "Ellipsoids3D:half_sizes")
    np.testing.assert_allclose(half[150][0], 1e-3 * np.sqrt(demo["cmd_stiffness"][150, :3]),
                               rtol=1e-6)
    _, force = read(out, "/world/wrench/force", "Arrows3D:vectors")
    np.testing.assert_allclose(np.asarray([v[0] for v in force]),
                               0.01 * demo["wrench"][:, :3], atol=1e-6)


def test_the_scene_moves_as_the_recorded_robot_did(taught, tmp_path):
    path, demo, model = taught
    out = tmp_path / "rec.rrd"
    assert CliRunner().invoke(app, ["data", "view", str(path), "--out", str(out)]).exit_code == 0
    names = entities(out)
    geoms = [n for n in names if n.startswith("/world/bodies/") and n.count("/") == 4]
    assert len(geoms) >= 15  # the arm's links, the hand, the blade, the board, the bar
    # The TCP site, placed from its body's recorded pose, is where the live robot measured it.
    site = model.site(TCP_SITE)
    body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(site.bodyid[0]))
    _, pos = read(out, f"/world/bodies/{body}", "Transform3D:translation")
    _, quat = read(out, f"/world/bodies/{body}", "Transform3D:quaternion")
    assert len(pos) == len(demo)
    for i in (5, 100, 199):
        x, y, z, w = quat[i][0]
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, np.array([w, x, y, z]))
        placed = np.asarray(pos[i][0]) + r.reshape(3, 3) @ site.pos
        # Within one physics step of motion: MuJoCo's site positions after a step are those
        # its kinematics computed before integrating, the recorded qpos is after.
        np.testing.assert_allclose(placed, demo["tcp_pos"][i], atol=1e-3)


def test_bad_input_is_named(taught, tmp_path):
    path, demo, _ = taught
    (tmp_path / "x.txt").write_text("not a demo")
    result = CliRunner().invoke(app, ["data", "view", str(tmp_path / "x.txt"), "--out",
                                      str(tmp_path / "a.rrd")])
    assert result.exit_code == 2 and "x.txt" in result.output
    result = CliRunner().invoke(app, ["data", "view", str(path), "--episode", "3", "--out",
                                      str(tmp_path / "b.rrd")])
    said = " ".join(result.output.split())
    assert result.exit_code == 2 and "--episode 3 is out of range" in said and "0 to 0" in said
    (tmp_path / "c.rrd").write_bytes(b"old")
    result = CliRunner().invoke(app, ["data", "view", str(path), "--out",
                                      str(tmp_path / "c.rrd")])
    assert result.exit_code == 2 and "--force" in result.output
    assert (tmp_path / "c.rrd").read_bytes() == b"old"
    result = CliRunner().invoke(app, ["data", "view", str(tmp_path), "--out",
                                      str(tmp_path / "d.rrd")])
    assert result.exit_code == 2 and "neither episodes.h5" in " ".join(result.output.split())


def test_the_ellipsoid_of_a_full_stiffness_lies_along_its_eigenvectors():
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, np.array([np.cos(0.3), 0.0, np.sin(0.3), 0.0]))
    r = r.reshape(3, 3)
    k = r @ np.diag([300.0, 900.0, 2500.0]) @ r.T
    half, q = maps.ellipsoid(k)
    np.testing.assert_allclose(half, 1e-3 * np.sqrt([300.0, 900.0, 2500.0]), rtol=1e-9)
    back = np.zeros(9)
    mujoco.mju_quat2Mat(back, np.array([q[3], q[0], q[1], q[2]]))
    back = back.reshape(3, 3)
    np.testing.assert_allclose(back @ np.diag(half ** 2 / 1e-6) @ back.T, k, atol=1e-6)
    with pytest.raises(ValueError, match="semi-definite"):
        maps.ellipsoid(-k)


def test_without_rerun_the_error_names_the_extra(monkeypatch):
    from vistiff.viz import require_rerun

    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(ValueError, match=r'pip install "vistiff\[viz\]"'):
        require_rerun()


@pytest.mark.slow
def test_teach_streams_live_at_the_documented_rate(tmp_path):
    out = tmp_path / "live.rrd"
    result = CliRunner().invoke(app, ["teach", "cut", "--device", "scripted", "--headless",
                                      "--seconds", "2", "--out", str(tmp_path / "d.h5"),
                                      "--rerun", str(out)])
    assert result.exit_code == 0, result.output
    t, tcp = read(out, "/world/tcp/actual", "Points3D:positions")
    assert len(tcp) == round(2.0 * 30)  # 30 Hz of simulated time, every 33rd tick
    np.testing.assert_allclose(np.diff(t), 0.033, atol=1e-6)
    demo = load_demos(tmp_path / "d.h5")[0]
    # Where a log and a 100 Hz demo sample fall on the same tick (every 10th log, from the
    # 7th: 0.231 s, 0.561 s, …), the logged TCP and ellipsoid are the recorded ones.
    _, half = read(out, "/world/stiffness", "Ellipsoids3D:half_sizes")
    same = [(n, int(np.argmin(np.abs(demo["time"] - tn)))) for n, tn in enumerate(t)]
    same = [(n, i) for n, i in same if abs(demo["time"][i] - t[n]) < 1e-6]
    assert len(same) >= 5
    for n, i in same:
        np.testing.assert_allclose(tcp[n][0], demo["tcp_pos"][i], atol=1e-6)
        np.testing.assert_allclose(sorted(half[n][0]),
                                   sorted(1e-3 * np.sqrt(demo["cmd_stiffness"][i, :3])),
                                   rtol=1e-5)


@pytest.mark.slow
def test_eval_records_view_with_the_calls(tmp_path):
    pytest.importorskip("torch", reason="the shipped policies need PyTorch (vistiff[rl])")
    result = CliRunner().invoke(app, ["eval", "--pretrained", "lift", "--episodes", "1",
                                      "--record", str(tmp_path / "ev"), "--rerun",
                                      str(tmp_path / "live.rrd")])
    assert result.exit_code == 0, result.output
    demo = load_demos(tmp_path / "ev" / "episodes.h5")[0]
    _, live_events = read(tmp_path / "live.rrd", "/events", "TextLog:text")
    assert len(live_events) == len(demo.calls["primitive"])
    out = tmp_path / "rec.rrd"
    result = CliRunner().invoke(app, ["data", "view", str(tmp_path / "ev"), "--out", str(out)])
    assert result.exit_code == 0 and "scene moving" in " ".join(result.output.split())
    _, events = read(out, "/events", "TextLog:text")
    names = list(demo.attrs["primitive_names"])
    assert [e[0].split(":")[1].split("(")[0].strip() for e in events] == \
        [names[p] for p in demo.calls["primitive"]]
    t, ret = read(out, "/plots/return", "Scalars:scalars")
    np.testing.assert_allclose(ret[-1][0], demo["reward"].sum(), rtol=1e-6)


@pytest.mark.slow
def test_a_lerobot_folder_views_without_joint_positions(taught, tmp_path):
    pytest.importorskip("pyarrow", reason="LeRobot datasets need pyarrow (vistiff[data])")
    path, demo, _ = taught
    ds = tmp_path / "ds"
    result = CliRunner().invoke(app, ["data", "export", str(path), "--format", "lerobot",
                                      "--out", str(ds)])
    assert result.exit_code == 0, result.output
    out = tmp_path / "rec.rrd"
    result = CliRunner().invoke(app, ["data", "view", str(ds), "--out", str(out)])
    said = " ".join(result.output.split())
    assert result.exit_code == 0 and "the scene at its start" in said, said
    _, tcp = read(out, "/world/tcp/actual", "Points3D:positions")
    assert len(tcp) == len(demo)
    np.testing.assert_allclose(tcp[100][0], demo["tcp_pos"][100], atol=1e-5)  # float32


def test_plots_hold_a_series_per_column(taught, tmp_path):
    path, demo, _ = taught
    out = tmp_path / "rec.rrd"
    assert CliRunner().invoke(app, ["data", "view", str(path), "--out", str(out)]).exit_code == 0
    _, k = read(out, "/plots/stiffness", "Scalars:scalars")
    np.testing.assert_allclose(np.asarray(k), demo["cmd_stiffness"][:, :3], rtol=1e-6)
    _, f = read(out, "/plots/force", "Scalars:scalars")
    np.testing.assert_allclose(np.asarray(f)[:, 3], np.linalg.norm(demo["wrench"][:, :3], axis=1),
                               rtol=1e-5, atol=1e-6)
