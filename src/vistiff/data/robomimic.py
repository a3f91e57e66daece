"""robomimic datasets: export vistiff demonstrations in robomimic's HDF5 layout.

::

    /data                      attrs: total (frames), env_args (JSON)
    /data/demo_<i>             attrs: num_samples, vistiff_task, vistiff_seed, complete
        actions        (T, 14) action.pose (7, w-x-y-z) | action.stiffness (6) | gripper (1)
        action_dict/pose (T, 7), action_dict/stiffness (T, 6), action_dict/gripper (T, 1)
        obs/robot0_eef_pos (T, 3) m, obs/robot0_eef_quat (T, 4) x-y-z-w (robosuite order),
        obs/robot0_eef_twist (T, 6) m/s, rad/s, obs/ft_wrench (T, 6) N, Nm
        states         (T, 13) the measured TCP state (pos, quat w-x-y-z, twist): vistiff
                       demo files hold no MuJoCo state, so robomimic cannot reset a sim from it
        rewards (T,) 0, dones (T,) 1 at the last frame
      recorded policy episodes (vistiff eval --record) add:
        rewards        (T,) the atomic steps' rewards
        obs/gripper_width (T, 1) m; action_dict/primitive, action_dict/primitive_call (T, 1),
        action_dict/primitive_params (T, P); calls/… (the per-call table, as in the demo
        file); env_args["env_kwargs"]["primitive_names"]
    /mask/train                every demo name
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from vistiff._staging import staged
from vistiff.data.demos import Demo, load_demos
from vistiff.data.features import episode_arrays, feature_arrays, primitive_names
from vistiff.errors import InvalidArgumentError


def _env_args(demos: list[Demo]) -> dict:
    """robomimic's ``env_args``: a Gymnasium env (type 2) named ``vistiff/<Task>-v0``."""
    task = str(demos[0].attrs["task"])
    return {"env_name": f"vistiff/{task.capitalize()}-v0", "type": 2,
            "env_kwargs": {"control_hz": float(demos[0].attrs["control_hz"]),
                           "record_hz": float(demos[0].attrs["record_hz"])}}


def _put(g: h5py.Group, name: str, data: np.ndarray) -> None:
    """A dataset with HDF5's Fletcher-32 checksum (robomimic's h5py reads it as any other)."""
    g.create_dataset(name, data=data, fletcher32=True)


def _write_demo(g: h5py.Group, demo: Demo) -> None:
    f = feature_arrays(demo)
    n = len(demo)
    g.attrs.update({"num_samples": n, "vistiff_task": str(demo.attrs["task"]),
                    "vistiff_seed": int(demo.attrs["seed"]),
                    "complete": bool(demo.attrs["complete"])})
    _put(g, "actions", data=f["action"])
    for key in ("pose", "stiffness", "gripper"):
        _put(g, f"action_dict/{key}", data=f[f"action.{key}"])
    _put(g, "obs/robot0_eef_pos", data=demo["tcp_pos"])
    _put(g, "obs/robot0_eef_quat", data=demo["tcp_quat"][:, [1, 2, 3, 0]])
    _put(g, "obs/robot0_eef_twist", data=demo["tcp_twist"])
    _put(g, "obs/ft_wrench", data=demo["wrench"])
    _put(g, "states", data=f["observation.state"])
    dones = np.zeros(n)
    dones[-1] = 1.0
    _put(g, "dones", data=dones)
    extra = episode_arrays(demo)
    _put(g, "rewards", data=extra["next.reward"][:, 0] if extra else np.zeros(n))
    if extra:  # a recorded policy episode: what ran when, and the call table
        _put(g, "obs/gripper_width", data=extra["observation.gripper"])
        for key in ("primitive", "primitive_call", "primitive_params"):
            _put(g, f"action_dict/{key}", data=extra[f"action.{key}"])
        for key, value in demo.calls.items():
            _put(g, f"calls/{key}", data=value)
        g.attrs.update({"vistiff_return": float(demo.attrs.get("return", np.nan)),
                        "vistiff_success": bool(demo.attrs.get("success", False))})


def export_robomimic(source: str | Path, out: str | Path, force: bool = False,
                     salvage: bool = False) -> dict:
    """Write the demonstrations in ``source`` as a robomimic HDF5 file ``out``
    (``salvage``: the undamaged ones, warning about each damaged one left out).

    Returns
    -------
    dict
        ``demos``, ``frames`` and ``env_args``.
    """
    demos = load_demos(source, salvage=salvage)
    if not demos:
        raise InvalidArgumentError(f"source={str(source)!r} holds no demonstration")
    env_args = _env_args(demos)
    names = primitive_names(demos)
    if names is not None:
        env_args["env_kwargs"]["primitive_names"] = names
    with staged(Path(out), force) as path, h5py.File(path, "w") as h5:
        data = h5.create_group("data")
        for i, demo in enumerate(demos):
            _write_demo(data.create_group(f"demo_{i}"), demo)
        data.attrs["total"] = sum(len(d) for d in demos)
        data.attrs["env_args"] = json.dumps(env_args)
        h5.create_dataset("mask/train", data=np.array(
            [f"demo_{i}" for i in range(len(demos))], dtype="S"))
    return {"demos": len(demos), "frames": int(sum(len(d) for d in demos)),
            "env_args": env_args}
