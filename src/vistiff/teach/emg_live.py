"""Live sEMG as the stiffness channel of teleoperation (sEMG paper §2.1): a person's muscles
set the robot's stiffness while any device moves the target.

The chain, every control tick: the samples that arrived (LSL or a real-time replay) →
:class:`~vistiff.signals.EMGStream` (notch, 30-500 Hz, rectification, MVC, RMS 50 ms every
10 ms at 2 kHz) → :func:`~vistiff.signals.antagonist_activation` against the calibrated
rest → the channel a ∈ [0, 1], which the teleoperation's linear interface maps onto
[k_min, k_max] (the paper's 300-2500 N/m). A new RMS value, and so a new stiffness, comes
every ``shift`` samples (100 Hz); the controller runs at 1 kHz.

The stream is watched, by the samples' timestamps and by the wall clock:

* **short gaps** (missing samples or NaN dropouts up to :attr:`StreamLimits.bridge`,
  100 ms) are bridged by interpolation, as offline, and marked (``bridged`` = 1);
* **long gaps** (a stream silent for longer than that, or a longer dropout) hold the
  channel at 0, i.e. the stiffness at k_min (300 N/m, the paper's constant and most
  compliant setting), with a warning on screen; once samples flow again the filters
  restart and the hold lasts :attr:`StreamLimits.settle` more (the notch's ring-down);
* **a lost stream** (silent for :attr:`StreamLimits.lost`, 1 s, or its outlet gone)
  raises :class:`~vistiff.errors.StreamLostError`: the teleoperation ends there, and the
  demonstration keeps what was recorded, marked incomplete.

The latency of each stiffness is the time from the newest raw sample in its RMS window
(its LSL timestamp) to the tick whose Command first carries it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from vistiff.errors import DropoutError, DropoutWarning, InvalidArgumentError, StreamLostError
from vistiff.signals import EMGStream, antagonist_activation
from vistiff.signals.emg_calibration import EMGCalibration
from vistiff.teach.devices import DeviceReading
from vistiff.teach.stiffness_interface import StiffnessInterface

OK, BRIDGED, HOLD = 0, 1, 2  # the ``state`` column of the emg stream


def emg_interface(k_min: float = 300.0, k_max: float = 2500.0,
                  k_rot: float = 30.0) -> StiffnessInterface:
    """The paper's stiffness calibration (eq. 8) as an interface: the channel a ∈ [0, 1]
    maps linearly onto [k_min, k_max] N/m on all three translations (k_r,1 = k_r,2 =
    k_r,3), the rotations held at ``k_rot`` Nm/rad (the paper's K_r,t = 30)."""
    return StiffnessInterface(v_max=1.0, k_min=(k_min,) * 3 + (0.0,) * 3,
                              k_max=(k_max,) * 3 + (0.0,) * 3,
                              offset=(0, 0, 0, k_rot, k_rot, k_rot), mapping="linear")


@dataclass(frozen=True)
class StreamLimits:
    """How long a stream may falter before each response, s."""

    bridge: float = 0.1
    lost: float = 1.0
    settle: float = 0.25

    def __post_init__(self) -> None:
        if not 0 < self.bridge < self.lost or self.settle < 0:
            raise InvalidArgumentError(f"need 0 < bridge < lost and settle ≥ 0, got {self}")


class LiveEMG:
    """Raw samples from ``source`` to a stiffness channel, with the stream's health.

    Parameters
    ----------
    source
        Has ``pull() -> (samples (n, C), stamps (n,))``, ``now()``, ``fs``, ``channels``
        and ``name`` (:class:`~vistiff.signals.LSLSource`,
        :class:`~vistiff.signals.FileReplaySource`).
    calibration : EMGCalibration
        Made for this channel layout (checked).
    k_min, k_max : float
        The stiffness range the channel spans, N/m (shown on screen).
    limits : StreamLimits
        Bridge, loss and settling limits.
    """

    def __init__(self, source, calibration: EMGCalibration, k_min: float = 300.0,
                 k_max: float = 2500.0, limits: StreamLimits | None = None) -> None:
        calibration.check_layout(source.channels, source.fs)
        self.source, self.cal = source, calibration
        self.k_min, self.k_max = float(k_min), float(k_max)
        self.limits = limits or StreamLimits()
        self.rows: dict[str, list[np.ndarray]] = {}
        self.events: list[tuple[float, str]] = []
        self._recorder = None

    # -- recording ---------------------------------------------------------------------
    def streams(self) -> dict[str, dict[str, tuple[int, ...]]]:
        """The side streams it records (:meth:`~vistiff.data.DemoRecorder.start`)."""
        c = (self.source.channels,)
        return {"emg_raw": {"raw": c, "time": (), "lsl_time": (), "bridged": ()},
                "emg": {"time": (), "lsl_time": (), "rms": c, "activation": (),
                        "stiffness": (), "latency": (), "state": ()}}

    def attrs(self) -> dict[str, object]:
        """Group attributes: the calibration and the stream it came from."""
        return {"emg_calibration": self.cal.to_json(), "emg_source": str(self.source.name),
                "emg_fs": float(self.source.fs)}

    def final_attrs(self) -> dict[str, object]:
        """Attributes known at the end: the events and the latency statistics."""
        lat = self.latencies()
        out: dict[str, object] = {"emg_events": repr(self.events)}
        if lat.size:
            out |= {"emg_latency_median_s": float(np.median(lat)),
                    "emg_latency_p95_s": float(np.percentile(lat, 95))}
        return out

    def attach(self, recorder) -> None:
        """Write the streams into ``recorder`` as they come (after its ``start``)."""
        self._recorder = recorder

    # -- the loop ----------------------------------------------------------------------
    def start(self, sim_time: float) -> None:
        """Begin at simulated time ``sim_time``: fresh filters, nothing held, clocks tied."""
        cal = self.cal
        self._stream = EMGStream(len(cal.channels), cal.fs, np.asarray(cal.mvc), cal.window,
                                 cal.shift, cal.mains, self.limits.bridge)
        self._offset = sim_time - self.source.now()  # sim time = LSL time + offset
        self._last_stamp: float | None = None
        self._last_arrival = self.source.now()
        self._hold_until = -np.inf
        self.channel, self.state = 0.0, OK
        self._rate: list[tuple[float, int]] = []
        self._recorder = None  # attached after the recording starts
        self.n_bridged = self.n_samples = 0
        self._pending_latency: float | None = None
        while True:  # what was buffered before the start settles the filters, unrecorded
            x, stamps = self.source.pull()
            if not x.shape[0]:
                break
            self._feed(x, stamps, sim_time)
        self.latency_log: list[float] = []
        self.n_bridged = self.n_samples = 0
        self._pending_latency = None
        self.events = []

    def update(self, sim_time: float) -> float:
        """Pull what arrived, condition it, and return the channel a ∈ [0, 1] for this tick.

        Raises
        ------
        StreamLostError
            Silent for :attr:`StreamLimits.lost`, or the outlet went away.
        """
        now = self.source.now()
        # A sample of age δ maps to sim_time − δ: right even when the loop falls behind.
        self._offset = sim_time - now
        try:
            x, stamps = self.source.pull()
        except StreamLostError:
            self._event(sim_time, "lost: the source went away")
            raise
        if x.shape[0]:
            self._last_arrival = now
            self._rate.append((now, x.shape[0]))
            self._feed(x, stamps, sim_time)
        silent = now - self._last_arrival
        if silent > self.limits.lost:
            self._event(sim_time, f"lost: no sample for {silent:.2f} s")
            raise StreamLostError(f"the sEMG stream {self.source.name!r} sent nothing for "
                                  f"{silent:.2f} s: lost", silent)
        if silent > self.limits.bridge:
            self._hold(sim_time, now, f"no sample for {silent:.2f} s")
        if now < self._hold_until:
            return 0.0
        if self._pending_latency is not None:  # this tick's Command is the first to carry it
            self.latency_log.append(self.source.now() - self._pending_latency)
            self._pending_latency = None
        return self.channel

    def _hold(self, sim_time: float, now: float, why: str) -> None:
        if self.state != HOLD:
            self._event(sim_time, f"hold at k_min: {why}")
        self.state = HOLD
        self._hold_until = max(self._hold_until, now + self.limits.settle)

    def _event(self, sim_time: float, text: str) -> None:
        self.events.append((round(float(sim_time), 4), text))

    def _feed(self, x: np.ndarray, stamps: np.ndarray, sim_time: float) -> None:
        """Fill short timestamp gaps with NaN (bridged downstream), restart after long ones."""
        fs = self.source.fs
        if self._last_stamp is not None:
            missing = int(round((stamps[0] - self._last_stamp) * fs)) - 1
            if missing > self.limits.bridge * fs:
                self._hold(sim_time, self.source.now(), f"a gap of {missing / fs:.2f} s")
                self._stream.reset()
            elif missing > 0:
                x = np.vstack((np.full((missing, x.shape[1]), np.nan), x))
                stamps = np.concatenate((self._last_stamp + np.arange(1, missing + 1) / fs,
                                         stamps))
        self._last_stamp = float(stamps[-1])
        nan = np.isnan(x).any(axis=1)
        if nan.any() and self.state == HOLD:  # still inside the long dropout: settle after it
            self._hold(sim_time, self.source.now(), "dropout")
        self.n_samples += x.shape[0]
        self.n_bridged += int(nan.sum())
        try:
            with warnings.catch_warnings():  # counted and shown on screen, not warned
                warnings.simplefilter("ignore", DropoutWarning)
                rms = self._stream.process(x)
        except DropoutError as exc:  # a dropout too long to bridge: restart, hold
            self._hold(sim_time, self.source.now(), str(exc).split(";")[0])
            self._stream.reset()
            rms = np.zeros((0, x.shape[1]))
        self._record_raw(x, stamps, nan)
        self._emit(rms, stamps, nan.any(), sim_time)

    def _emit(self, rms: np.ndarray, stamps: np.ndarray, bridged: bool, sim_time: float) -> None:
        """The channel from the newest RMS value; the emg stream's rows for all of them."""
        if rms.shape[0] == 0:
            return
        a = np.minimum(antagonist_activation(rms, self.cal.baseline), 1.0)
        # The m-th new RMS window ends at the raw sample (released - 1 - (m_last - m)·shift).
        ends = stamps[-1] - (np.arange(rms.shape[0])[::-1] * self.cal.shift) / self.source.fs
        self.channel = float(a[-1])
        held = self.source.now() < self._hold_until
        if not held and self.state == HOLD:
            self._event(sim_time, "stream healthy again: stiffness follows the muscles")
        self.state = HOLD if held else (BRIDGED if bridged else OK)
        self._pending_latency = float(ends[-1])
        k = self.k_min + (0.0 if held else 1.0) * a * (self.k_max - self.k_min)
        if self._recorder is not None:
            self._recorder.append_stream(
                "emg", time=ends + self._offset, lsl_time=ends, rms=rms, activation=a,
                stiffness=k, latency=self.source.now() - ends,
                state=np.full(a.shape, float(self.state)))

    def _record_raw(self, x: np.ndarray, stamps: np.ndarray, nan: np.ndarray) -> None:
        if self._recorder is not None:
            # A dropout is stored as 0 and marked: the file holds no NaN.
            self._recorder.append_stream("emg_raw", raw=np.nan_to_num(x),
                                         time=stamps + self._offset, lsl_time=stamps,
                                         bridged=nan.astype(float))

    # -- what the screen shows --------------------------------------------------------
    def latencies(self) -> np.ndarray:
        """Sample-to-Command latency of every stiffness applied so far, s."""
        return np.asarray(getattr(self, "latency_log", []), dtype=np.float64)

    def health(self) -> dict[str, float | str]:
        """Rate over the last second (Hz), latency (s), bridged samples, state."""
        now = self.source.now()
        recent = sum(n for t, n in self._rate if now - t <= 1.0)
        self._rate = [(t, n) for t, n in self._rate if now - t <= 1.0]
        lat = self.latencies()
        return {"rate_hz": float(recent), "latency_s": float(lat[-1]) if lat.size else np.nan,
                "bridged": float(self.n_bridged), "samples": float(self.n_samples),
                "state": ("ok", "bridged", "HOLD (k_min)")[self.state],
                "silent_s": float(now - self._last_arrival)}

    def status_line(self) -> str:
        """One line for the screen: activation, stiffness and the stream's health."""
        h = self.health()
        k = self.k_min + (0.0 if h["state"].startswith("HOLD") else self.channel) * (
            self.k_max - self.k_min)
        return (f"sEMG a = {self.channel:.2f}  K = {k:.0f} N/m  |  {h['rate_hz']:.0f} Hz, "
                f"latency {1000 * h['latency_s']:.0f} ms, bridged {h['bridged']:.0f}, "
                f"{h['state']}")


class EMGStiffnessDevice:
    """A device whose stiffness channel is the person's live sEMG; motion from ``device``.

    Parameters
    ----------
    device : Device
        Moves the target (keyboard, SpaceMouse, gamepad, scripted).
    emg : LiveEMG
        The live chain; its channel (a ∈ [0, 1]) replaces the device's.
    """

    def __init__(self, device, emg: LiveEMG) -> None:
        self.device, self.emg = device, emg
        self.name = f"{device.name}+emg:{emg.source.name}"
        self._t0 = 0.0
        if hasattr(device, "observe"):
            self.observe = device.observe

    def reset(self, start_pos: np.ndarray) -> None:
        """Start the device and the live chain."""
        self.device.reset(start_pos)
        self.emg.start(0.0)

    def read(self, t: float, dt: float) -> DeviceReading:
        """The device's motion with the live sEMG channel."""
        reading = self.device.read(t, dt)
        reading.channel = self.emg.update(t)
        return reading

    def feedback(self, force: np.ndarray) -> None:
        """Pass the robot force on to the device."""
        self.device.feedback(force)

    # The teleoperation loop's recording hooks.
    def record_spec(self) -> tuple[dict, dict]:
        """(side streams, attributes) to declare when the recording starts."""
        return self.emg.streams(), self.emg.attrs()

    def record_to(self, recorder) -> None:
        """Write the live streams into ``recorder``."""
        self.emg.attach(recorder)

    def record_end(self) -> dict[str, object]:
        """Attributes to add when the recording stops."""
        return self.emg.final_attrs()
