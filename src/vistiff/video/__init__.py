"""Videos of rollouts: offscreen MuJoCo rendering (EGL or OSMesa), an overlay with time,
commanded stiffness and contact force, MP4 encoding with PyAV (``pip install
'vistiff[video]'``)."""

from vistiff.video.encode import write_mp4
from vistiff.video.frames import FrameRenderer, Snapshot
from vistiff.video.recorder import VideoInfo, VideoRecorder

__all__ = ["FrameRenderer", "Snapshot", "VideoInfo", "VideoRecorder", "write_mp4"]
