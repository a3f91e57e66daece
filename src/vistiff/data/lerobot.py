"""LeRobot v3.0 datasets: export vistiff demonstrations, import LeRobot datasets back.

The layout is LeRobot's (``codebase_version`` v3.0)::

    meta/info.json                          features, fps, path templates, totals
    meta/stats.json                         per feature: min max mean std count q01…q99
    meta/tasks.parquet                      task string → task_index
    meta/episodes/chunk-000/file-000.parquet  one row per episode (length, index range, stats)
    data/chunk-000/file-000.parquet         one row per frame

Parquet files are written with Hugging Face ``datasets`` and the feature types LeRobot
derives from ``info.json`` (``Sequence(Value("float32"), length=n)``), so LeRobot's own
loader reads them as it reads its own. Features and units: :mod:`vistiff.data.features`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vistiff._staging import staged
from vistiff.data.demos import Demo, load_demos
from vistiff.data.features import (
    EPISODE_FEATURES,
    FEATURES,
    TWIST_NAMES,
    action_names,
    episode_arrays,
    feature_arrays,
    primitive_names,
)
from vistiff.errors import DamagedFileError, InvalidArgumentError

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
CALLS_PATH = "meta/vistiff_calls.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
_INDEX = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64",
          "index": "int64", "task_index": "int64"}


def _features(demos: list[Demo]) -> dict:
    """``info.json``'s ``features``: the vistiff features, ``action``, those of recorded
    policy episodes where the demos are such, and LeRobot's indices."""
    feats = {key: {"dtype": "float32", "shape": [len(names)], "names": names}
             for key, (names, _, _) in FEATURES.items()}
    feats["action"] = {"dtype": "float32", "shape": [len(action_names())],
                       "names": action_names()}
    if primitive_names(demos) is not None:
        n_params = demos[0].calls["params"].shape[1]
        for key, (_, dtype) in EPISODE_FEATURES.items():
            feats[key] = {"dtype": dtype, "shape": [1], "names": None}
        feats["action.primitive_params"].update(
            shape=[n_params], names=[f"p{i}" for i in range(n_params)])
    feats.update({k: {"dtype": d, "shape": [1], "names": None} for k, d in _INDEX.items()})
    return feats


def hf_features(features: dict):
    """The ``datasets.Features`` LeRobot builds from ``info.json``'s features."""
    import datasets

    out = {}
    for key, ft in features.items():
        if ft["dtype"] in ("video", "image"):
            continue
        if list(ft["shape"]) == [1]:
            out[key] = datasets.Value(ft["dtype"])
        else:
            out[key] = datasets.Sequence(datasets.Value(ft["dtype"]), length=ft["shape"][0])
    return datasets.Features(out)


def _fps(demos: list[Demo]) -> int:
    rates = {float(d.attrs["record_hz"]) for d in demos}
    if len(rates) != 1 or not float(next(iter(rates))).is_integer():
        raise InvalidArgumentError(f"LeRobot needs one integer frame rate; the demos were "
                                   f"recorded at {sorted(rates)} Hz")
    fps = int(rates.pop())
    for d in demos:
        t = d["time"] - d["time"][0]
        worst = float(np.abs(t - np.arange(len(d)) / fps).max())
        if worst > 1e-4:  # LeRobot's timestamp tolerance
            raise InvalidArgumentError(f"{d.name} is not sampled at a steady {fps} Hz "
                                       f"(timestamps off by up to {worst:.2e} s)")
    return fps


def _stats(arrays: dict[str, np.ndarray]) -> dict:
    """LeRobot's per-feature statistics over the frames in ``arrays``: min and max of an
    integer feature stay integers (as LeRobot's own writer keeps them), the rest float64."""
    out = {}
    for key, a in arrays.items():
        a = np.asarray(a).reshape(len(a), -1)
        ends = a if np.issubdtype(a.dtype, np.integer) else a.astype(np.float64)
        a = a.astype(np.float64)
        s = {"min": ends.min(0), "max": ends.max(0), "mean": a.mean(0), "std": a.std(0),
             "count": np.array([len(a)])}
        s.update({f"q{round(100 * q):02d}": np.quantile(a, q, axis=0) for q in QUANTILES})
        out[key] = {k: v.tolist() for k, v in s.items()}
    return out


def _task_string(name: str) -> str:
    from vistiff.tasks import registry

    try:
        return f"{name}: {registry.task_class(name).description}"
    except KeyError:
        return name


def _episode_columns(demo: Demo, episode: int, start: int, task_index: int,
                     fps: int) -> dict[str, np.ndarray]:
    """The frame rows of one episode: every feature plus LeRobot's index columns."""
    n = len(demo)
    arrays = {k: v.astype(np.float32) for k, v in feature_arrays(demo).items()}
    arrays.update({k: v.astype(EPISODE_FEATURES[k][1])
                   for k, v in episode_arrays(demo).items()})
    # A one-value feature is a scalar column in LeRobot (shape [1] → Value, not Sequence).
    cols = {k: v[:, 0] if v.shape[1] == 1 else v for k, v in arrays.items()}
    cols["timestamp"] = (np.arange(n) / fps).astype(np.float32)
    cols["frame_index"] = np.arange(n, dtype=np.int64)
    cols["episode_index"] = np.full(n, episode, dtype=np.int64)
    cols["index"] = np.arange(start, start + n, dtype=np.int64)
    cols["task_index"] = np.full(n, task_index, dtype=np.int64)
    return cols


def _episode_row(demo: Demo, episode: int, start: int, task: str,
                 cols: dict[str, np.ndarray]) -> dict:
    """One row of ``meta/episodes``: LeRobot's columns, flattened stats, vistiff's attrs."""
    row = {"episode_index": episode, "tasks": [task], "length": len(demo),
           "data/chunk_index": 0, "data/file_index": 0,
           "dataset_from_index": start, "dataset_to_index": start + len(demo),
           "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}
    for key, stat in _stats(cols).items():
        row.update({f"stats/{key}/{name}": value for name, value in stat.items()})
    row.update({"vistiff/source": demo.name, "vistiff/task": str(demo.attrs["task"]),
                "vistiff/seed": int(demo.attrs["seed"]),
                "vistiff/device": str(demo.attrs["device"]),
                "vistiff/control_hz": float(demo.attrs["control_hz"]),
                "vistiff/complete": bool(demo.attrs["complete"])})
    if demo.calls is not None:
        row.update({"vistiff/return": float(demo.attrs.get("return", np.nan)),
                    "vistiff/success": bool(demo.attrs.get("success", False)),
                    "vistiff/calls": len(demo.calls["primitive"])})
    return row


def _write_calls(root: Path, demos: list[Demo], starts: list[int]) -> None:
    """``meta/vistiff_calls.parquet``: one row per primitive call of every episode
    (LeRobot itself reads no such file; the frames carry primitive and call index)."""
    import pandas as pd

    rows = [{"episode_index": e, "call_index": i, "primitive": int(c["primitive"][i]),
             "params": c["params"][i].tolist(),
             "dataset_from_index": start + int(c["first_step"][i]),
             "atomic_steps": int(c["atomic_steps"][i]),
             "affordance": float(c["affordance"][i]),
             "primitive_success": bool(c["primitive_success"][i]),
             "reward": float(c["reward"][i])}
            for e, (d, start) in enumerate(zip(demos, starts, strict=True))
            for c in [d.calls] for i in range(len(c["primitive"]))]
    pd.DataFrame(rows).to_parquet(root / CALLS_PATH)


def export_lerobot(source: str | Path, out: str | Path, force: bool = False,
                   robot_type: str = "franka_panda", salvage: bool = False) -> dict:
    """Write the demonstrations in ``source`` (a vistiff demo file) as a LeRobot v3.0 dataset.

    Parameters
    ----------
    source : path
        HDF5 file written by :class:`~vistiff.data.DemoRecorder`.
    out : path
        Dataset folder to create; built beside it and renamed when complete.
    force : bool
        Replace an existing ``out``.
    salvage : bool
        Export the undamaged demonstrations, leaving out (and warning about) damaged ones.

    Returns
    -------
    dict
        ``info.json`` as written.
    """
    import datasets

    demos = load_demos(source, salvage=salvage)
    if not demos:
        raise InvalidArgumentError(f"source={str(source)!r} holds no demonstration")
    fps = _fps(demos)
    tasks = sorted({_task_string(str(d.attrs["task"])) for d in demos})
    features = _features(demos)
    names = primitive_names(demos)
    frames, episodes, start = [], [], 0
    for i, d in enumerate(demos):
        task = _task_string(str(d.attrs["task"]))
        cols = _episode_columns(d, i, start, tasks.index(task), fps)
        frames.append(cols)
        episodes.append(_episode_row(d, i, start, task, cols))
        start += len(d)
    table = {k: np.concatenate([f[k] for f in frames]) for k in features}
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": robot_type,
            "total_episodes": len(demos), "total_frames": start, "total_tasks": len(tasks),
            "chunks_size": 1000, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
            "fps": fps, "splits": {"train": f"0:{len(demos)}"}, "data_path": DATA_PATH,
            "video_path": None, "features": features,
            "vistiff": {"source_format": "vistiff-demos-1", "units": {
                **{k: units for k, (_, units, _) in FEATURES.items()},
                **{k: units for k, (units, _) in EPISODE_FEATURES.items() if k in features}}}}
    if names is not None:
        info["vistiff"]["primitive_names"] = names
    info["vistiff"]["info_sha256"] = _info_digest(info)
    datasets.disable_progress_bars()  # the export shows its own progress
    with staged(Path(out), force) as root:
        (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        (root / "data" / "chunk-000").mkdir(parents=True)
        data = datasets.Dataset.from_dict({k: table[k] for k in features},
                                          features=hf_features(features), split="train")
        # Page CRCs (parquet's own checksum), verified by read_lerobot.
        data.to_parquet(str(root / DATA_PATH.format(chunk_index=0, file_index=0)),
                        write_page_checksum=True)
        datasets.Dataset.from_list(episodes).to_parquet(
            str(root / EPISODES_PATH.format(chunk_index=0, file_index=0)),
            write_page_checksum=True)
        _write_tasks(root, tasks)
        if names is not None:
            _write_calls(root, demos, [e["dataset_from_index"] for e in episodes])
        (root / "meta" / "stats.json").write_text(json.dumps(
            _stats({k: table[k] for k in features}), indent=2))
        (root / "meta" / "info.json").write_text(json.dumps(info, indent=2))  # last: complete
    return info


def _info_digest(info: dict) -> str:
    """SHA-256 of ``info.json``'s content without its own digest: JSON carries no checksum,
    and a flipped digit in it would read as another rate or shape."""
    import hashlib

    body = {**info, "vistiff": {k: v for k, v in info.get("vistiff", {}).items()
                                if k != "info_sha256"}}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _write_tasks(root: Path, tasks: list[str]) -> None:
    """``meta/tasks.parquet``: indexed by the task string, one ``task_index`` column."""
    import pandas as pd

    pd.DataFrame({"task_index": range(len(tasks))},
                 index=pd.Index(tasks, name="task")).to_parquet(root / "meta" / "tasks.parquet")


#: Stiffness for an imported dataset without ``action.stiffness``.
STIFFNESS_METHODS = ("dataset", "variability")
_ROT_STIFFNESS = 200.0  # Nm/rad, the groove and screw tasks' rotational stiffness
_POSITION, _QUAT = ("x", "y", "z"), ("qw", "qx", "qy", "qz")


def read_lerobot(root: str | Path) -> tuple[dict, list[dict[str, np.ndarray]]]:
    """``info.json`` and the frames of every episode (feature → (T, n) float64 array).

    Raises
    ------
    InvalidArgumentError
        When ``root`` is no LeRobot v3 dataset (missing ``meta/info.json`` or data
        files, another codebase version).
    """
    import pyarrow.parquet as pq

    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise InvalidArgumentError(f"root={str(root)!r} is no LeRobot dataset: "
                                   "meta/info.json is missing")
    try:
        info = json.loads(info_path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DamagedFileError(f"{info_path} is not readable JSON: {exc}",
                               str(info_path)) from exc
    if not isinstance(info, dict) or not str(info.get("codebase_version", "")).startswith("v3"):
        version = info.get("codebase_version") if isinstance(info, dict) else None
        raise InvalidArgumentError(f"{info_path} has codebase_version {version!r}; only v3.x "
                                   "is read")
    stored = info.get("vistiff", {}).get("info_sha256") if isinstance(
        info.get("vistiff"), dict) else None
    if stored is not None and stored != _info_digest(info):
        raise DamagedFileError(f"{info_path} does not match its SHA-256 digest: it is damaged",
                               str(info_path))
    paths = sorted((root / "data").glob("*/*.parquet"))
    if not paths:
        raise InvalidArgumentError(f"{root}/data holds no parquet file")
    try:
        table = pq.ParquetDataset(paths, page_checksum_verification=True).read().sort_by(
            [("episode_index", "ascending"), ("frame_index", "ascending")])
        columns = {k: np.asarray(table.column(k).to_pylist(), dtype=np.float64)
                   for k in info["features"] if k in table.column_names
                   and info["features"][k]["dtype"] not in ("video", "image", "string")}
        ep = columns["episode_index"].astype(int)
    except Exception as exc:  # pyarrow raises its own types (ArrowInvalid, OSError, …)
        raise DamagedFileError(f"{root}: its data files are damaged or do not match "
                               f"meta/info.json ({type(exc).__name__}: {exc})",
                               str(root)) from exc
    return info, [{k: v[ep == e] for k, v in columns.items()} for e in np.unique(ep)]


def _short_names(ft: dict) -> list[str] | None:
    """A feature's value names, lower case, without a prefix up to the last ``.``
    (``ee.x`` → ``x``); None where it names none."""
    names = ft.get("names")
    if isinstance(names, dict):  # older LeRobot datasets: {"motors": [...]}
        names = next(iter(names.values()), None)
    if not names or len(names) != ft["shape"][0]:
        return None
    return [str(n).rsplit(".", 1)[-1].lower() for n in names]


def _columns(ft: dict | None, wanted: tuple[str, ...]) -> list[int] | None:
    """Indices of the values named ``wanted`` in feature ``ft``; None unless all are."""
    short = None if ft is None else _short_names(ft)
    if short is None or not set(wanted) <= set(short):
        return None
    return [short.index(w) for w in wanted]


def _pose_plan(root: Path, features: dict) -> tuple[str, list[int], list[int] | None]:
    """Which feature holds the commanded TCP pose: its key, the x y z columns and the
    qw qx qy qz columns (None: position only). ``action.pose`` first, then ``action``;
    by value names, or for an unnamed feature of 3 or 7 values by position."""
    for key in ("action.pose", "action"):
        ft = features.get(key)
        if ft is None or ft["dtype"] not in ("float32", "float64"):
            continue
        pos = _columns(ft, _POSITION)
        if pos is not None:
            return key, pos, _columns(ft, _QUAT)
        if _short_names(ft) is None and ft["shape"][0] in (3, 7):
            return key, [0, 1, 2], [3, 4, 5, 6] if ft["shape"][0] == 7 else None
    have = ", ".join(f"{k} {v.get('names') or v['shape']}" for k, v in features.items()
                     if k not in _INDEX)
    raise InvalidArgumentError(
        f"{root} has no commanded TCP pose: vistiff reads 'action.pose' or 'action' with "
        "values named x y z [qw qx qy qz] (a prefix up to '.' is ignored, e.g. 'ee.x'; "
        f"unnamed: 3 or 7 values in that order); it has {have}")


def _stiffness(episodes: list[dict], cmd_pos: list[np.ndarray],
               method: str) -> list[np.ndarray]:
    """Per episode (T, 6) stiffness: the dataset's own, or from across-episode variability
    of the commanded positions ``cmd_pos`` ((T, 3) each, m)."""
    if method not in STIFFNESS_METHODS:
        raise InvalidArgumentError(f"stiffness={method!r}; choose one of {STIFFNESS_METHODS}")
    if method == "dataset":
        missing = [i for i, e in enumerate(episodes) if "action.stiffness" not in e]
        if missing:
            raise InvalidArgumentError("the dataset has no 'action.stiffness'; choose "
                                       "stiffness='variability' to estimate it")
        return [e["action.stiffness"] for e in episodes]
    from vistiff.skills import variability_stiffness

    if len(episodes) < 2:
        raise InvalidArgumentError("stiffness='variability' needs at least 2 episodes")
    k = variability_stiffness(cmd_pos, 0.0, 2000.0, n_samples=400)
    grid = np.linspace(0.0, 1.0, len(k))
    out = []
    for p in cmd_pos:
        s = np.linspace(0.0, 1.0, len(p))
        trans = np.column_stack([np.interp(s, grid, k[:, j]) for j in range(3)])
        out.append(np.column_stack([trans, np.full((len(s), 3), _ROT_STIFFNESS)]))
    return out


def _state(e: dict[str, np.ndarray], features: dict, pos: np.ndarray, quat: np.ndarray,
           filled: list[str]) -> dict[str, np.ndarray]:
    """``tcp_pos`` (T, 3), ``tcp_quat`` (T, 4), ``tcp_twist`` (T, 6) from the values of
    ``observation.state`` named so (unnamed: vistiff's 13 in order); what is not there
    is the commanded ``pos``/``quat`` or a zero twist, and named in ``filled``."""
    ft, state = features.get("observation.state"), e.get("observation.state")
    cols = {name: _columns(ft, wanted) for name, wanted in
            (("tcp_pos", _POSITION), ("tcp_quat", _QUAT), ("tcp_twist", tuple(TWIST_NAMES)))}
    if state is not None and _short_names(ft) is None and state.shape[1] >= 13:
        cols = {"tcp_pos": [0, 1, 2], "tcp_quat": [3, 4, 5, 6], "tcp_twist": list(range(7, 13))}
    out = {}
    for name, default, why in (("tcp_pos", pos, "the commanded position"),
                               ("tcp_quat", quat, "the commanded orientation"),
                               ("tcp_twist", np.zeros((len(pos), 6)), "0")):
        if state is None or cols[name] is None:
            filled.append(f"{name} (= {why})")
            out[name] = default
        else:
            out[name] = state[:, cols[name]]
    return out


def _gripper(e: dict[str, np.ndarray], features: dict, filled: list[str]) -> np.ndarray:
    """(T,) gripper opening, m: ``action.gripper``, else an ``action`` value whose name
    contains ``gripper``, else 0 (named in ``filled``)."""
    n = len(e["timestamp"])
    if "action.gripper" in e:
        return e["action.gripper"].reshape(n)
    names = [str(x).lower() for x in (features.get("action", {}).get("names") or [])]
    hits = [i for i, x in enumerate(names) if "gripper" in x]
    if "action" in e and hits and len(names) == e["action"].shape[1]:
        return e["action"][:, hits[0]]
    filled.append("gripper (= 0)")
    return np.zeros(n)


def _fields(e: dict[str, np.ndarray], features: dict, plan: tuple, k: np.ndarray,
            filled: list[str]) -> dict[str, np.ndarray]:
    """Demo fields of one episode, mapped by ``plan`` (:func:`_pose_plan`); fields the
    dataset does not have are appended to ``filled``."""
    key, pos_cols, quat_cols = plan
    n = len(e["timestamp"])
    pos = e[key][:, pos_cols]
    if quat_cols is None:
        filled.append("cmd_quat (= identity)")
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    else:
        quat = e[key][:, quat_cols]
    if "observation.wrench" not in e:
        filled.append("wrench (= 0)")
    fields = {"time": e["timestamp"], "cmd_pos": pos, "cmd_quat": quat, "cmd_stiffness": k,
              **_state(e, features, pos, quat, filled),
              "wrench": e.get("observation.wrench", np.zeros((n, 6))),
              "gripper": _gripper(e, features, filled)}
    for name in ("cmd_quat", "tcp_quat"):  # float32 storage: renormalise
        fields[name] = fields[name] / np.linalg.norm(fields[name], axis=1, keepdims=True)
    return fields


def import_lerobot(root: str | Path, out: str | Path, stiffness: str = "dataset",
                   task: str | None = None, force: bool = False) -> dict:
    """Write the episodes of the LeRobot dataset ``root`` as a vistiff demo file ``out``.

    Parameters
    ----------
    root : path
        A LeRobot v3 dataset folder with a commanded TCP pose: ``action.pose``, or
        ``action`` with values named x y z [qw qx qy qz] (see ``docs/data.md``).
    out : path
        HDF5 file to create (see :mod:`vistiff.data.demos`).
    stiffness : {"dataset", "variability"}
        Take ``action.stiffness`` from the dataset, or estimate the translational
        stiffness from the across-episode variability of the commanded path
        (0–2000 N/m; rotational 200 Nm/rad), for datasets recorded without one.
    task : str, optional
        Task name stored with each demo (default: the dataset's ``vistiff/task``, else
        the episode's first LeRobot task string, else ``"imported"``).

    Returns
    -------
    dict
        ``episodes``, ``frames`` and ``filled`` (fields absent from the dataset and how
        they were filled).
    """
    from vistiff.data.demos import DemoRecorder

    info, episodes = read_lerobot(root)
    plan = _pose_plan(Path(root), info["features"])
    ks = _stiffness(episodes, [e[plan[0]][:, plan[1]] for e in episodes], stiffness)
    names = _episode_tasks(Path(root), len(episodes), task)
    filled: list[str] = []
    with staged(Path(out), force) as path:
        rec = DemoRecorder(path)
        for e, k, name in zip(episodes, ks, names, strict=True):
            fields = _fields(e, info["features"], plan, k, filled)
            rec.start(name, None, "lerobot", float(info["fps"]), float(info["fps"]))
            for i in range(len(k)):
                rec.append(**{f: v[i] for f, v in fields.items()})
            rec.stop()
    return {"episodes": len(episodes), "frames": int(sum(len(k) for k in ks)),
            "filled": sorted(set(filled)), "stiffness": stiffness}


def _episode_tasks(root: Path, n: int, task: str | None) -> list[str]:
    """Each episode's task name: ``task``, vistiff's ``vistiff/task``, LeRobot's first
    task string of the episode, or ``"imported"``."""
    if task is not None:
        return [task] * n
    import pyarrow.parquet as pq

    paths = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if paths:
        table = pq.ParquetDataset(paths).read()
        order = np.argsort(table.column("episode_index").to_numpy())
        if "vistiff/task" in table.column_names and table.num_rows == n:
            return [table.column("vistiff/task").to_pylist()[i] for i in order]
        if "tasks" in table.column_names and table.num_rows == n:
            tasks = table.column("tasks").to_pylist()
            return [tasks[i][0] if tasks[i] else "imported" for i in order]
    return ["imported"] * n
