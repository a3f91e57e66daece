"""Episodes in Rerun: the scene, the TCP, the stiffness ellipsoid, the wrench, the calls and
the sEMG on one timeline (``rerun-sdk``, the ``vistiff[viz]`` extra).

* :func:`~vistiff.viz.episode.log_episode` writes one recorded episode (a demo file's
  ``demo_<i>``, an ``eval --record`` episode, a LeRobot episode);
* :class:`~vistiff.viz.live.LiveRerun` streams a running loop at a lower rate;
* the maps from physics to pictures are in :mod:`vistiff.viz.maps`.
"""

from __future__ import annotations

from vistiff._extras import require


def require_rerun():
    """The ``rerun`` module, or an error naming the extra that installs it."""
    return require("rerun", "rerun-sdk", "viz", "Rerun recordings")
