"""Control: the Cartesian impedance controller and its damping designs."""

from vistiff.control.damping import (
    double_diagonalization_damping,
    sqrtm_spd,
    unit_mass_damping,
)
from vistiff.control.impedance import (
    DEFAULT_MAX_STIFFNESS,
    DEFAULT_STIFFNESS,
    CartesianImpedance,
)

__all__ = [
    "DEFAULT_MAX_STIFFNESS",
    "DEFAULT_STIFFNESS",
    "CartesianImpedance",
    "double_diagonalization_damping",
    "sqrtm_spd",
    "unit_mass_damping",
]
