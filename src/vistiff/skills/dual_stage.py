"""The dual-stage GMM/GMR skill of the sEMG paper (§2.2, §3.1, eqs. 31-36).

Stage 1 maps normalised time s ∈ [0, 1] (eq. 35) to motion; stage 2 maps the
normalised remaining distance Δp = ‖p − p_g‖/‖p_c − p_g‖ (eq. 36, p_c where
contact began) to muscle activation. The player blends the stiffness
K_d = αK_c + βK_v, β = 1 − α (eqs. 31-33): α = 1 in free motion (constant
K_c), α = 0 once in contact (|F| ≥ 5 N or ‖p − p_g‖ ≤ 5 cm), where
K_v = k_min + a(Δp)(k_max − k_min). Damping follows from K with ζ = 1 in the
controller (eq. 34).
"""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.command import Command
from vistiff.errors import InvalidArgumentError
from vistiff.frames import TOOL_DOWN
from vistiff.skills.gmr import GMR


class DualStageSkill:
    """Time → motion and distance → activation, played as Commands.

    Parameters
    ----------
    goal : (3,) array
        Goal position p_g (end of the contact stage), m.
    duration : float
        Length of the skill, s (s = t / duration).
    k_min, k_max : float
        Variable stiffness range, N/m (paper: 300, 2500).
    k_constant, k_rot : float
        Free-motion translational (N/m) and rotational (Nm/rad) stiffness (300, 30).
    force_threshold, distance_threshold : float
        Contact detection: |F| ≥ 5 N or distance to the goal ≤ 0.05 m.
    n_motion, n_activation : int
        Gaussians of the two stages (5 and 10 in the paper).
    """

    def __init__(self, goal: np.ndarray, duration: float, k_min: float = 300.0,
                 k_max: float = 2500.0, k_constant: float = 300.0, k_rot: float = 30.0,
                 force_threshold: float = 5.0, distance_threshold: float = 0.05,
                 n_motion: int = 5, n_activation: int = 10, seed: int = 0) -> None:
        self.goal = finite_array("goal", goal, ((3,),))
        self.duration = finite_scalar("duration", duration, 0.0, np.inf, low_open=True)
        self.k_min = finite_scalar("k_min", k_min, 0.0)
        self.k_max = finite_scalar("k_max", k_max, 0.0)
        if self.k_min > self.k_max:
            raise InvalidArgumentError(f"k_min must not exceed k_max, got {k_min} > {k_max}")
        self.k_constant = finite_scalar("k_constant", k_constant, 0.0)
        self.k_rot = finite_scalar("k_rot", k_rot, 0.0)
        self.force_threshold = finite_scalar("force_threshold", force_threshold, 0.0)
        self.distance_threshold = finite_scalar("distance_threshold", distance_threshold, 0.0)
        self.motion = GMR(n_motion, seed=seed)
        self.activation = GMR(n_activation, seed=seed)
        self.reset()

    def contact_mask(self, pos: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Contact samples of a demonstration: after |F| ≥ threshold or near the goal first
        happened, and within the distance threshold of the goal. pos (T, 3), force (T, 3)."""
        dist = np.linalg.norm(pos - self.goal, axis=1)
        hit = (np.linalg.norm(force, axis=1) >= self.force_threshold) | (
            dist <= self.distance_threshold)
        mask = np.zeros(len(dist), dtype=bool)
        if hit.any():
            mask[np.argmax(hit):] = True
        return mask & (dist <= self.distance_threshold)

    def fit(self, demos: list[dict]) -> DualStageSkill:
        """Learn from demonstrations with ``time`` (T,), ``cmd_pos`` (T, 3), ``tcp_pos``
        (T, 3), ``wrench`` (T, 6) and ``activation`` (T,) in [0, 1]."""
        if not demos:
            raise InvalidArgumentError("fit needs at least one demonstration")
        s, motion, dp, act = [], [], [], []
        for i, d in enumerate(demos):
            t = np.asarray(d["time"], dtype=np.float64)
            if t.size < 2 or t[-1] <= t[0]:
                raise InvalidArgumentError(f"demos[{i}] needs increasing time stamps")
            s.append((t - t[0]) / (t[-1] - t[0]))  # eq. 35
            motion.append(np.asarray(d["cmd_pos"]))
            contact = self.contact_mask(np.asarray(d["tcp_pos"]), np.asarray(d["wrench"])[:, :3])
            if contact.any():
                dist = np.linalg.norm(np.asarray(d["tcp_pos"])[contact] - self.goal, axis=1)
                dp.append(dist / dist[0])  # eq. 36
                act.append(np.asarray(d["activation"])[contact])
        if not dp:
            raise InvalidArgumentError("no demonstration reached contact: nothing to learn "
                                       "for the activation stage")
        self.motion.fit(np.concatenate(s), np.vstack(motion))
        self.activation.fit(np.concatenate(dp), np.concatenate(act))
        return self

    def reset(self) -> None:
        """Start a new execution: free motion, no contact yet."""
        self.in_contact, self._contact_dist = False, 1.0

    def command(self, t: float, pos: np.ndarray, force: np.ndarray) -> Command:
        """The Command at time ``t`` (s) given the TCP position (3,) and external force (3,)."""
        s = min(max(t / self.duration, 0.0), 1.0)
        target = self.motion.predict(np.array([[s]]))[0][0]
        dist = float(np.linalg.norm(np.asarray(pos) - self.goal))
        if not self.in_contact and (np.linalg.norm(force) >= self.force_threshold
                                    or dist <= self.distance_threshold):
            self.in_contact, self._contact_dist = True, max(dist, 1e-3)
        if self.in_contact:  # α = 0, β = 1: the learned variable stiffness
            a = float(self.activation.predict(np.array([[min(dist / self._contact_dist,
                                                                 1.0)]]))[0][0, 0])
            k = self.k_min + np.clip(a, 0.0, 1.0) * (self.k_max - self.k_min)
        else:  # α = 1: constant
            k = self.k_constant
        r = self.k_rot
        return Command(position=target, orientation=TOOL_DOWN,
                       stiffness=np.array([k, k, k, r, r, r]))
