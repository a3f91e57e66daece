"""Write a LeRobot dataset with LeRobot's own writer, as a LeRobot user would: no stiffness.

Run by ``tests/test_data_lerobot_reader.py`` with the Python of the reader venv (torch,
torchvision and ``lerobot-dataset``); it imports nothing of vistiff. Usage::

    python lerobot_writer.py ROOT OUT_JSON

creates the dataset ``ROOT`` with ``LeRobotDataset.create`` / ``add_frame`` /
``save_episode`` / ``finalize``: three episodes of one circle each in the horizontal plane
(radius 4, 5 and 6 cm, 300, 320 and 340 frames at 100 Hz), with the features

- ``observation.state`` (3: ``ee.x ee.y ee.z``, m): the measured TCP position, which
  trails the command by one frame;
- ``action`` (8: ``ee.x ee.y ee.z ee.qw ee.qx ee.qy ee.qz gripper``, m, quaternion
  w-x-y-z, m): the commanded pose, turning about z with the circle, and a gripper opening;

and writes ``OUT_JSON``: fps, features, and per episode its task and the float32 values of
every frame exactly as given to ``add_frame``.
"""

from __future__ import annotations

import json
import os
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

os.environ["HF_HUB_OFFLINE"] = "1"  # a local dataset; never the hub

FPS = 100
EPISODES = ((0.04, 300, "trace a small circle"), (0.05, 320, "trace a circle"),
            (0.06, 340, "trace a wide circle"))
POSE = ["ee.x", "ee.y", "ee.z", "ee.qw", "ee.qx", "ee.qy", "ee.qz"]
FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (3,), "names": POSE[:3]},
    "action": {"dtype": "float32", "shape": (8,), "names": [*POSE, "gripper"]},
}


def _writer():
    """``LeRobotDataset`` of whichever LeRobot is installed (``lerobot`` or the standalone
    ``lerobot-dataset``, module ``ledataset``) and that package's name."""
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        return LeRobotDataset, "lerobot"
    except ImportError:
        from ledataset.datasets.lerobot_dataset import LeRobotDataset

        return LeRobotDataset, "lerobot-dataset"


def episode(radius: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """One circle of ``radius`` (m) in ``n`` frames about (0.5, 0, 0.3) m.

    Returns
    -------
    state : (n, 3) float32
        Measured TCP position, m: the command one frame late.
    action : (n, 8) float32
        Commanded x y z (m), quaternion w-x-y-z (yaw = the circle's angle), gripper (m).
    """
    phi = 2 * np.pi * np.arange(n) / (n - 1)
    pos = np.column_stack([0.5 + radius * np.cos(phi), radius * np.sin(phi),
                           np.full(n, 0.3)])
    quat = np.column_stack([np.cos(phi / 2), np.zeros(n), np.zeros(n), np.sin(phi / 2)])
    grip = 0.04 + 0.01 * np.sin(phi)
    state = np.vstack([pos[:1], pos[:-1]])
    return state.astype(np.float32), np.column_stack([pos, quat, grip]).astype(np.float32)


def main(root: Path, out: Path) -> None:
    import datasets

    datasets.disable_progress_bars()  # save_episode maps every episode; keep logs quiet
    LeRobotDataset, package = _writer()
    ds = LeRobotDataset.create(repo_id="user/circles", fps=FPS, root=root,
                               features=FEATURES, robot_type="franka_panda",
                               use_videos=False)
    written = []
    for radius, n, task in EPISODES:
        state, action = episode(radius, n)
        for i in range(n):
            ds.add_frame({"observation.state": state[i], "action": action[i], "task": task})
        ds.save_episode()
        written.append({"task": task, "length": n, "observation.state": state.tolist(),
                        "action": action.tolist()})
    ds.finalize()  # closes the parquet writers: without it the files have no footer
    out.write_text(json.dumps({"package": package, "version": version(package), "fps": FPS,
                               "features": {k: {**v, "shape": list(v["shape"])}
                                            for k, v in FEATURES.items()},
                               "episodes": written}))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
