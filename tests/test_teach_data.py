"""Teaching: stiffness interface, virtual tutor, teleoperation, crash-safe recording."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

import vistiff
from vistiff.data import FIELDS, DemoRecorder, load_demos
from vistiff.errors import LeftOpenWarning
from vistiff.teach import (
    DeviceUnavailableError,
    GamepadDevice,
    SpaceMouseDevice,
    StiffnessInterface,
    TeleopLoop,
    VirtualTutor,
    groove_strategy,
    potentiometer_stiffness,
)


def test_potentiometer_mapping_is_the_papers() -> None:
    k = potentiometer_stiffness(np.array([0.0, 2.5, 5.0]), 5.0, 100.0, 2100.0)
    np.testing.assert_allclose(k, [100.0, 600.0, 2100.0])  # quadratic: 0.25 at half voltage
    lin = potentiometer_stiffness(2.5, 5.0, 100.0, 2100.0, mapping="linear")
    assert lin == pytest.approx(1100.0)
    per_axis = potentiometer_stiffness(5.0, 5.0, np.array([0, 0, 0, 0.0]),
                                       np.array([2000, 2000, 2000, 0.0]),
                                       offset=np.array([0, 0, 0, 200.0]))
    np.testing.assert_allclose(per_axis, [2000, 2000, 2000, 200])
    iface = StiffnessInterface()
    assert iface(iface.voltage_for(800.0))[0] == pytest.approx(800.0)
    with pytest.raises(ValueError, match="k_min"):
        potentiometer_stiffness(1.0, 5.0, 500.0, 100.0)
    with pytest.raises(ValueError, match="v_max"):
        potentiometer_stiffness(1.0, 0.0, 0.0, 100.0)


def test_missing_hardware_fails_clearly() -> None:
    for cls in (SpaceMouseDevice, GamepadDevice):
        try:
            cls()
        except DeviceUnavailableError as exc:
            assert "pip install" in str(exc) or "no " in str(exc)


def test_virtual_tutor_teaches_the_groove_with_its_stiffness_strategy(tmp_path) -> None:
    task = vistiff.make("groove", seed=0)
    iface = StiffnessInterface()
    tutor = VirtualTutor(groove_strategy(task, period=6.0), iface, np.random.default_rng(1))
    reached = []
    loop = TeleopLoop(task, tutor, iface, recorder=DemoRecorder(tmp_path / "d.h5"),
                      record_every=10)
    loop.run(6.0, on_tick=lambda t: reached.append(t.task_metrics()["distance_to_fixation"]))
    assert min(reached) < 0.005 and task.entered  # it slid the bolt home
    demo = load_demos(tmp_path / "d.h5")[0]
    assert len(demo) == 600 and demo.attrs["complete"]
    k = demo["cmd_stiffness"][:, 0]
    # High in the air (≈2000), compliant in the groove (≈300), from the potentiometer.
    assert k[:50].max() > 1700 and np.median(k[250:350]) < 450


def test_force_feedback_moves_the_tutor() -> None:
    def run(k_fb: float) -> float:
        task = vistiff.make("press", seed=0, force=10.0)
        iface = StiffnessInterface()
        plate = task.data.mocap_pos[0]
        phases = groove_strategy(vistiff.make("groove", seed=0), 4.0)[:1]
        phases[0].pos = np.array([plate[0], plate[1], task.surface_z - 0.02])
        tutor = VirtualTutor(phases, iface, np.random.default_rng(0), force_feedback=k_fb,
                             position_noise=0.0, channel_noise=0.0)
        TeleopLoop(task, tutor, iface).run(3.0)
        return tutor.x[2]

    assert run(0.5) > run(0.0) + 0.005  # the felt force pushed the tutor's hand up


def _sample(i: int) -> dict:
    s = {k: np.full(shape, float(i)) for k, shape in FIELDS.items()}
    s["time"] = i * 0.001
    s["cmd_quat"] = s["tcp_quat"] = np.array([1.0, 0.0, 0.0, 0.0])
    return s


def _recording_child(path: str) -> str:
    return textwrap.dedent(f"""
        import time, numpy as np
        from vistiff.data import DemoRecorder, FIELDS
        rec = DemoRecorder({path!r}, flush_every=0.2)
        rec.start("groove", 0, "virtual", 1000, 1000)
        i, t0, told = 0, time.monotonic(), False
        q = np.array([1.0, 0.0, 0.0, 0.0])
        while True:
            s = {{k: np.full(sh, float(i)) for k, sh in FIELDS.items()}}
            s["time"], s["cmd_quat"], s["tcp_quat"] = i * 0.001, q, q
            rec.append(**s)
            i += 1
            if i % 100 == 0:
                time.sleep(0.005)
            if not told and i > 2000 and time.monotonic() - t0 > 1.0:
                print("recording", flush=True)  # several flushes are on disk by now
                told = True
    """)


def test_recording_killed_mid_demo_keeps_all_flushed_data(tmp_path) -> None:
    path = str(tmp_path / "killed.h5")
    child = subprocess.Popen([sys.executable, "-c", _recording_child(path)],
                             stdout=subprocess.PIPE, text=True)
    try:
        # Wait for the child to say it is recording (its start-up time depends on the
        # machine's load), not for a fixed time.
        assert child.stdout.readline().strip() == "recording"
        time.sleep(0.3)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    with pytest.warns(LeftOpenWarning, match="left open by its writer"):
        demos = load_demos(path)  # its superblock still says "open for writing"
    assert len(demos) == 1 and not demos[0].attrs["complete"]
    n = len(demos[0])
    assert n > 500  # most of the samples written before the kill survived
    np.testing.assert_allclose(demos[0]["time"], np.arange(n) * 0.001)
    with pytest.raises(ValueError, match="not recorded to its end"), \
            pytest.warns(LeftOpenWarning):
        load_demos(path, allow_incomplete=False)


def test_malformed_files_fail_clearly(tmp_path) -> None:
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(ValueError, match="not a readable HDF5"):
        load_demos(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.create_group("data")
    with pytest.raises(ValueError, match="not a vistiff"):
        load_demos(other)
    path = tmp_path / "short.h5"
    rec = DemoRecorder(path)
    rec.start("groove", 0, "virtual", 1000, 1000)
    for i in range(5):
        rec.append(**_sample(i))
    rec.stop()
    with h5py.File(path, "a") as f:
        f["data/demo_0/wrench"].resize(3, axis=0)
    with pytest.raises(ValueError, match="differ in length"):
        load_demos(path)
    with pytest.raises(ValueError, match="no demonstration file"):
        load_demos(tmp_path / "missing.h5")
    rec = DemoRecorder(tmp_path / "x.h5")
    with pytest.raises(ValueError, match="start"):
        rec.append(time=0.0)
    rec.start("t", 0, "d", 1, 1)
    with pytest.raises(ValueError, match="fields"):
        rec.append(time=0.0)
    bad = _sample(0)
    bad["wrench"] = np.full(6, np.nan)
    with pytest.raises(ValueError, match="wrench"):
        rec.append(**bad)
    rec.append(**_sample(1))
    with pytest.raises(ValueError, match="not after"):
        rec.append(**_sample(1))
    quat = _sample(2)
    quat["cmd_quat"] = np.zeros(4)
    with pytest.raises(ValueError, match="unit quaternion"):
        rec.append(**quat)
    rec.stop()
    assert len(load_demos(tmp_path / "x.h5")[0]) == 1  # the rejected samples left no trace
    with pytest.raises(ValueError, match="task"):
        DemoRecorder(tmp_path / "x.h5").start(None, 0, "d", 1, 1)
    assert [d.name for d in load_demos(tmp_path / "x.h5")] == ["demo_0"]  # nothing half-built


def test_interrupted_teleoperation_stays_incomplete(tmp_path) -> None:
    task = vistiff.make("groove", seed=0)
    iface = StiffnessInterface()
    tutor = VirtualTutor(groove_strategy(task, 6.0), iface, np.random.default_rng(0))
    loop = TeleopLoop(task, tutor, iface, recorder=DemoRecorder(tmp_path / "i.h5"))

    def interrupt(t):
        if t.time > 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        loop.run(6.0, on_tick=interrupt)
    demo = load_demos(tmp_path / "i.h5")[0]
    assert not demo.attrs["complete"] and 250 < len(demo) < 320
    with pytest.raises(ValueError, match="not recorded to its end"):
        load_demos(tmp_path / "i.h5", allow_incomplete=False)
