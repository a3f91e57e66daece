"""Encode RGB frames to an MP4 file (H.264) with PyAV, atomically."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from fractions import Fraction
from pathlib import Path

import numpy as np

from vistiff.errors import RenderError

#: Encoders tried in order; the first one this PyAV build has is used.
CODECS = ("libx264", "libopenh264", "mpeg4")


def _codec() -> str:
    import av

    available = av.codecs_available
    for name in CODECS:
        if name in available:
            return name
    raise RenderError(f"this PyAV build has none of the video encoders {list(CODECS)}")


def _stream(container, size: tuple[int, int], fps: float):
    """An H.264 (else MPEG-4) stream of ``size`` = (height, width) at ``fps``."""
    stream = container.add_stream(_codec(), rate=Fraction(fps).limit_denominator(1001))
    stream.height, stream.width = size
    stream.pix_fmt = "yuv420p"
    if stream.codec_context.name == "libx264":
        stream.options = {"crf": "23", "preset": "veryfast"}
    return stream


def write_mp4(path: str | Path, frames: Iterable[np.ndarray], fps: float,
              on_frame: Callable[[], None] | None = None) -> int:
    """Write ``frames`` ((H, W, 3) uint8 RGB each, all one size) to ``path``.

    The file is written next to ``path`` under a temporary name and renamed at the
    end: an interrupted encode never leaves a truncated MP4 under the final name.

    Returns
    -------
    int
        Number of frames written.
    """
    try:
        import av
    except ImportError as exc:
        raise RenderError("writing videos needs PyAV: pip install 'vistiff[video]'") from exc
    path = Path(path)
    tmp = path.with_name(f".{path.name}.part")
    count = 0
    try:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = None
            for rgb in frames:
                if stream is None:
                    stream = _stream(container, rgb.shape[:2], fps)
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
                container.mux(stream.encode(frame))
                count += 1
                if on_frame is not None:
                    on_frame()
            if stream is None:
                raise RenderError(f"no frames to write to {path}")
            container.mux(stream.encode())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return count
