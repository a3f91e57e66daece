"""Teaching by teleoperation: devices, stiffness interfaces, force feedback, virtual tutor."""

from vistiff.teach.devices import (
    Device,
    DeviceReading,
    DeviceUnavailableError,
    GamepadDevice,
    KeyboardDevice,
    SpaceMouseDevice,
)
from vistiff.teach.emg_teacher import MUSCLES, EMGTeacher, InstructedEMGTeacher, MuscleParams
from vistiff.teach.force_seeking import ForceSeekingTeacher
from vistiff.teach.human_model import HUMAN, HumanModelParams, ReactiveTeacher
from vistiff.teach.instructed import (
    LEVELS,
    InstructedTeacher,
    Instruction,
    Percept,
    cut_instructions,
    groove_instructions,
    screw_instructions,
)
from vistiff.teach.stiffness_interface import StiffnessInterface, potentiometer_stiffness
from vistiff.teach.teleop import TeleopLoop
from vistiff.teach.virtual_tutor import TutorPhase, VirtualTutor, groove_path, groove_strategy

__all__ = [
    "Device",
    "DeviceReading",
    "DeviceUnavailableError",
    "EMGTeacher",
    "ForceSeekingTeacher",
    "GamepadDevice",
    "HUMAN",
    "HumanModelParams",
    "InstructedEMGTeacher",
    "InstructedTeacher",
    "Instruction",
    "LEVELS",
    "Percept",
    "KeyboardDevice",
    "MUSCLES",
    "MuscleParams",
    "ReactiveTeacher",
    "SpaceMouseDevice",
    "StiffnessInterface",
    "TeleopLoop",
    "TutorPhase",
    "VirtualTutor",
    "cut_instructions",
    "groove_instructions",
    "groove_path",
    "screw_instructions",
    "groove_strategy",
    "potentiometer_stiffness",
]
