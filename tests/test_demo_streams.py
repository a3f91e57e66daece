"""Side streams of demo files (vistiff.data._streams): written by the recorder and by
write_demo, read back whole; bad rows refused before anything is written."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff.data import DemoRecorder, load_demos, write_demo


def _sample(t):
    return dict(time=t, cmd_pos=np.zeros(3), cmd_quat=[1, 0, 0, 0], cmd_stiffness=np.ones(6),
                tcp_pos=np.zeros(3), tcp_quat=[1, 0, 0, 0], tcp_twist=np.zeros(6),
                wrench=np.zeros(6), gripper=0.0)


def test_recorder_streams_round_trip_and_refuse_bad_rows(tmp_path):
    rec = DemoRecorder(tmp_path / "d.h5")
    rec.start("cut", 0, "x", 1000.0, 100.0, streams={"emg": {"raw": (2,), "t": ()}},
              attrs={"note": "hello"})
    q = np.zeros(2)
    for i in range(3):
        rec.append(**_sample(0.01 * (i + 1)))
        q[:] = i  # the recorder must copy what it buffers
        rec.append_stream("emg", raw=q[None], t=[0.01 * i])
    for bad, match in ((dict(raw=[[np.nan, 0.0]], t=[0.0]), "NaN or inf"),
                       (dict(raw=[[0.0, 0.0, 0.0]], t=[0.0]), r"must be \(n, \*\(2,\)\)"),
                       (dict(raw=[[0.0, 0.0]]), "exactly the columns"),
                       (dict(raw=[[0.0, 0.0], [1.0, 1.0]], t=[0.0]), "differ in rows")):
        with pytest.raises(ValueError, match=match):
            rec.append_stream("emg", **bad)
    with pytest.raises(ValueError, match=r"unknown stream 'sim'.*\['emg'\]"):
        rec.append_stream("sim", qpos=[[0.0]])
    rec.stop(attrs={"outcome_success": 1})
    d = load_demos(tmp_path / "d.h5")[0]
    np.testing.assert_array_equal(d.streams["emg"]["raw"], [[0, 0], [1, 1], [2, 2]])
    assert d.attrs["note"] == "hello" and d.attrs["outcome_success"] == 1


@pytest.mark.parametrize("streams, match", [
    ({"calls": {"a": ()}}, "identifier other than"),
    ({"time": {"a": ()}}, "identifier other than"),
    ({"emg": {}}, "needs a dict of column"),
])
def test_stream_names_are_checked(tmp_path, streams, match):
    rec = DemoRecorder(tmp_path / "d.h5")
    with pytest.raises(ValueError, match=match):
        rec.start("cut", 0, "x", 1000.0, 100.0, streams=streams)
    with pytest.raises(ValueError, match="recorder's own"):
        rec.start("cut", 0, "x", 1000.0, 100.0, attrs={"seed": 3})


def test_write_demo_streams_round_trip(tmp_path):
    n = 4
    fields = {k: np.asarray([v] * n, dtype=float) for k, v in _sample(0.0).items()}
    fields["time"] = np.arange(n) * 0.01
    attrs = {"task": "lift", "seed": 0, "device": "x", "control_hz": 1000.0,
             "record_hz": 100.0}
    name = write_demo(tmp_path / "w.h5", attrs, fields,
                      streams={"sim": {"time": fields["time"], "qpos": np.eye(n)}})
    assert name == "demo_0"
    d = load_demos(tmp_path / "w.h5")[0]
    np.testing.assert_array_equal(d.streams["sim"]["qpos"], np.eye(n))
    with pytest.raises(ValueError, match="NaN or inf"):
        write_demo(tmp_path / "w.h5", attrs, fields,
                   streams={"sim": {"qpos": np.full((n, 2), np.inf)}})
    assert len(load_demos(tmp_path / "w.h5")) == 1  # nothing written
