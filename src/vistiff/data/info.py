"""``vistiff data info``: a summary of a demo file, a LeRobot dataset or a robomimic file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vistiff.data._hdf5 import open_for_reading
from vistiff.data.demos import FORMAT, load_demos
from vistiff.data.features import EPISODE_FEATURES, FEATURES, primitive_names
from vistiff.errors import DamagedFileError, InvalidArgumentError


def _policy(names: list[str], calls: list[np.ndarray], rewards: list[np.ndarray]) -> dict:
    """What recorded policy episodes add: primitives, calls per primitive, mean return.

    ``calls`` holds per episode the primitive index of each call, ``rewards`` the
    rewards of its frames.
    """
    every = np.concatenate(calls).astype(int)
    return {"primitive_names": names, "calls": int(every.size),
            "calls_per_primitive": {n: int(np.sum(every == i)) for i, n in enumerate(names)},
            "mean_return": float(np.mean([r.sum() for r in rewards]))}


def _summary(kind: str, lengths: list[int], rate: float, k: np.ndarray,
             complete: list[bool], policy: dict | None = None) -> dict:
    features = {key: units for key, (_, units, _) in FEATURES.items()}
    if policy is not None:
        features.update({k: units for k, (units, _) in EPISODE_FEATURES.items()})
    return {"kind": kind, "episodes": len(lengths), "frames": int(sum(lengths)),
            "rate_hz": rate, "duration_s": float(sum(lengths) / rate),
            "features": features,
            "stiffness_range": {"translational_N_per_m": [float(k[:, :3].min()),
                                                          float(k[:, :3].max())],
                                "rotational_Nm_per_rad": [float(k[:, 3:].min()),
                                                          float(k[:, 3:].max())]},
            "all_complete": bool(all(complete)), **(policy or {})}


def info(path: str | Path, salvage: bool = False) -> dict:
    """Episodes, frames, rate, duration, features with units, stiffness range, completeness.

    ``salvage``: for a vistiff demo file, summarise the undamaged demonstrations and leave
    out the damaged ones (see :func:`vistiff.data.load_demos`).

    Raises
    ------
    InvalidArgumentError
        When ``path`` is none of the three kinds, or is truncated or damaged
        (:class:`~vistiff.errors.DamagedFileError`).
    """
    path = Path(path)
    if path.is_dir():
        return _lerobot(path)
    kind, robomimic = _hdf5_kind(path)
    if kind == FORMAT:
        return _demos(path, salvage)
    if robomimic:
        return _robomimic(path)
    raise InvalidArgumentError(f"{path} is neither a vistiff demo file, a robomimic file "
                               "nor a LeRobot dataset folder")


def _hdf5_kind(path: Path) -> tuple[str | None, bool]:
    """The ``format`` attribute of the HDF5 file's /data group (None without one), and
    whether /data carries robomimic's ``env_args``."""
    f, _ = open_for_reading(path)
    try:
        with f:
            kind = f["data"].attrs.get("format") if "data" in f else None
            robomimic = "env_args" in f["data"].attrs if "data" in f else False
    except (OSError, RuntimeError, KeyError) as exc:
        raise DamagedFileError(f"{path}: its /data group cannot be read ({exc})",
                               str(path)) from exc
    return kind, robomimic


def _lerobot(path: Path) -> dict:
    """The summary of a LeRobot v3 dataset folder."""
    from vistiff.data.lerobot import read_lerobot

    meta, eps = read_lerobot(path)
    if "action.stiffness" not in meta["features"]:
        raise InvalidArgumentError(f"{path} has no 'action.stiffness' feature")
    k = np.concatenate([e["action.stiffness"] for e in eps])
    policy = None
    names = meta.get("vistiff", {}).get("primitive_names")
    if names is not None and "action.primitive" in meta["features"]:
        # A primitive call spans several frames; its first is where primitive_call changes.
        first = [np.flatnonzero(np.diff(e["action.primitive_call"], prepend=-1)) for e in eps]
        policy = _policy(names,
                         [e["action.primitive"][i] for e, i in zip(eps, first, strict=True)],
                         [e["next.reward"] for e in eps])
    return _summary("lerobot v3", [len(e["timestamp"]) for e in eps], float(meta["fps"]),
                    k, [True] * len(eps), policy)


def _demos(path: Path, salvage: bool) -> dict:
    """The summary of a vistiff demo file (``salvage``: of its undamaged demonstrations)."""
    demos = load_demos(path, salvage=salvage)
    if not demos:
        raise InvalidArgumentError(f"{path} holds no demonstration to summarise")
    k = np.concatenate([d["cmd_stiffness"] for d in demos])
    names = primitive_names(demos)
    policy = None if names is None else _policy(
        names, [d.calls["primitive"] for d in demos], [d["reward"] for d in demos])
    return _summary("vistiff demos", [len(d) for d in demos],
                    float(demos[0].attrs["record_hz"]), k,
                    [bool(d.attrs["complete"]) for d in demos], policy)


def _robomimic(path: Path) -> dict:
    """The summary of a robomimic file; anything unreadable or missing in it is damage."""
    f, _ = open_for_reading(path)
    try:
        with f:
            env = json.loads(f["data"].attrs["env_args"])
            groups = [f["data"][n] for n in f["data"]]
            k = np.concatenate([g["action_dict/stiffness"][()] for g in groups])
            names = env["env_kwargs"].get("primitive_names")
            policy = None if names is None else _policy(
                names, [g["calls/primitive"][()] for g in groups],
                [g["rewards"][()] for g in groups])
            return _summary("robomimic", [int(g.attrs["num_samples"]) for g in groups],
                            float(env["env_kwargs"]["record_hz"]), k,
                            [bool(g.attrs.get("complete", True)) for g in groups], policy)
    except (OSError, RuntimeError, KeyError, TypeError, ValueError) as exc:
        raise DamagedFileError(f"{path}: a robomimic file, but {type(exc).__name__}: {exc}",
                               str(path)) from exc
