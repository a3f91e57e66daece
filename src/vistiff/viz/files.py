"""``vistiff data view``: which episodes a path holds, and one written as a Rerun recording.

A path may be a vistiff demo file (``demos.h5``, ``episodes.h5``), an ``eval --record``
folder (its ``episodes.h5``), an experiment's output folder (its ``demos.h5``) or a LeRobot
v3 dataset folder (read through :func:`vistiff.data.lerobot.import_lerobot`).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from vistiff.errors import InvalidArgumentError
from vistiff.viz.episode import Episode, log_episode


def demo_file(path: Path) -> Path:
    """The demo file a path stands for (a LeRobot folder is converted to a temporary one)."""
    if path.is_file():
        return path
    if not path.is_dir():
        raise InvalidArgumentError(f"no file or folder at {path}")
    for name in ("episodes.h5", "demos.h5"):
        if (path / name).is_file():
            return path / name
    if (path / "meta" / "info.json").is_file():
        from vistiff.data.lerobot import import_lerobot

        out = Path(tempfile.mkdtemp(prefix="vistiff-view-")) / "demos.h5"
        import_lerobot(path, out)
        return out
    raise InvalidArgumentError(
        f"{path} is a folder with neither episodes.h5 (vistiff eval --record), demos.h5 (an "
        "experiment's output) nor meta/info.json (a LeRobot dataset)")


def load_episodes(path: str | Path) -> list[Episode]:
    """Every episode (demonstration) the path holds, validated by the demo reader."""
    from vistiff.data import load_demos

    demos = load_demos(demo_file(Path(path)))
    return [Episode(d.name, d.fields, d.attrs, d.streams, d.calls) for d in demos]


def pick(episodes: list[Episode], index: int, path: Path) -> Episode:
    """Episode ``index``, or an error giving the range."""
    if not 0 <= index < len(episodes):
        raise InvalidArgumentError(f"--episode {index} is out of range: {path} holds "
                                   f"{len(episodes)} episode(s), 0 to {len(episodes) - 1}")
    return episodes[index]


def scene_model(episode: Episode):
    """The MuJoCo model of the episode's task (its seed's scene), or None for a task vistiff
    does not know (e.g. an imported dataset's)."""
    import vistiff
    from vistiff.errors import UnknownTaskError

    seed = int(episode.attrs.get("seed", -1))
    try:
        return vistiff.make(str(episode.attrs["task"]), seed=seed if seed >= 0 else None).model
    except UnknownTaskError:
        return None


def write_recording(episode: Episode, out: Path | None, spawn: bool = False,
                    source: str = "") -> dict[str, Any]:
    """Write ``episode`` to ``out`` (a ``.rrd``) or a spawned viewer; what was drawn, the
    seconds it took and the file's size in bytes."""
    from vistiff.viz import require_rerun

    rr = require_rerun()
    start = time.perf_counter()
    rec = rr.RecordingStream("vistiff", recording_id=f"{source}:{episode.name}")
    if spawn:
        rec.spawn()
    else:
        rec.save(str(out))
    rec.log("/", rr.TextDocument(f"{episode.attrs.get('task')} {episode.name} from {source}"),
            static=True)
    stats = log_episode(rec, episode, scene_model(episode))
    rec.flush()
    rec.disconnect()
    stats["seconds"] = time.perf_counter() - start
    stats["bytes"] = out.stat().st_size if out is not None and out.exists() else 0
    return stats
