"""Streaming sources of sEMG samples: file replay (optionally at real time) and LSL."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError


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

    @property
    def channels(self) -> int:
        """Number of channels."""
        return self.data.shape[1]

    def __iter__(self) -> Iterator[np.ndarray]:
        start = time.perf_counter()
        for i in range(0, self.data.shape[0], self.chunk):
            if self.realtime:
                lag = i / self.fs - (time.perf_counter() - start)
                if lag > 0:
                    time.sleep(lag)
            yield self.data[i:i + self.chunk]


class LSLSource:
    """Chunks from a Lab Streaming Layer inlet (needs ``pylsl``)."""

    def __init__(self, stream_type: str = "EMG", timeout: float = 5.0, chunk: int = 20) -> None:
        try:
            import pylsl  # type: ignore[import-not-found]
        except ImportError as exc:
            raise InvalidArgumentError("LSL streaming needs the optional package pylsl "
                                       "(pip install pylsl)") from exc
        streams = pylsl.resolve_byprop("type", stream_type, timeout=timeout)
        if not streams:
            raise InvalidArgumentError(f"no LSL stream of type {stream_type!r} found within "
                                       f"{timeout} s")
        self._inlet = pylsl.StreamInlet(streams[0])
        self.fs = float(streams[0].nominal_srate())
        self.chunk = chunk

    def __iter__(self) -> Iterator[np.ndarray]:
        while True:
            samples, _ = self._inlet.pull_chunk(max_samples=self.chunk)
            if samples:
                yield np.asarray(samples, dtype=np.float64)
