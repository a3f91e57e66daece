"""A real LSL outlet on localhost playing synthetic raw sEMG at 2 kHz, as an amplifier would:
two antagonist channels whose envelope is a known activation program, with mains hum and
sensor noise (:class:`vistiff.signals.SyntheticEMGStream`).

The program starts when the first inlet connects, and is played by sample count in real
time: a consumer that counts samples (the calibration) sees its segments exactly.
"""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np

from vistiff.signals import SyntheticEMGStream, calibrate

FS = 2000.0
TONE = np.array([0.08, 0.06])  # resting activation of both muscles, MVC units
HUM, NOISE = 0.3, 0.01


def program(segments: list[tuple[float, float, float, float]]) -> np.ndarray:
    """Envelope (T, 2) from segments (seconds, flexor from→to, extensor end) ramps.

    Each segment is ``(seconds, c_start, c_end, mvc)``: a co-contraction ramp c on top of
    the tone on both muscles, or, with ``mvc`` = 1 or 2, a maximal contraction of muscle
    0 or 1 alone.
    """
    rows = []
    for seconds, c0, c1, mvc in segments:
        n = int(round(seconds * FS))
        c = np.linspace(c0, c1, n)[:, None]
        env = TONE + c * np.ones((1, 2))
        if mvc:
            env = np.tile(TONE, (n, 1))
            env[:, int(mvc) - 1] = 1.0
        rows.append(np.clip(env, 0.0, 1.0))
    return np.concatenate(rows)


def co_contraction(segments, t: np.ndarray) -> np.ndarray:
    """The known co-contraction c(t) of a program (0 during MVC segments), t in s (…,)."""
    edges, c = [0.0], []
    for seconds, c0, c1, mvc in segments:
        edges.append(edges[-1] + seconds)
        c.append((c0, c1, mvc))
    out = np.zeros_like(t, dtype=float)
    for (a, b), (c0, c1, mvc) in zip(zip(edges[:-1], edges[1:], strict=True), c, strict=True):
        inside = (t >= a) & (t < b)
        if not mvc:
            out[inside] = c0 + (c1 - c0) * (t[inside] - a) / (b - a)
    return out


def calibration_for(seed: int = 99):
    """A calibration of the synthetic person, recorded offline with its own generator."""
    gen = SyntheticEMGStream(2, np.random.default_rng(seed), FS, mains_amplitude=HUM,
                             baseline_noise=NOISE)
    rest = gen.generate(np.tile(TONE, (int(2 * FS), 1)))
    trials = []
    for i in range(2):
        env = np.tile(TONE, (int(2 * FS), 1))
        env[:, i] = 1.0
        trials.append(gen.generate(env))
    return calibrate(rest, trials, FS, ("flexor", "extensor"))


class Outlet:
    """Play ``envelope`` (T, 2) through an LSL outlet of type ``stream_type``.

    ``stall`` = (at_s, for_s) stops pushing for a while (the samples of that time are
    never sent, as from a radio dropout); ``kill_at`` destroys the outlet then.
    """

    def __init__(self, envelope: np.ndarray, stream_type: str, seed: int = 0,
                 stall: tuple[float, float] | None = None, kill_at: float | None = None,
                 chunk: int = 20) -> None:
        import pylsl

        self.pylsl = pylsl
        self.raw = SyntheticEMGStream(2, np.random.default_rng(seed), FS, mains_amplitude=HUM,
                                      baseline_noise=NOISE).generate(envelope)
        info = pylsl.StreamInfo(f"synthetic-emg-{stream_type}", stream_type, 2, FS,
                                pylsl.cf_float32, uuid.uuid4().hex)
        self.outlet = pylsl.StreamOutlet(info, chunk_size=chunk)
        self.stall, self.kill_at, self.chunk = stall, kill_at, chunk
        self.start_stamp: float | None = None  # LSL time of sample 0
        self.done = threading.Event()
        self._thread = threading.Thread(target=self._play, daemon=True)
        self._thread.start()

    def _play(self) -> None:
        pylsl = self.pylsl
        while not self.outlet.have_consumers():
            time.sleep(0.002)
        start = pylsl.local_clock() + 0.02
        self.start_stamp = start
        n = self.raw.shape[0]
        for i in range(0, n, self.chunk):
            t = i / FS
            if self.kill_at is not None and t >= self.kill_at:
                del self.outlet
                break
            if self.stall is not None and self.stall[0] <= t < sum(self.stall):
                time.sleep(max(0.0, start + t + self.chunk / FS - pylsl.local_clock()))
                continue
            lag = start + (i + self.chunk) / FS - pylsl.local_clock()
            if lag > 0:
                time.sleep(lag)
            stamps = start + np.arange(i, min(i + self.chunk, n)) / FS
            self.outlet.push_chunk(self.raw[i:i + self.chunk].tolist(), stamps.tolist())
        self.done.set()

    def join(self, timeout: float = 30.0) -> None:
        """Wait for the program to end."""
        self._thread.join(timeout)
