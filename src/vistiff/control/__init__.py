"""Control: the Cartesian impedance controller and its damping designs."""

# Before any compiled function of the package is defined: see _cache.py.
from vistiff.control import _cache

_cache.install()

from vistiff.control._kernel import KernelArgs, impedance_tick  # noqa: E402
from vistiff.control.damping import (  # noqa: E402
    double_diagonalization_damping,
    sqrtm_spd,
    unit_mass_damping,
)
from vistiff.control.impedance import (  # noqa: E402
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
