"""Skills: DMPs (periodic, discrete; one contract, :class:`DMP`), variability-based
stiffness, skill players, and skills as versioned files (:func:`save_skill`,
:func:`load_skill`).
"""

from vistiff.skills.discrete_dmp import DiscreteDMP
from vistiff.skills.dmp import DMP
from vistiff.skills.dual_stage import DualStageSkill
from vistiff.skills.files import load_skill, read_header, save_skill
from vistiff.skills.gmr import GMR
from vistiff.skills.online_learning import OnlineCycleLearner
from vistiff.skills.periodic_dmp import PeriodicDMP
from vistiff.skills.player import PeriodicSkillPlayer
from vistiff.skills.variability import variability_stiffness

__all__ = [
    "OnlineCycleLearner",
    "DMP",
    "GMR",
    "DiscreteDMP",
    "DualStageSkill",
    "PeriodicDMP",
    "PeriodicSkillPlayer",
    "load_skill",
    "read_header",
    "save_skill",
    "variability_stiffness",
]
