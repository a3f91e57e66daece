"""Where Commands go: the :class:`Backend` interface, the simulation, the safety layer.

>>> from vistiff.backends import SafetyLayer, SimBackend
>>> with SimBackend("empty") as robot:
...     layer = SafetyLayer(robot)
...     counts = layer.run(lambda state: None, duration=0.2)  # no producer: the watchdog holds
>>> counts["watchdog"]
1

Every Command passes :class:`SafetyLayer` between its producer and the backend, in
simulation and on hardware alike. Backends for real robots (``FrankyBackend``,
``PandaPyBackend``, optional extras) subclass :class:`Backend`; see ``docs/robot.md``.
:func:`measure_load` measures the static load the robot's model does not know
(:mod:`vistiff.backends.calibration`); :mod:`vistiff.backends.policy` plays primitive
policies through the safety layer.
"""

from vistiff.backends.base import Backend, Capabilities, RobotState, check_realisable
from vistiff.backends.calibration import LoadOffset, measure_load
from vistiff.backends.franky import FrankyBackend
from vistiff.backends.pandapy import PandaPyBackend
from vistiff.backends.safety import LIMIT_NAMES, Producer, SafetyLayer, SafetyLimits
from vistiff.backends.sim import SimBackend

__all__ = ["LIMIT_NAMES", "Backend", "Capabilities", "FrankyBackend", "LoadOffset",
           "PandaPyBackend", "Producer", "RobotState", "SafetyLayer", "SafetyLimits",
           "SimBackend", "check_realisable", "measure_load"]
