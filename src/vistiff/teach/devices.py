"""Input devices behind one interface: each yields a pose increment and a stiffness channel.

Real devices are optional: :class:`SpaceMouseDevice` needs ``pyspacemouse``,
:class:`GamepadDevice` needs ``pygame``; both fail with a clear message when
absent. :class:`KeyboardDevice` reads keys from MuJoCo's viewer.
:class:`~vistiff.teach.VirtualTutor` implements the same interface.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from vistiff.errors import VistiffError


class DeviceUnavailableError(VistiffError, RuntimeError):
    """A hardware input device (or its driver package) is not available."""


@dataclass
class DeviceReading:
    """One reading: pose increment (world frame), stiffness channel, gripper.

    Attributes
    ----------
    delta_pos : (3,) array
        Commanded translation since the last reading, m.
    delta_rot : (3,) array
        Commanded rotation vector since the last reading, rad.
    channel : float
        Stiffness-channel value (potentiometer voltage, V).
    gripper : str, float or None
        Gripper command, as in :class:`~vistiff.Command`.
    """

    delta_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    delta_rot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channel: float = 0.0
    gripper: str | float | None = None


class Device(Protocol):
    """What the teleoperation loop needs from an input device.

    A device may also define ``observe(tcp_pos, target)``: the loop then calls it
    after every tick with the measured TCP position and the commanded target
    (3,) m, what a person at the device sees (:class:`~vistiff.teach.ReactiveTeacher`).
    """

    name: str

    def reset(self, start_pos: np.ndarray) -> None:
        """Called when teaching starts, with the robot's TCP position (3,), m."""

    def read(self, t: float, dt: float) -> DeviceReading:
        """The reading for time ``t`` (s), ``dt`` s after the previous one."""

    def feedback(self, force: np.ndarray) -> None:
        """Render the (scaled) robot force (3,) N on the device."""


class KeyboardDevice:
    """Arrow keys / PgUp-PgDn move the target, +/− set the stiffness channel.

    Each press moves the target by :attr:`STEP` m (MuJoCo's viewer reports presses, not
    releases, so a held key counts once); the robot follows at ``speed`` m/s. Pass
    :meth:`key_callback` as ``key_callback`` to ``mujoco.viewer.launch_passive``.
    """

    name = "keyboard"
    #: Target displacement per key press, m.
    STEP = 0.005
    #: Stiffness-channel change per key press, V.
    CHANNEL_STEP = 0.25
    # GLFW key codes.
    _KEYS = {262: (0, -1), 263: (0, 1), 264: (1, 1), 265: (1, -1), 266: (2, 1), 267: (2, -1)}
    _UP, _DOWN = (ord("+"), ord("="), 334), (ord("-"), 333)  # 334/333: keypad + and -
    #: The keys and what they do, for on-screen help.
    HELP = (("Left / Right", "target x + / x -"), ("Up / Down", "target y - / y +"),
            ("PgUp / PgDn", "target z + / z -"), ("+ (=) / -", "stiffness up / down"))

    def __init__(self, speed: float = 0.05, v_max: float = 5.0) -> None:
        self.speed, self.v_max = speed, v_max
        self._pending = np.zeros(3)
        self._channel = v_max

    def key_callback(self, keycode: int) -> None:
        """Handle one key press from the viewer."""
        if keycode in self._KEYS:
            axis, sign = self._KEYS[keycode]
            self._pending[axis] += sign * self.STEP
        elif keycode in self._UP:
            self._channel = min(self.v_max, self._channel + self.CHANNEL_STEP)
        elif keycode in self._DOWN:
            self._channel = max(0.0, self._channel - self.CHANNEL_STEP)

    @property
    def channel(self) -> float:
        """The stiffness-channel value now, V."""
        return self._channel

    def reset(self, start_pos: np.ndarray) -> None:
        self._pending[:] = 0.0

    def read(self, t: float, dt: float) -> DeviceReading:
        step = np.clip(self._pending, -self.speed * dt, self.speed * dt)
        self._pending -= step
        return DeviceReading(delta_pos=step, channel=self._channel)

    def feedback(self, force: np.ndarray) -> None:
        """A keyboard renders no force."""


class SpaceMouseDevice:
    """3Dconnexion SpaceMouse via ``pyspacemouse``; a button sets full stiffness."""

    name = "spacemouse"

    def __init__(self, speed: float = 0.1, rot_speed: float = 0.5, v_max: float = 5.0) -> None:
        try:
            import pyspacemouse  # type: ignore[import-not-found]
        except ImportError as exc:
            raise DeviceUnavailableError(
                "the SpaceMouse needs the optional package pyspacemouse "
                "(pip install pyspacemouse) and a connected device") from exc
        if not pyspacemouse.open():
            raise DeviceUnavailableError("no SpaceMouse found (pyspacemouse.open() failed)")
        self._sm = pyspacemouse
        self.speed, self.rot_speed, self.v_max = speed, rot_speed, v_max

    def reset(self, start_pos: np.ndarray) -> None:
        """Nothing to reset: the SpaceMouse reports rates."""

    def read(self, t: float, dt: float) -> DeviceReading:
        s = self._sm.read()
        lin = np.array([s.x, s.y, s.z]) * self.speed * dt
        rot = np.array([s.roll, s.pitch, s.yaw]) * self.rot_speed * dt
        channel = self.v_max if any(s.buttons) else 0.5 * self.v_max
        return DeviceReading(delta_pos=lin, delta_rot=rot, channel=channel)

    def feedback(self, force: np.ndarray) -> None:
        """A SpaceMouse renders no force."""


class GamepadDevice:
    """A gamepad via ``pygame``: sticks move, the right trigger is the stiffness channel."""

    name = "gamepad"

    def __init__(self, speed: float = 0.1, v_max: float = 5.0, index: int = 0) -> None:
        try:
            import pygame  # type: ignore[import-not-found]
        except ImportError as exc:
            raise DeviceUnavailableError(
                "the gamepad needs the optional package pygame (pip install pygame)") from exc
        pygame.init()
        pygame.joystick.init()
        if pygame.joystick.get_count() <= index:
            raise DeviceUnavailableError(f"no gamepad number {index} connected")
        self._pg = pygame
        self._js = pygame.joystick.Joystick(index)
        self.speed, self.v_max = speed, v_max

    def reset(self, start_pos: np.ndarray) -> None:
        """Nothing to reset: the sticks report rates."""

    def read(self, t: float, dt: float) -> DeviceReading:
        self._pg.event.pump()
        axes = [self._js.get_axis(i) for i in range(min(6, self._js.get_numaxes()))]
        axes += [0.0] * (6 - len(axes))
        lin = np.array([-axes[1], -axes[0], -axes[4]]) * self.speed * dt
        channel = (axes[5] + 1.0) / 2.0 * self.v_max
        return DeviceReading(delta_pos=lin, channel=channel)

    def feedback(self, force: np.ndarray) -> None:
        """Gamepads render no force (rumble is not force feedback)."""
