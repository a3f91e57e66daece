"""robomimic export, read back with robomimic's own training dataset (SequenceDataset)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from vistiff.data import load_demos

robomimic = pytest.importorskip("robomimic")
SequenceDataset = pytest.importorskip("robomimic.utils.dataset").SequenceDataset
ObsUtils = pytest.importorskip("robomimic.utils.obs_utils")
rm = pytest.importorskip("vistiff.data.robomimic")

OBS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_eef_twist", "ft_wrench")


def test_robomimic_reads_the_export_frame_for_frame(tmp_path) -> None:
    from test_data_lerobot import _record

    _record(tmp_path / "demos.h5", episodes=2, seconds=0.3)
    res = rm.export_robomimic(tmp_path / "demos.h5", tmp_path / "rm.hdf5")
    assert res["frames"] == 60
    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": list(OBS)}})
    ds = SequenceDataset(str(tmp_path / "rm.hdf5"), obs_keys=OBS,
                         dataset_keys=("actions", "rewards", "dones", "action_dict/stiffness"),
                         load_next_obs=False, hdf5_cache_mode=None,  # 0.3.0 caches no action_dict
                         filter_by_attribute="train")
    assert len(ds) == 60
    demos = load_demos(tmp_path / "demos.h5")
    src = [(d, t) for d in demos for t in range(len(d))]
    for i in (0, 17, 30, 59):
        item, (demo, t) = ds[i], src[i]
        np.testing.assert_allclose(item["obs"]["robot0_eef_pos"][0], demo["tcp_pos"][t])
        q = demo["tcp_quat"][t]
        np.testing.assert_allclose(item["obs"]["robot0_eef_quat"][0], [*q[1:], q[0]])
        np.testing.assert_allclose(item["action_dict/stiffness"][0], demo["cmd_stiffness"][t])
        np.testing.assert_allclose(item["actions"][0][7:13], demo["cmd_stiffness"][t])
        assert item["dones"][0] == (t == len(demo) - 1)
    with h5py.File(tmp_path / "rm.hdf5") as f:
        env = json.loads(f["data"].attrs["env_args"])
        assert env["env_name"] == "vistiff/Lift-v0" and env["type"] == 2
        assert f["data/demo_1"].attrs["num_samples"] == 30


def test_an_interrupted_export_leaves_no_file(tmp_path, monkeypatch) -> None:
    from test_data_lerobot import _record

    _record(tmp_path / "demos.h5", episodes=2, seconds=0.1)
    write = rm._write_demo
    calls = []

    def second_fails(group, demo):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        write(group, demo)

    monkeypatch.setattr(rm, "_write_demo", second_fails)
    with pytest.raises(KeyboardInterrupt):
        rm.export_robomimic(tmp_path / "demos.h5", tmp_path / "rm.hdf5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.h5"]
