"""The simulated Franka Panda: model building, tools and state access."""

from vistiff.robot.panda import TCP_SITE, add_panda, configure_options, panda_spec
from vistiff.robot.robot import Robot
from vistiff.robot.tools import TOOLS

__all__ = ["TCP_SITE", "TOOLS", "Robot", "add_panda", "configure_options", "panda_spec"]
