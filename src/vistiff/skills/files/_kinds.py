"""Skill kinds that need only NumPy: DMPs (periodic, discrete), the periodic skill player and
the dual-stage GMR skill. Each kind has an encoder (skill → :class:`SkillData`) and a
decoder (:class:`SkillData` → a new skill that reproduces the original's outputs exactly).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from vistiff.errors import InvalidArgumentError
from vistiff.frames import TOOL_DOWN
from vistiff.skills.discrete_dmp import DiscreteDMP
from vistiff.skills.dual_stage import DualStageSkill
from vistiff.skills.files._container import SkillData
from vistiff.skills.gmr import GMR
from vistiff.skills.periodic_dmp import PeriodicDMP
from vistiff.skills.player import PeriodicSkillPlayer

#: The channels a :class:`PeriodicSkillPlayer` plays, with their units.
PLAYER_CHANNELS = ("x", "y", "z", "k_x", "k_y", "k_z")
PLAYER_UNITS = ("m", "m", "m", "N/m", "N/m", "N/m")
_TWO_PI = 2 * np.pi


def _f64(a: np.ndarray) -> np.ndarray:
    """A float64 copy of ``a``."""
    return np.array(a, dtype=np.float64)


# ---------------------------------------------------------------- periodic DMP
def encode_periodic(dmp: PeriodicDMP) -> SkillData:
    """A learned :class:`PeriodicDMP`: gains, kernels, weights, RLS state, Ω and start."""
    if dmp.omega is None:
        raise InvalidArgumentError("this PeriodicDMP has learned nothing yet (no Ω, no start): "
                                   "fit or update it before saving")
    y0, b0, phase0 = dmp.learned_start
    if not 0.0 <= phase0 < _TWO_PI:
        raise InvalidArgumentError(f"the DMP's start phase must be in [0, 2π), got {phase0}")
    params = {"n_dims": dmp.n_dims, "n_kernels": dmp.n_kernels, "alpha": dmp.alpha,
              "beta": dmp.beta, "width": dmp.h, "forgetting": dmp.forgetting,
              "integration_step": dmp.integration_step, "omega": float(dmp.omega),
              "start_phase": phase0}
    arrays = {"weights": _f64(dmp.weights), "P": _f64(dmp.P), "centers": _f64(dmp.centers),
              "start_value": y0, "start_velocity": b0}
    meta = {"omega_rad_per_s": float(dmp.omega), "period_s": float(_TWO_PI / dmp.omega),
            "integration_step_rad": dmp.integration_step}
    return SkillData("periodic-dmp", params, arrays, meta)


def decode_periodic(data: SkillData) -> PeriodicDMP:
    """A new :class:`PeriodicDMP` at its learned start, from :func:`encode_periodic`'s data."""
    n, k = data.param("n_dims", (int,)), data.param("n_kernels", (int,))
    weights, rls = data.array("weights", (k, n)), data.array("P", (k, n))
    centers = data.array("centers", (k,))
    y0, b0 = data.array("start_value", (n,)), data.array("start_velocity", (n,))
    phase0 = float(data.param("start_phase"))
    if not 0.0 <= phase0 < _TWO_PI:
        raise data.fail(f"start_phase must be in [0, 2π), got {phase0}")
    dmp = PeriodicDMP(n, k, data.param("alpha"), data.param("beta"), data.param("width"),
                      data.param("forgetting"), data.param("integration_step"))
    dmp.set_learned_start(y0, b0, phase0)
    dmp.weights, dmp.P, dmp.centers = weights, rls, centers
    omega = data.param("omega")
    if not (np.isfinite(omega) and omega > 0):
        raise data.fail(f"omega must be finite and > 0 rad/s, got {omega!r}")
    dmp.omega = float(omega)
    dmp.reset()
    return dmp


# ---------------------------------------------------------------- periodic skill player
def encode_player(player: PeriodicSkillPlayer) -> SkillData:
    """A :class:`PeriodicSkillPlayer`: its DMP plus orientation, stiffness range, k_rot."""
    if player.stiffness is not None:
        raise InvalidArgumentError("this player overrides the learned stiffness with a Python "
                                   "callable, which a skill file cannot hold: save a player "
                                   "that plays the learned stiffness channels")
    data = encode_periodic(player.dmp)
    lo, hi = (float(v) for v in player.k_range)
    data.kind = "periodic-skill"
    data.params.update(k_range=[lo, hi], k_rot=player.k_rot)
    data.arrays["orientation"] = _f64(player.orientation)
    data.metadata.update(channels=list(PLAYER_CHANNELS), units=list(PLAYER_UNITS),
                         stiffness_channels=[3, 4, 5], stiffness_range=[lo, hi],
                         stiffness_unit="N/m",
                         rotational_stiffness_Nm_per_rad=player.k_rot,
                         orientation_wxyz=player.orientation.tolist())
    return data


def decode_player(data: SkillData) -> PeriodicSkillPlayer:
    """A new :class:`PeriodicSkillPlayer` (its DMP at the learned start)."""
    k_range = data.param("k_range", (list,))
    if len(k_range) != 2 or not all(isinstance(v, int | float) for v in k_range):
        raise data.fail(f"k_range must be [low, high] in N/m, got {k_range!r}")
    orientation = data.array("orientation", (4,))
    return PeriodicSkillPlayer(decode_periodic(data), orientation,
                               (float(k_range[0]), float(k_range[1])), data.param("k_rot"))


# ---------------------------------------------------------------- discrete DMP
def encode_discrete(dmp: DiscreteDMP) -> SkillData:
    """A :class:`DiscreteDMP`: gains, kernels, weights, start, goal and duration τ."""
    params = {"n_dims": dmp.n_dims, "n_kernels": dmp.n_kernels, "alpha_z": dmp.alpha_z,
              "beta_z": dmp.beta_z, "alpha_x": dmp.alpha_x,
              "integration_step": dmp.integration_step, "duration": float(dmp.duration)}
    arrays = {name: _f64(getattr(dmp, name)) for name in
              ("centers", "widths", "weights", "y0", "goal")}
    meta = {"duration_s": float(dmp.duration), "integration_step_s": dmp.integration_step}
    return SkillData("discrete-dmp", params, arrays, meta)


def decode_discrete(data: SkillData) -> DiscreteDMP:
    """A new :class:`DiscreteDMP`, reset to the demonstration's start and goal."""
    n, k = data.param("n_dims", (int,)), data.param("n_kernels", (int,))
    arrays = {"centers": data.array("centers", (k,)), "widths": data.array("widths", (k,)),
              "weights": data.array("weights", (k, n)), "y0": data.array("y0", (n,)),
              "goal": data.array("goal", (n,))}
    duration = data.param("duration")
    if not (np.isfinite(duration) and duration > 0):
        raise data.fail(f"duration must be finite and > 0 s, got {duration!r}")
    dmp = DiscreteDMP(n, k, data.param("alpha_z"), data.param("beta_z"), data.param("alpha_x"),
                      data.param("integration_step"))
    for name, value in arrays.items():
        setattr(dmp, name, value)
    dmp.duration = float(duration)
    dmp.reset()
    return dmp


# ---------------------------------------------------------------- dual-stage GMR skill
_DUAL_SCALARS = ("duration", "k_min", "k_max", "k_constant", "k_rot", "force_threshold",
                 "distance_threshold")
#: Stage → (input dims, output dims) the skill's command() relies on.
_STAGES = {"motion": (1, 3), "activation": (1, 1)}


def _encode_gmr(stage: str, gmr: GMR) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The params and arrays of one fitted stage, named ``<stage>.<field>``."""
    if not hasattr(gmr, "means_"):
        raise InvalidArgumentError(f"the {stage} stage is not fitted: fit the skill first")
    n = gmr.n_components
    params = {f"{stage}.n_components": n if isinstance(n, str) else int(n),
              f"{stage}.candidates": [int(c) for c in gmr.candidates],
              f"{stage}.seed": int(gmr.seed), f"{stage}.reg_covar": float(gmr.reg_covar),
              f"{stage}.d_in": int(gmr.d_in)}
    arrays = {f"{stage}.priors": _f64(gmr.priors_), f"{stage}.means": _f64(gmr.means_),
              f"{stage}.covariances": _f64(gmr.covariances_)}
    return params, arrays


def encode_dual_stage(skill: DualStageSkill) -> SkillData:
    """A fitted :class:`DualStageSkill`: its settings and both stages' GMMs."""
    params: dict[str, Any] = {name: float(getattr(skill, name)) for name in _DUAL_SCALARS}
    arrays = {"goal": _f64(skill.goal)}
    for stage in _STAGES:
        p, a = _encode_gmr(stage, getattr(skill, stage))
        params.update(p)
        arrays.update(a)
    meta = {"stiffness_range": [skill.k_min, skill.k_max], "stiffness_unit": "N/m",
            "free_motion_stiffness_N_per_m": skill.k_constant,
            "rotational_stiffness_Nm_per_rad": skill.k_rot, "orientation_wxyz": TOOL_DOWN.tolist(),
            "goal_m": skill.goal.tolist(), "duration_s": skill.duration,
            "stages": {"motion": "normalised time s → TCP position (m)",
                       "activation": "normalised remaining distance Δp → activation [0, 1]"}}
    return SkillData("dual-stage-gmr", params, arrays, meta)


def _decode_gmr(data: SkillData, stage: str) -> GMR:
    """The GMR of one stage, ready to predict; its input and output sizes are checked."""
    d_in, d_out = _STAGES[stage]
    k = data.shape(f"{stage}.priors", 1)[0]
    priors = data.array(f"{stage}.priors", (k,))
    means = data.array(f"{stage}.means", (k, d_in + d_out))
    cov = data.array(f"{stage}.covariances", (k, d_in + d_out, d_in + d_out))
    if data.param(f"{stage}.d_in", (int,)) != d_in or k < 1 or not np.all(priors > 0):
        raise data.fail(f"the {stage} stage needs d_in = {d_in} and K ≥ 1 positive priors")
    return GMR.from_parameters(
        d_in, priors, means, cov, n_components=data.param(f"{stage}.n_components", (int, str)),
        candidates=data.param(f"{stage}.candidates", (list,)),
        seed=data.param(f"{stage}.seed", (int,)), reg_covar=data.param(f"{stage}.reg_covar"))


def decode_dual_stage(data: SkillData) -> DualStageSkill:
    """A new :class:`DualStageSkill`, reset (free motion, no contact yet)."""
    stages = {stage: _decode_gmr(data, stage) for stage in _STAGES}
    skill = DualStageSkill(data.array("goal", (3,)),
                           *(data.param(name) for name in _DUAL_SCALARS))
    skill.motion, skill.activation = stages["motion"], stages["activation"]
    return skill


#: Saving: the first class the skill is an instance of picks its kind and encoder.
ENCODERS: tuple[tuple[type, Callable[[Any], SkillData]], ...] = (
    (PeriodicSkillPlayer, encode_player),
    (PeriodicDMP, encode_periodic),
    (DiscreteDMP, encode_discrete),
    (DualStageSkill, encode_dual_stage),
)
#: Loading: the header's kind picks the decoder.
DECODERS: dict[str, Callable[[SkillData], Any]] = {
    "periodic-skill": decode_player,
    "periodic-dmp": decode_periodic,
    "discrete-dmp": decode_discrete,
    "dual-stage-gmr": decode_dual_stage,
}
