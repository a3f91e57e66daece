"""Hierarchical RL over impedance primitives (HRL paper, MAPLE).

Importing this package needs no PyTorch: primitives, affordances, the adaptive law and
the environments are numpy. The learner (:mod:`vistiff.rl.sac`), training
(:mod:`vistiff.rl.train`) and the replay buffer need the ``rl`` extra.
"""

from vistiff.rl import affordance
from vistiff.rl.adaptive import AdaptiveStiffness
from vistiff.rl.pamdp import METHODS, TASKS, make_env
from vistiff.rl.primitives import ImpedancePrimitives, PrimitiveResult, make_task

__all__ = ["METHODS", "TASKS", "AdaptiveStiffness", "ImpedancePrimitives", "PrimitiveResult",
           "affordance", "make_env", "make_task"]
