"""Signals: sEMG conditioning (offline and streaming), calibration, synthetic sEMG, readers."""

from vistiff.signals.calibration import (
    MotionCalibration,
    antagonist_activation,
    stiffness_from_activation,
    stiffness_matrix,
)
from vistiff.signals.dropouts import bridge_dropouts
from vistiff.signals.emg import EMGStream, emg_activation, rms_length, windowed_rms
from vistiff.signals.emg_calibration import EMGCalibration, calibrate
from vistiff.signals.readers import read_c3d, read_csv, read_edf
from vistiff.signals.sources import FileReplaySource, LSLSource
from vistiff.signals.synthetic import SyntheticEMGStream, synthetic_emg

__all__ = [
    "EMGCalibration",
    "EMGStream",
    "FileReplaySource",
    "LSLSource",
    "MotionCalibration",
    "SyntheticEMGStream",
    "antagonist_activation",
    "bridge_dropouts",
    "calibrate",
    "emg_activation",
    "read_c3d",
    "read_csv",
    "read_edf",
    "rms_length",
    "stiffness_from_activation",
    "stiffness_matrix",
    "synthetic_emg",
    "windowed_rms",
]
