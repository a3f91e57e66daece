"""Control: the Cartesian impedance controller and its damping designs."""

# The compiled modules import _cache (numba's disk cache, see there) before they
# define anything.
from vistiff.control._kernel import KernelArgs, impedance_tick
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
    "KernelArgs",
    "double_diagonalization_damping",
    "impedance_tick",
    "sqrtm_spd",
    "unit_mass_damping",
]
