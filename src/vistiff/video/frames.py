"""Render one video frame: the scene, a stiffness ellipsoid and a force arrow at the TCP,
and a panel with the time, the commanded stiffness per axis and the contact force."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from vistiff.video.gl import offscreen_context

#: Stiffness (N/m) drawn as a full bar and as the largest ellipsoid.
K_FULL_SCALE = 2000.0
#: Ellipsoid semi-axis at zero and at full-scale stiffness, m.
_AXIS_MIN, _AXIS_MAX = 0.01, 0.07
#: Force arrow length per newton, m/N, and its cap, m.
_ARROW_PER_N, _ARROW_MAX = 0.004, 0.25


@dataclass
class Snapshot:
    """What one frame shows, copied from the simulation at the video rate.

    Attributes
    ----------
    state : (n,) array
        ``mj_getState`` with ``mjSTATE_INTEGRATION`` (positions, velocities, mocap, …).
    time : float
        Task time, s.
    tcp : (3,) array
        TCP position, m (world).
    stiffness : (6, 6) array
        Commanded stiffness, N/m and Nm/rad.
    wrench : (6,) array
        External wrench at the F/T sensor, N and Nm (world).
    site_rgba : (nsite, 4) array
        Site colours (tasks such as wipe recolour markers as they go).
    """

    state: np.ndarray
    time: float
    tcp: np.ndarray
    stiffness: np.ndarray
    wrench: np.ndarray
    site_rgba: np.ndarray


class FrameRenderer:
    """Offscreen renderer of :class:`Snapshot` s on a private copy of a model.

    Parameters
    ----------
    model : mujoco.MjModel
        The simulated model (copied: rendering never touches the simulation).
    width, height : int
        Frame size, pixels (even, for H.264's 4:2:0 chroma).
    lookat : (3,) array
        Point the free camera looks at, m (world).
    distance, azimuth, elevation : float
        Free camera placement: m, degrees, degrees.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, lookat: np.ndarray,
                 distance: float = 1.3, azimuth: float = 150.0,
                 elevation: float = -22.0) -> None:
        self.model = copy.copy(model)
        self.model.vis.global_.offwidth = max(width, self.model.vis.global_.offwidth)
        self.model.vis.global_.offheight = max(height, self.model.vis.global_.offheight)
        self.width, self.height = width, height
        self.data = mujoco.MjData(self.model)
        self._gl = offscreen_context(width, height)
        self._con = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scene = mujoco.MjvScene(self.model, maxgeom=max(1000, 2 * self.model.ngeom))
        # Shadows and reflections triple the cost of a frame on a software renderer.
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._opt, self._pert = mujoco.MjvOption(), mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._cam.lookat[:] = lookat
        self._cam.distance, self._cam.azimuth, self._cam.elevation = distance, azimuth, elevation
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, snap: Snapshot) -> np.ndarray:
        """The frame of ``snap``, (height, width, 3) uint8 RGB, top row first."""
        mujoco.mj_setState(self.model, self.data, snap.state,
                           mujoco.mjtState.mjSTATE_INTEGRATION)
        self.model.site_rgba[:] = snap.site_rgba
        mujoco.mj_forward(self.model, self.data)
        mujoco.mjv_updateScene(self.model, self.data, self._opt, self._pert, self._cam,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        self._add_ellipsoid(snap.tcp, snap.stiffness[:3, :3])
        self._add_arrow(snap.tcp, snap.wrench[:3])
        mujoco.mjr_render(self._rect, self._scene, self._con)
        self._panel(snap)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return self._rgb[::-1].copy()

    def close(self) -> None:
        """Free the GL resources."""
        if self._gl is not None:
            self._con.free()
            self._gl.free()
            self._gl = None

    def _new_geom(self) -> mujoco.MjvGeom | None:
        if self._scene.ngeom >= self._scene.maxgeom:
            return None  # a full scene: drop the decoration, never the robot
        self._scene.ngeom += 1
        return self._scene.geoms[self._scene.ngeom - 1]

    def _add_ellipsoid(self, tcp: np.ndarray, k: np.ndarray) -> None:
        """Semi-axes along K's eigenvectors, growing with √k (0 → 1 cm, full scale → 7 cm)."""
        values, vectors = np.linalg.eigh(0.5 * (k + k.T))
        scale = np.sqrt(np.clip(values, 0.0, None) / K_FULL_SCALE).clip(0.0, 1.0)
        size = _AXIS_MIN + (_AXIS_MAX - _AXIS_MIN) * scale
        if np.linalg.det(vectors) < 0:
            vectors[:, 0] *= -1.0  # a rotation, not a reflection
        geom = self._new_geom()
        if geom is not None:
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ELLIPSOID, size, tcp,
                                vectors.reshape(-1), np.array([0.1, 0.6, 1.0, 0.35], np.float32))

    def _add_arrow(self, tcp: np.ndarray, force: np.ndarray) -> None:
        magnitude = float(np.linalg.norm(force))
        geom = self._new_geom() if magnitude > 0.5 else None
        if geom is None:
            return
        length = min(_ARROW_MAX, _ARROW_PER_N * magnitude)
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                            np.eye(3).reshape(-1), np.array([1.0, 0.3, 0.1, 0.9], np.float32))
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.006, tcp,
                             tcp + length * force / magnitude)

    def _panel(self, snap: Snapshot) -> None:
        """Bottom-left panel: a bar per translational stiffness axis, text beside it."""
        k = np.diag(snap.stiffness)
        bar_w, bar_h, x0, y0 = self.width // 4, max(8, self.height // 40), 10, 30
        for i, color in enumerate(((0.9, 0.2, 0.2), (0.2, 0.8, 0.2), (0.3, 0.4, 1.0))):
            y = y0 + (2 - i) * (bar_h + 6)
            mujoco.mjr_rectangle(mujoco.MjrRect(x0, y, bar_w, bar_h), 0.15, 0.15, 0.15, 0.8)
            fill = int(bar_w * min(1.0, max(0.0, k[i] / K_FULL_SCALE)))
            if fill:
                mujoco.mjr_rectangle(mujoco.MjrRect(x0, y, fill, bar_h), *color, 1.0)
        mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
                           self._rect, f"k x / y / z (full bar {K_FULL_SCALE:.0f} N/m)", "",
                           self._con)
        force = float(np.linalg.norm(snap.wrench[:3]))
        labels = "\n".join(("time", "k x / y / z", "k rot", "contact force"))
        values = "\n".join((f"{snap.time:6.2f} s",
                            f"{k[0]:.0f} / {k[1]:.0f} / {k[2]:.0f} N/m",
                            f"{k[3]:.0f} / {k[4]:.0f} / {k[5]:.0f} Nm/rad",
                            f"{force:.1f} N"))
        mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                           self._rect, labels, values, self._con)
