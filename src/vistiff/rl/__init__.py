"""Hierarchical RL over impedance primitives (HRL paper, MAPLE).

Importing this package needs no PyTorch: the task specs, primitives, affordances, the
adaptive law and the environments are numpy, and importing it (which ``import vistiff``
does) registers the primitive environments ``vistiff/<Task>Primitives-v0``. The learner
(:mod:`vistiff.rl.sac`), training (:mod:`vistiff.rl.train`) and the replay buffer need
the ``rl`` extra.
"""

from vistiff.rl import affordance, policy_file  # noqa: F401  (adds the hrl-policy kind)
from vistiff.rl.adaptive import AdaptiveStiffness
from vistiff.rl.pamdp import METHODS, make_env
from vistiff.rl.primitives import ImpedancePrimitives, PrimitiveResult
from vistiff.rl.spec import SPECS, TASKS, PrimitiveSpec, make_task, spec_for

__all__ = ["METHODS", "SPECS", "TASKS", "AdaptiveStiffness", "ImpedancePrimitives",
           "PrimitiveResult", "PrimitiveSpec", "affordance", "make_env", "make_task", "spec_for"]
