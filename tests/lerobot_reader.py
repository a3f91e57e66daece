"""Read a LeRobot dataset with LeRobot's own ``LeRobotDataset`` and dump what it read.

Run by ``tests/test_data_lerobot_reader.py`` with the Python of the reader venv (torch,
torchvision and ``lerobot-dataset``, which vistiff's own venv cannot hold); it imports
nothing of vistiff. Usage::

    python lerobot_reader.py ROOT OUT_DIR

writes ``OUT_DIR/frames.npz`` (every numeric feature over all frames, in dataset order, as
``ds[i]`` returned them; ``window.*`` for a delta-timestamps query) and ``OUT_DIR/read.json``
(fps, features, episode boundaries, tasks, stats, versions).
"""

from __future__ import annotations

import json
import os
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

os.environ["HF_HUB_OFFLINE"] = "1"  # everything comes from ROOT; never the hub


def _loader():
    """``LeRobotDataset`` of whichever LeRobot is installed (``lerobot`` or the standalone
    ``lerobot-dataset``, module ``ledataset``) and that package's name."""
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        return LeRobotDataset, "lerobot"
    except ImportError:
        from ledataset.datasets.lerobot_dataset import LeRobotDataset

        return LeRobotDataset, "lerobot-dataset"


def _frames(ds) -> dict[str, np.ndarray]:
    """Every numeric feature of every frame, through ``ds[i]`` (LeRobot's item path)."""
    items = [ds[i] for i in range(len(ds))]
    keys = [k for k in items[0] if hasattr(items[0][k], "numpy")]
    return {k: np.stack([it[k].numpy() for it in items]) for k in keys}


def main(root: Path, out: Path) -> None:
    LeRobotDataset, package = _loader()
    ds = LeRobotDataset(repo_id="vistiff/exported", root=root)
    frames = _frames(ds)
    eps = ds.meta.episodes
    fps = ds.fps
    # Episode 1 alone, with a window of the stiffness one frame either side: LeRobot pads
    # (repeats the edge frame) and flags frames outside the episode.
    one = LeRobotDataset(repo_id="vistiff/exported", root=root, episodes=[1],
                         delta_timestamps={"action.stiffness": [-1 / fps, 0.0, 1 / fps]})
    window = {f"window.{k}": np.stack([one[i][k].numpy() for i in range(len(one))])
              for k in ("action.stiffness", "action.stiffness_is_pad", "index")}
    np.savez(out / "frames.npz", **frames, **window)
    read = {
        "package": package, "version": version(package),
        "fps": fps, "num_episodes": ds.num_episodes, "num_frames": ds.num_frames,
        "features": {k: {"dtype": v["dtype"], "shape": list(v["shape"]),
                         "names": v.get("names")} for k, v in ds.features.items()},
        "episodes": {k: [int(x) for x in eps[k]] for k in
                     ("episode_index", "length", "dataset_from_index", "dataset_to_index")},
        "tasks": [ds[i]["task"] for i in range(len(ds))],
        "task_index": {str(k): int(v) for k, v in ds.meta.tasks["task_index"].items()},
        "stats_mean": {k: np.asarray(v["mean"]).tolist() for k, v in ds.meta.stats.items()},
        "subset_frames": len(one), "video_keys": list(ds.meta.video_keys),
    }
    (out / "read.json").write_text(json.dumps(read, indent=2))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
