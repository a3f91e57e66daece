"""Streaming sources of sEMG samples: file replay (optionally at real time) and LSL."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff._extras import require
from vistiff.errors import InvalidArgumentError, StreamLostError, StreamNotFoundError


class FileReplaySource:
    """Replay a recording (T, channels) in chunks, at real time or as fast as possible.

    Parameters
    ----------
    data : (T, channels) array
        Samples (e.g. from :func:`vistiff.signals.read_csv`).
    fs : float
        Their sampling rate, Hz.
    chunk : int
        Samples per chunk.
    realtime : bool
        Pace the chunks at the recording's rate (sleeping as needed).
    """

    def __init__(self, data: np.ndarray, fs: float, chunk: int = 20,
                 realtime: bool = False) -> None:
        self.data = np.asarray(data, dtype=np.float64)
        if self.data.ndim == 1:
            self.data = self.data[:, None]
        if self.data.ndim != 2 or self.data.shape[0] < 1:
            raise InvalidArgumentError(f"data must be (T, channels), got {np.shape(data)}")
        self.fs = finite_scalar("fs", fs, 0.0, np.inf, low_open=True)
        self.chunk, self.realtime = positive_int("chunk", chunk), bool(realtime)
        self.name = "file"
        self._t0: float | None = None
        self._i = 0

    @property
    def channels(self) -> int:
        """Number of channels."""
        return self.data.shape[1]

    def now(self) -> float:
        """The replay's clock (``time.perf_counter``), s: the timestamps' time base."""
        return time.perf_counter()

    def pull(self) -> tuple[np.ndarray, np.ndarray]:
        """The samples due by now at the recording's rate since the first pull, with their
        timestamps (n, channels), (n,) s, as a live stream would deliver them.

        Raises
        ------
        StreamLostError
            Once the recording has been played to its end.
        """
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now
        n = self.data.shape[0]
        if self._i >= n:
            raise StreamLostError(f"the recording ended after {n / self.fs:.2f} s",
                                  now - (self._t0 + (n - 1) / self.fs))
        due = min(int((now - self._t0) * self.fs) + 1, n)
        idx = np.arange(self._i, due)
        self._i = max(due, self._i)
        return self.data[idx], self._t0 + idx / self.fs

    def close(self) -> None:
        """Nothing to release."""

    def __iter__(self) -> Iterator[np.ndarray]:
        start = time.perf_counter()
        for i in range(0, self.data.shape[0], self.chunk):
            if self.realtime:
                lag = i / self.fs - (time.perf_counter() - start)
                if lag > 0:
                    time.sleep(lag)
            yield self.data[i:i + self.chunk]


PULL_MAX = 16384  # samples per pull: 8 s at 2 kHz, more than a stall can leave waiting


def require_pylsl():
    """The ``pylsl`` module, or an error naming the extra that installs it."""
    return require("pylsl", "pylsl", "emg", "LSL streaming")


def _describe(info) -> str:
    return (f"{info.name()!r} (type {info.type()!r}, {info.channel_count()} channels at "
            f"{info.nominal_srate():g} Hz, from {info.hostname()})")


class LSLSource:
    """Samples from a Lab Streaming Layer outlet, with their timestamps on this machine's
    LSL clock (``pylsl``, the ``vistiff[emg]`` extra).

    The inlet corrects the outlet's clock to the local one (``proc_clocksync``) and leaves
    the timestamps otherwise as sent: LSL's de-jittering would smear a gap in the stream
    over the samples after it, hiding it. It does not reconnect: an outlet that goes
    away raises :class:`~vistiff.errors.StreamLostError` on the next :meth:`pull`.

    Parameters
    ----------
    stream_type : str
        The outlet's LSL type (e.g. ``"EMG"``).
    timeout : float
        Seconds to wait for the outlet to answer.
    channels : int, optional
        Channels the outlet must have.
    min_rate : float, optional
        Lowest acceptable nominal rate, Hz (an irregular-rate outlet, 0 Hz, is refused
        whenever this is given).
    chunk : int
        Samples per chunk of :meth:`__iter__` (the older, timestamp-free interface).

    Raises
    ------
    StreamNotFoundError
        No outlet of that type answered within ``timeout``; the message lists the ones found.
    InvalidArgumentError
        A channel count or rate that does not match.
    """

    def __init__(self, stream_type: str = "EMG", timeout: float = 5.0,
                 channels: int | None = None, min_rate: float | None = None,
                 chunk: int = 20) -> None:
        pylsl = require_pylsl()
        self._pylsl = pylsl
        timeout = finite_scalar("timeout", timeout, 0.0, np.inf, low_open=True)
        self.chunk = positive_int("chunk", chunk)
        streams = pylsl.resolve_byprop("type", stream_type, timeout=timeout)
        if not streams:
            found = pylsl.resolve_streams(wait_time=min(1.0, timeout))
            listing = "; ".join(_describe(i) for i in found) or "none"
            raise StreamNotFoundError(f"no LSL stream of type {stream_type!r} answered within "
                                      f"{timeout:g} s; streams found: {listing}")
        info = streams[0]
        self.name, self.type = info.name(), info.type()
        self.channels, self.fs = int(info.channel_count()), float(info.nominal_srate())
        if channels is not None and self.channels != positive_int("channels", channels):
            raise InvalidArgumentError(
                f"the LSL stream {_describe(info)} has {self.channels} channels, expected "
                f"{channels} (--emg-channels)")
        if min_rate is not None and self.fs < min_rate:
            raise InvalidArgumentError(
                f"the LSL stream {_describe(info)} samples at {self.fs:g} Hz; the sEMG "
                f"conditioning needs > {min_rate:g} Hz (its 500 Hz low-pass; the paper "
                "records at 2000 Hz)")
        self._inlet = pylsl.StreamInlet(
            info, max_buflen=30, recover=False,
            processing_flags=pylsl.proc_clocksync)
        self._inlet.open_stream(timeout=timeout)
        # The first clock-offset estimate blocks (about half a second): take it now, not in
        # the first pull of a running demonstration.
        self._inlet.time_correction(timeout=timeout)

    def now(self) -> float:
        """This machine's LSL clock, s (the timestamps' time base)."""
        return float(self._pylsl.local_clock())

    def pull(self) -> tuple[np.ndarray, np.ndarray]:
        """Every sample that has arrived, without waiting: (n, channels) and (n,) s."""
        from pylsl.util import LostError  # type: ignore[import-not-found]

        try:
            samples, stamps = self._inlet.pull_chunk(timeout=0.0, max_samples=PULL_MAX)
        except LostError as exc:
            raise StreamLostError(f"the LSL stream {self.name!r} was lost (its outlet went "
                                  "away)", np.nan) from exc
        if not samples:
            return np.zeros((0, self.channels)), np.zeros(0)
        return np.asarray(samples, dtype=np.float64), np.asarray(stamps, dtype=np.float64)

    def close(self) -> None:
        """Close the inlet."""
        self._inlet.close_stream()

    def __iter__(self) -> Iterator[np.ndarray]:
        while True:
            samples, _ = self._inlet.pull_chunk(max_samples=self.chunk, timeout=1.0)
            if samples:
                yield np.asarray(samples, dtype=np.float64)
