"""The sEMG paper's stiffness calibration of a person (§2.1.1, §2.1.3): rest, then a maximal
voluntary contraction (MVC) per muscle, checked, saved and reused.

Rest gives each channel's pre-contact level aᵢ(0); each muscle's MVC trial gives the
RMS its activations are normalised by (1 = MVC). Both come out of the offline chain of
:func:`~vistiff.signals.emg_activation` (zero phase, the same notch, band limits and RMS
window as the live stream). A calibration is refused, with the reason, when:

* a channel is dead: flat, or its MVC RMS under :data:`DEAD_RMS` of the raw unit;
* a channel saturates: more than :data:`SATURATED_FRACTION` of its MVC samples sit within
  0.1 % of their largest magnitude (the amplifier's rail);
* an MVC is not above rest: under :data:`MVC_OVER_REST` times the resting RMS.

Each level is the mean RMS over the middle half of its trial, past the reaction at the
prompt and before the person tires or lets go.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.errors import CalibrationError, InvalidArgumentError, StreamLostError
from vistiff.signals.emg import emg_activation

MVC_OVER_REST = 3.0  # an MVC must reach ≥ 3× the resting RMS
SATURATED_FRACTION = 0.005  # > 0.5 % of an MVC's samples at the rail = clipping
DEAD_RMS = 1e-9  # RMS (raw unit) below which a channel carries no signal
FORMAT = "vistiff-emg-calibration-1"


@dataclass(frozen=True)
class EMGCalibration:
    """One person's sEMG calibration for one channel layout.

    Attributes
    ----------
    channels : tuple of str
        Muscle (channel) names, in the stream's order.
    fs : float
        Sampling rate it was made at, Hz.
    mains : float
        Notched mains frequency, Hz.
    window, shift : int
        RMS window and shift, samples.
    mvc : tuple of float
        MVC RMS per channel, in the filtered, rectified raw unit.
    rest : tuple of float
        Resting RMS per channel, same unit.
    """

    channels: tuple[str, ...]
    fs: float
    mains: float
    window: int
    shift: int
    mvc: tuple[float, ...]
    rest: tuple[float, ...]

    @property
    def baseline(self) -> np.ndarray:
        """Pre-contact activations aᵢ(0) (channels,), MVC units: rest / MVC."""
        return np.asarray(self.rest) / np.asarray(self.mvc)

    def to_json(self) -> str:
        """The calibration as a JSON document (with its format tag)."""
        return json.dumps({"format": FORMAT, **asdict(self)})

    @classmethod
    def from_json(cls, text: str, where: str = "calibration") -> EMGCalibration:
        """Parse :meth:`to_json`'s output; a wrong format or field is named."""
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{where} is not JSON ({exc})") from exc
        if not isinstance(doc, dict) or doc.pop("format", None) != FORMAT:
            raise CalibrationError(f"{where} is not a vistiff sEMG calibration ({FORMAT})")
        try:
            cal = cls(channels=tuple(str(c) for c in doc["channels"]), fs=float(doc["fs"]),
                      mains=float(doc["mains"]), window=int(doc["window"]),
                      shift=int(doc["shift"]), mvc=tuple(float(v) for v in doc["mvc"]),
                      rest=tuple(float(v) for v in doc["rest"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"{where} lacks or garbles a field ({exc!r})") from exc
        check_levels(cal)
        return cal

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_json` to ``path``."""
        Path(path).write_text(self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | Path) -> EMGCalibration:
        """Read a calibration saved with :meth:`save`."""
        p = Path(path)
        if not p.is_file():
            raise InvalidArgumentError(f"no calibration file at {p}")
        return cls.from_json(p.read_text(), str(p))

    def check_layout(self, channels: int, fs: float, names: Sequence[str] | None = None) -> None:
        """Refuse use with a stream of another layout: channel count, names or rate."""
        problems = []
        if channels != len(self.channels):
            problems.append(f"{channels} channels, not its {len(self.channels)}")
        if names is not None and tuple(names) != self.channels:
            problems.append(f"channels {list(names)}, not its {list(self.channels)}")
        if abs(fs - self.fs) > 1e-6 * self.fs:
            problems.append(f"{fs:g} Hz, not its {self.fs:g} Hz")
        if problems:
            raise CalibrationError("the calibration was made for another channel layout: the "
                                   "stream has " + "; ".join(problems) + ". Calibrate again "
                                   "(without --calibration).")


def check_levels(cal: EMGCalibration) -> None:
    """Refuse levels that are non-finite, dead, or with an MVC not above rest."""
    mvc, rest = np.asarray(cal.mvc), np.asarray(cal.rest)
    n = len(cal.channels)
    if mvc.shape != (n,) or rest.shape != (n,) or n < 2:
        raise CalibrationError(f"a calibration needs ≥ 2 channels with one MVC and one rest "
                               f"level each, got {n} names, {mvc.shape}, {rest.shape}")
    if not (np.all(np.isfinite(mvc)) and np.all(np.isfinite(rest))) or np.any(rest < 0):
        raise CalibrationError(f"MVC and rest levels must be finite and ≥ 0, got {mvc}, {rest}")
    for i, name in enumerate(cal.channels):
        if mvc[i] < DEAD_RMS:
            raise CalibrationError(f"channel {i} ({name}) is dead: its MVC RMS is {mvc[i]:.3g} "
                                   "(a disconnected electrode?)")
        if mvc[i] < MVC_OVER_REST * rest[i]:
            raise CalibrationError(
                f"channel {i} ({name}): MVC RMS {mvc[i]:.4g} is not above rest "
                f"({rest[i]:.4g}); it must reach {MVC_OVER_REST:g}× rest. Contract that "
                "muscle as hard as you can, or check the electrode's placement")


def _saturation(x: np.ndarray) -> float:
    """Fraction of samples within 0.1 % of the largest magnitude (a clipping plateau)."""
    peak = np.max(np.abs(x))
    return float(np.mean(np.abs(x) >= 0.999 * peak)) if peak > 0 else 0.0


def _level(raw: np.ndarray, fs: float, mains: float, window: int, shift: int) -> np.ndarray:
    """Mean RMS (channels,) over the middle half of a trial, offline chain, raw unit."""
    rms = emg_activation(raw, fs, mvc=1.0, window=window, shift=shift, mains=mains)
    n = rms.shape[0]
    return rms[n // 4: max(n // 4 + 1, 3 * n // 4)].mean(axis=0)


def calibrate(rest: np.ndarray, mvc_trials: Sequence[np.ndarray], fs: float,
              channels: Sequence[str], mains: float = 50.0, window: int = 100,
              shift: int = 20) -> EMGCalibration:
    """An :class:`EMGCalibration` from a resting recording and one MVC trial per muscle.

    Parameters
    ----------
    rest : (T, C) array
        Raw sEMG at rest.
    mvc_trials : sequence of C (T_i, C) arrays
        Trial i: muscle i contracted maximally (its channel i gives MVC i).
    fs : float
        Sampling rate, Hz (> 1000).
    channels : sequence of C str
        Muscle names.
    mains, window, shift
        As in :func:`~vistiff.signals.emg_activation`.

    Raises
    ------
    CalibrationError
        A dead or saturated channel, or an MVC not above rest (the channel is named).
    """
    names = tuple(str(c) for c in channels)
    rest = np.asarray(rest, dtype=np.float64)
    if rest.ndim != 2 or rest.shape[1] != len(names) or len(mvc_trials) != len(names):
        raise InvalidArgumentError(
            f"rest must be (T, {len(names)}) and mvc_trials hold {len(names)} trials (one per "
            f"channel {list(names)}), got {rest.shape} and {len(mvc_trials)} trials")
    fs = finite_scalar("fs", fs, 0.0, np.inf, low_open=True)
    for i, name in enumerate(names):
        if np.ptp(rest[:, i]) == 0:
            raise CalibrationError(f"channel {i} ({name}) is dead: a flat line at rest "
                                   "(a disconnected electrode?)")
    rest_level = _level(rest, fs, mains, window, shift)
    mvc = []
    for i, (name, trial) in enumerate(zip(names, mvc_trials, strict=True)):
        trial = np.asarray(trial, dtype=np.float64)
        if trial.ndim != 2 or trial.shape[1] != len(names):
            raise InvalidArgumentError(f"MVC trial {i} must be (T, {len(names)}), got "
                                       f"{trial.shape}")
        sat = _saturation(trial[:, i])
        if sat > SATURATED_FRACTION:
            raise CalibrationError(
                f"channel {i} ({name}) saturates during its MVC: {100 * sat:.1f} % of the "
                f"samples sit at ±{np.max(np.abs(trial[:, i])):.4g} (the amplifier's rail). "
                "Lower the amplifier's gain and calibrate again")
        mvc.append(float(_level(trial, fs, mains, window, shift)[i]))
    cal = EMGCalibration(names, fs, float(mains), int(window), int(shift), tuple(mvc),
                         tuple(float(v) for v in rest_level))
    check_levels(cal)
    return cal


def record(source, seconds: float, timeout: float | None = None) -> np.ndarray:
    """``seconds`` of samples (T, channels) from a live source (``pull()``, ``fs``), counted
    by samples, not by the wall clock.

    Raises
    ------
    StreamLostError
        Nothing arrived for ``timeout`` s (default 1 s), or the source went away.
    """
    need = int(round(seconds * source.fs))
    timeout = 1.0 if timeout is None else timeout
    rows, got, last = [], 0, time.monotonic()
    while got < need:
        x, _ = source.pull()
        if x.shape[0]:
            rows.append(x)
            got, last = got + x.shape[0], time.monotonic()
        elif time.monotonic() - last > timeout:
            raise StreamLostError(f"the sEMG stream sent nothing for {timeout:g} s during "
                                  "calibration", time.monotonic() - last)
        else:
            time.sleep(0.005)
    return np.concatenate(rows)[:need]


def guided(source, channels: Sequence[str], prompt: Callable[[str], None],
           rest_s: float = 5.0, mvc_s: float = 3.0, pause_s: float = 2.0,
           mains: float = 50.0, window: int = 100, shift: int = 20) -> EMGCalibration:
    """Calibrate a person live: rest, then an MVC per muscle, each announced by ``prompt``.

    Parameters
    ----------
    source
        A live source (:class:`~vistiff.signals.LSLSource` or a real-time
        :class:`~vistiff.signals.FileReplaySource`).
    channels : sequence of str
        The muscles, in the stream's channel order.
    prompt : callable
        Shows one instruction to the person (e.g. prints it).
    rest_s, mvc_s, pause_s : float
        Seconds of rest, of each contraction, and of relaxing between contractions.

    Returns
    -------
    EMGCalibration
        Checked as by :func:`calibrate`.
    """
    for name, value in (("rest_s", rest_s), ("mvc_s", mvc_s)):
        finite_scalar(name, value, 0.2, np.inf)
    prompt(f"calibration: relax both arms completely for {rest_s:g} s")
    rest = record(source, rest_s)
    trials = []
    for name in channels:
        prompt(f"calibration: contract the {name} as hard as you can and hold it for "
               f"{mvc_s:g} s, now")
        trials.append(record(source, mvc_s))
        if pause_s > 0:
            prompt(f"calibration: relax ({pause_s:g} s)")
            record(source, pause_s)
    return calibrate(rest, trials, source.fs, channels, mains, window, shift)
