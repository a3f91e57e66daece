"""``empty``: the Panda on a table, nothing else."""

from __future__ import annotations

import numpy as np

from vistiff.tasks.base import Task
from vistiff.tasks.registry import register


@register("empty")
class Empty(Task):
    """The robot on a table; the goal is simply to hold the commanded pose.

    ``success()`` is True while the TCP is within :attr:`tolerance` (m) of the
    controller's target, which makes ``empty`` the scene for controller tests,
    stiffness identification and benchmarks.
    """

    description = "the Panda on a table, nothing else: hold the commanded pose"
    tool = "gripper"
    tolerance = 0.005

    def success(self) -> bool:
        pos = self.data.site_xpos[self.robot.tcp_id]
        return bool(np.linalg.norm(pos - self.controller.target[0]) < self.tolerance)
