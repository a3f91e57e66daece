"""Hierarchical RL over impedance primitives (HRL paper, MAPLE): affordances and the
adaptive stiffness law. Primitives, the parameterised-action environment and the hybrid
SAC learner (``vistiff[rl]``) build on these."""

from vistiff.rl import affordance
from vistiff.rl.adaptive import AdaptiveStiffness

__all__ = ["AdaptiveStiffness", "affordance"]
