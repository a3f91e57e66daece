"""Build the primitive (PAMDP) environment of a task for one of the two methods, and
register it with Gymnasium as ``vistiff/<Task>Primitives-v0``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from vistiff.envs import primitive_env_id
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import InvalidArgumentError
from vistiff.rl.config import METHODS, EnvOptions, resolve_adaptive
from vistiff.rl.plants import PlantRanges, RandomPlantEnv
from vistiff.rl.primitives import ImpedancePrimitives
from vistiff.rl.spec import TASKS, make_task, spec_for

__all__ = ["METHODS", "TASKS", "make_env", "register_primitive_envs", "resolve_adaptive"]

_DEFAULT = EnvOptions()  # the options' defaults, written once in EnvOptions


def make_env(task: str, method: str = "impedance", adaptive: bool | None = None,
             seed: int | None = None, budget: int | None = _DEFAULT.budget,
             aff_penalty: float = _DEFAULT.aff_penalty,
             static_stiffness: float | None = _DEFAULT.static_stiffness,
             coupled_affordance: bool = _DEFAULT.coupled_affordance,
             potential_shaping: float | None = _DEFAULT.potential_shaping,
             terminate_on_success: bool = _DEFAULT.terminate_on_success,
             success_bonus: float = _DEFAULT.success_bonus,
             plant_ranges: PlantRanges | dict | None = None,
             **task_options: Any) -> PrimitiveEnv:
    """The PAMDP environment of ``task`` (one of :data:`TASKS`) for ``method``.

    The environment options' defaults are :class:`~vistiff.rl.config.EnvOptions`'.

    Parameters
    ----------
    task : str
        "lift", "door", "push" or "wipe".
    method : {"impedance", "maple"}
    adaptive : bool, optional
        Adaptive stiffness during primitives (default: on for "impedance").
    seed : int, optional
        Seed of the first reset.
    budget : int, optional
        Atomic steps per episode (default: the task's ``episode_budget`` in
        :mod:`vistiff.rl.spec`, 150; wipe 300).
    aff_penalty : float
        Affordance penalty weight (15).
    static_stiffness : float, optional
        N/m of the MAPLE mode (default: the top of the task's range).
    coupled_affordance : bool
        The impedance method's stiffness affordance coupled to the position one (default);
        False is the ablation that scores position only.
    potential_shaping : float, optional
        Pay progress by its change over a call, times this weight, instead of MAPLE's
        per-step sum (see :class:`~vistiff.envs.PrimitiveEnv`).
    terminate_on_success : bool
        End episodes on success, paying for the budget left (see
        :class:`~vistiff.envs.PrimitiveEnv`); off by default, as in MAPLE.
    success_bonus : float
        Reward paid once, by the call that ends the episode on success (needs
        ``terminate_on_success``; 0 by default).
    plant_ranges : PlantRanges or dict, optional
        Run every episode on a plant drawn from these ranges
        (:class:`~vistiff.rl.plants.RandomPlantEnv`); None or no range: the plant is the
        model (or ``task_options["plant"]``).
    **task_options
        Passed to :func:`vistiff.make`.
    """
    if plant_ranges is not None:
        if not isinstance(plant_ranges, (PlantRanges, dict)):
            raise InvalidArgumentError(f"plant_ranges must be PlantRanges, a dict of its "
                                       f"fields or None, got {plant_ranges!r}")
        ranges = (plant_ranges if isinstance(plant_ranges, PlantRanges)
                  else PlantRanges.from_dict(plant_ranges))
        if ranges.varies:
            if "plant" in task_options:
                raise InvalidArgumentError("give plant_ranges or a plant, not both")
            options = {"method": method, "adaptive": adaptive, "budget": budget,
                       "aff_penalty": aff_penalty, "static_stiffness": static_stiffness,
                       "coupled_affordance": coupled_affordance,
                       "potential_shaping": potential_shaping,
                       "terminate_on_success": terminate_on_success,
                       "success_bonus": success_bonus, **task_options}
            return RandomPlantEnv(  # type: ignore[return-value]  # it acts as one
                lambda plant: make_env(task, plant=plant, **options), ranges, seed)
    task_spec = spec_for(task)
    adaptive = resolve_adaptive(method, adaptive)
    t = make_task(task, seed=seed, **task_options)
    library = ImpedancePrimitives(t, variable_stiffness=method == "impedance",
                                  adaptive=adaptive, static_stiffness=static_stiffness,
                                  spec=task_spec, coupled_affordance=coupled_affordance)
    return PrimitiveEnv(t, library, budget=task_spec.episode_budget if budget is None
                        else budget, aff_penalty=aff_penalty, seed=seed,
                        potential_shaping=potential_shaping,
                        terminate_on_success=terminate_on_success,
                        success_bonus=success_bonus)


def register_primitive_envs() -> None:
    """Register ``vistiff/<Task>Primitives-v0`` for every task in :data:`TASKS` (idempotent).

    Without ``max_episode_steps``: the budget is in atomic steps and the environment
    truncates itself (see :mod:`vistiff.envs.primitive_env`); TimeLimit would count
    primitive calls.
    """
    for task in TASKS:
        if primitive_env_id(task) not in gym.registry:
            gym.register(id=primitive_env_id(task), entry_point="vistiff.rl.pamdp:make_env",
                         kwargs={"task": task})


register_primitive_envs()
