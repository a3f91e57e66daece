"""Skills: DMPs (periodic, discrete), variability-based stiffness, skill players."""

from vistiff.skills.discrete_dmp import DiscreteDMP
from vistiff.skills.gmr import GMR
from vistiff.skills.periodic_dmp import PeriodicDMP
from vistiff.skills.player import PeriodicSkillPlayer
from vistiff.skills.variability import variability_stiffness

__all__ = ["GMR", "DiscreteDMP", "PeriodicDMP", "PeriodicSkillPlayer", "variability_stiffness"]
