"""One recorded episode as one Rerun recording, its time axis ``sim_time`` in simulated
seconds.

Entities: ``world/bodies/…`` (the scene, :mod:`vistiff.viz.geometry`), ``world/tcp/actual``
and ``world/tcp/commanded`` (points) with their paths ``world/paths/…``,
``world/stiffness`` (the ellipsoid), ``world/wrench/force`` and ``world/wrench/torque``
(arrows), ``plots/…`` (stiffness, force, tracking error, gripper, reward, return, sEMG)
and ``events`` (one text line per primitive call).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vistiff.viz import geometry, maps


@dataclass
class Episode:
    """What a recording is made of: the per-sample fields (:data:`vistiff.data.FIELDS` and
    any optional ones), side streams, the per-call table and the attributes."""

    name: str
    fields: dict[str, np.ndarray]
    attrs: dict[str, Any]
    streams: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    calls: dict[str, np.ndarray] | None = None


def _columns(rec, rr, path: str, t: np.ndarray, archetype) -> None:
    rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=t)], columns=archetype)


def _scalars(rec, rr, path: str, t: np.ndarray, values: np.ndarray) -> None:
    _columns(rec, rr, path, t, rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def log_tcp(rec, rr, t: np.ndarray, f: dict[str, np.ndarray]) -> None:
    """TCP points and paths, the stiffness ellipsoid and the wrench arrows."""
    for name, key, color in (("actual", "tcp_pos", (40, 120, 255)),
                             ("commanded", "cmd_pos", (255, 140, 0))):
        _columns(rec, rr, f"world/tcp/{name}", t, rr.Points3D.columns(positions=f[key]))
        rec.log(f"world/tcp/{name}", rr.Points3D.from_fields(radii=0.006, colors=[color]),
                static=True)
        rec.log(f"world/paths/{name}", rr.LineStrips3D([f[key]], colors=[color]), static=True)
    k = f["cmd_stiffness"][:, :3]
    _columns(rec, rr, "world/stiffness", t, rr.Ellipsoids3D.columns(
        centers=f["tcp_pos"], half_sizes=maps.ELLIPSOID_SCALE * np.sqrt(np.maximum(k, 0))))
    rec.log("world/stiffness", rr.Ellipsoids3D.from_fields(colors=[(0, 200, 120, 90)]),
            static=True)
    for name, cols, scale in (("force", slice(0, 3), maps.FORCE_SCALE),
                              ("torque", slice(3, 6), maps.TORQUE_SCALE)):
        _columns(rec, rr, f"world/wrench/{name}", t, rr.Arrows3D.columns(
            origins=f["tcp_pos"], vectors=scale * f["wrench"][:, cols]))


def log_plots(rec, rr, t: np.ndarray, f: dict[str, np.ndarray]) -> None:
    """Stiffness, force, tracking error, gripper, and reward and return where present."""
    # The same entities as the live log (vistiff.viz.live), a series per column.
    _scalars(rec, rr, "plots/stiffness", t, f["cmd_stiffness"][:, :3])
    force = f["wrench"][:, :3]
    _scalars(rec, rr, "plots/force", t,
             np.column_stack((force, np.linalg.norm(force, axis=1))))
    _scalars(rec, rr, "plots/tracking_gripper_mm", t, 1000 * np.column_stack((
        np.linalg.norm(f["cmd_pos"] - f["tcp_pos"], axis=1), f["gripper"])))
    if "reward" in f:
        _scalars(rec, rr, "plots/reward", t, f["reward"])
        _scalars(rec, rr, "plots/return", t, np.cumsum(f["reward"]))


def log_calls(rec, rr, t: np.ndarray, calls: dict[str, np.ndarray], names: list[str],
              dims: list[int]) -> None:
    """One text event per primitive call, at its first atomic step."""
    for i, first in enumerate(calls["first_step"]):
        p = int(calls["primitive"][i])
        params = np.round(calls["params"][i][:dims[p] if p < len(dims) else None], 3)
        rec.set_time("sim_time", duration=float(t[min(int(first), t.size - 1)]))
        rec.log("events", rr.TextLog(
            f"call {i}: {names[p] if p < len(names) else p}({params.tolist()}), "
            f"affordance {calls['affordance'][i]:.2f}, success "
            f"{bool(calls['primitive_success'][i])}, reward {calls['reward'][i]:.3f}"))
    rec.reset_time()


def log_emg(rec, rr, streams: dict[str, dict[str, np.ndarray]]) -> None:
    """Raw sEMG per channel, its RMS, the activation and the stiffness it set."""
    raw, emg = streams.get("emg_raw"), streams.get("emg")
    if raw is not None:
        for c in range(raw["raw"].shape[1]):
            _scalars(rec, rr, f"plots/emg/raw_{c}", raw["time"], raw["raw"][:, c])
    if emg is not None:
        for c in range(emg["rms"].shape[1]):
            _scalars(rec, rr, f"plots/emg/rms_{c}", emg["time"], emg["rms"][:, c])
        _scalars(rec, rr, "plots/emg/activation", emg["time"], emg["activation"])
        _scalars(rec, rr, "plots/emg/stiffness", emg["time"], emg["stiffness"])


def log_episode(rec, episode: Episode, model=None) -> dict[str, Any]:
    """Log ``episode`` into the recording stream ``rec``; the scene from ``model`` (a
    ``mujoco.MjModel``), its motion from the episode's ``sim/qpos`` stream where it has
    one. Returns what was drawn: ``steps``, ``geoms``, ``scene`` ("moving", "static" or
    "none")."""
    from vistiff.viz import require_rerun

    rr = require_rerun()
    f = episode.fields
    t = f["time"] - f["time"][0]
    scene, geoms = "none", 0
    if model is not None:
        geoms = geometry.log_geometry(rec, model)
        qpos = episode.streams.get("sim", {}).get("qpos")
        if qpos is not None and qpos.shape[1] == model.nq:
            geometry.log_body_poses(rec, model, episode.streams["sim"]["time"] - f["time"][0],
                                    qpos)
            scene = "moving"
        else:
            scene = "static"
    log_tcp(rec, rr, t, f)
    log_plots(rec, rr, t, f)
    if episode.calls is not None:
        log_calls(rec, rr, t, episode.calls, list(episode.attrs.get("primitive_names", [])),
                  list(episode.attrs.get("param_dims", [])))
    log_emg(rec, rr, {k: {**v, "time": v["time"] - f["time"][0]} if "time" in v else v
                      for k, v in episode.streams.items()})
    return {"steps": int(t.size), "geoms": geoms, "scene": scene}
