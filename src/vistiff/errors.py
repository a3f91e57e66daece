"""Exceptions raised by vistiff.

Every error about user input derives from :class:`ValueError` so that callers
that only know the standard library still catch it.
"""

from __future__ import annotations


class VistiffError(Exception):
    """Base class of every vistiff-specific error."""


class InvalidArgumentError(VistiffError, ValueError):
    """An argument has the wrong shape, a non-finite value or is out of range."""


class NotSPDError(InvalidArgumentError):
    """A matrix that must be symmetric positive (semi-)definite is not."""


class DropoutError(InvalidArgumentError):
    """A recording holds a NaN gap longer than can be bridged.

    Attributes
    ----------
    channel : int
        Channel of the gap.
    sample : int
        Index of the gap's first NaN sample in the whole recording.
    time : float
        That sample's time from the recording's start, s.
    length : int
        Gap length, samples.
    """

    def __init__(self, message: str, channel: int, sample: int, time: float,
                 length: int) -> None:
        super().__init__(message)
        self.channel, self.sample, self.time, self.length = channel, sample, time, length


class DropoutWarning(UserWarning):
    """Short NaN gaps (sensor dropouts) in a recording were bridged by interpolation."""


class DamagedFileError(InvalidArgumentError):
    """Recorded data failed its checksum or could not be read back: the file is damaged.

    Attributes
    ----------
    path : str
        The file.
    episode, field : str or None
        Where the damage was found (None where it is in the file's structure).
    """

    def __init__(self, message: str, path: str, episode: str | None = None,
                 field: str | None = None) -> None:
        super().__init__(message)
        self.path, self.episode, self.field = path, episode, field


class DamagedDataWarning(UserWarning):
    """Reading with ``salvage``: a damaged episode was left out (named in the message)."""


class UncheckedDataWarning(UserWarning):
    """A file was written without checksums (an older vistiff): damage in it goes unseen."""


class LeftOpenWarning(UserWarning):
    """A file's writer left it open (killed mid-recording, or still writing): it is read as
    of its last flush."""


class SkillFileError(VistiffError, ValueError):
    """A skill file is missing, corrupted, foreign, or of an unknown version or kind."""


class CheckpointError(VistiffError, ValueError):
    """A training checkpoint or run folder is missing, corrupted, or not vistiff's."""


class RunExistsError(VistiffError, ValueError):
    """A training run folder exists and neither ``resume`` nor ``force`` was given."""


class SimulationError(VistiffError, RuntimeError):
    """The physics became invalid (NaN/inf or diverging accelerations) during a step."""


class StiffnessLimitWarning(UserWarning):
    """A commanded stiffness exceeded the controller's maximum and was clipped."""


class UnknownTaskError(VistiffError, KeyError):
    """``vistiff.make`` was given a name that is not registered."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class BackendError(VistiffError, RuntimeError):
    """A robot backend was used in the wrong state (before ``connect``, after ``close``), or
    refused to start (e.g. the robot stands outside the safety workspace)."""


class UnsupportedCommandError(BackendError, ValueError):
    """A Command asks for something the backend cannot realise (a feed-forward wrench, a
    full stiffness matrix, a gripper width, a stiffness above its range): it is refused,
    never dropped silently."""


class RenderError(VistiffError, RuntimeError):
    """Offscreen rendering is unavailable (no EGL or OSMesa) or a video cannot be written."""


class StreamNotFoundError(InvalidArgumentError):
    """No live stream (e.g. an LSL outlet) of the requested type answered in time."""


class StreamLostError(VistiffError, RuntimeError):
    """A live stream stopped delivering for longer than its loss limit, or its source
    went away.

    Attributes
    ----------
    silent_for : float
        Wall-clock seconds since its last sample when it was declared lost.
    """

    def __init__(self, message: str, silent_for: float) -> None:
        super().__init__(message)
        self.silent_for = silent_for


class CalibrationError(InvalidArgumentError):
    """An sEMG calibration cannot be used: MVC not above rest, a saturated or dead channel,
    or a calibration made for another channel layout."""


class StalePoseError(VistiffError, RuntimeError):
    """An object's pose is missing or older than allowed: the policy must hold, not act.

    Attributes
    ----------
    name : str
        The object.
    age : float
        Its pose's age, s (inf if none ever arrived).
    """

    def __init__(self, message: str, name: str, age: float) -> None:
        super().__init__(message)
        self.name, self.age = name, age
