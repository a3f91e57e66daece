"""Parameterised-action (PAMDP) environment over a task and a library of primitives.

The agent picks a primitive and its continuous parameters; the primitive runs to its
end and the environment returns MAPLE's reward: the sum of the task's shaped reward over
the primitive's atomic steps (progress in [0, 1] plus 1 on success, per step) minus
``aff_penalty`` · (1 − affordance). As in MAPLE, an episode does not end on success (the
reward keeps paying for staying successful) and lasts a budget of *atomic steps*, not of
primitive calls. :class:`gymnasium.wrappers.TimeLimit` counts calls, and a call takes
from 1 to 70 atomic steps, so it cannot express that budget: the environment truncates
itself, cutting the running primitive short at the step that spends the budget, and the
primitive ids are registered without ``max_episode_steps``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError
from vistiff.tasks.base import Task

#: Episode budget in atomic steps unless the caller gives one (MAPLE's; the per-task
#: budgets, e.g. wipe's 300, are in :mod:`vistiff.rl.spec`).
DEFAULT_BUDGET_ATOMIC_STEPS = 150
#: Old name of :data:`DEFAULT_BUDGET_ATOMIC_STEPS`.
DEFAULT_BUDGET = DEFAULT_BUDGET_ATOMIC_STEPS
#: Force by which the measured TCP force is divided in the observation, N.
FORCE_SCALE_N = 50.0
#: Old name of :data:`FORCE_SCALE_N`.
FORCE_SCALE = FORCE_SCALE_N
#: Weight of the affordance penalty −w · (1 − affordance), reward units per call (MAPLE
#: and the HRL paper: 15).
AFFORDANCE_PENALTY = 15.0
#: Reward per atomic step of a held success (progress 1 plus success 1): what an episode
#: that ends on success is paid for each step of the budget it leaves.
HELD_SUCCESS_REWARD = 2.0


class PrimitiveLibrary(Protocol):
    """What :class:`PrimitiveEnv` needs from a primitive library (see vistiff.rl.primitives)."""

    names: tuple[str, ...]
    param_dims: dict[str, int]
    physics_steps: int  # per atomic step

    def reset(self) -> None: ...

    def execute(self, name: str, params: np.ndarray, on_step: Any = None) -> Any: ...


@dataclass(frozen=True)
class AtomicStep:
    """What an observer learns after each atomic step (the task's state is readable too).

    Attributes
    ----------
    primitive : str
        The primitive running.
    call : int
        Index of its call in the episode (0, 1, …; the row of ``episode_log`` it will get).
    reward : float
        The step's share of the call's reward: clipped progress plus 1 if successful
        (the call's affordance penalty comes with ``on_call``).
    success : bool
        The task's success test after the step.
    """

    primitive: str
    call: int
    reward: float
    success: bool


class EpisodeObserver(Protocol):
    """Watches a :class:`PrimitiveEnv`, e.g. to record its episodes (``vistiff eval --record``)."""

    def on_reset(self, env: PrimitiveEnv) -> None: ...

    def on_atomic_step(self, env: PrimitiveEnv, step: AtomicStep) -> None: ...

    def on_call(self, env: PrimitiveEnv, info: dict[str, Any]) -> None: ...


class PrimitiveEnv(gym.Env):
    """A task as a PAMDP: ``Tuple(Discrete(n_primitives), Box(−1, 1, (max_params,)))``.

    Primitive ``i`` reads the first ``param_dims[names[i]]`` entries of the Box.
    Observation (flat, float64): TCP position (3, m), gripper opening (1, m), TCP force
    (3, /50 N), the task's ``object_state()``, and the share of the budget used (1).

    Parameters
    ----------
    task : Task
        The task, already built (see ``vistiff.rl.primitives.make_task``).
    library : PrimitiveLibrary
        Primitives acting on ``task``.
    budget : int, optional
        Atomic steps per episode (default 150; :func:`vistiff.rl.pamdp.make_env` passes
        the task's budget from :mod:`vistiff.rl.spec`, e.g. wipe 300).
    aff_penalty : float
        Weight of the affordance penalty (MAPLE and the HRL paper: 15).
    seed : int, optional
        Seed of the first reset.
    potential_shaping : float, optional
        Pay progress as ``potential_shaping`` · (progress after the call − progress before
        it), potential-based shaping (Ng, Harada & Russell 1999), instead of MAPLE's sum of
        progress over the call's atomic steps (None, the default). The sum pays a hand
        parked near the object on every step; the difference pays only for getting closer.
        Success is then paid through the potential alone (progress is 1 on success), with
        no per-step success reward, so holding a success earns nothing more.
    terminate_on_success : bool
        End the episode (``terminated``) at the first call after which the task's success
        holds, paying what holding it to the end of the budget would earn
        (``reward_hold_bonus``): :data:`HELD_SUCCESS_REWARD` per atomic step left with the
        summed progress, nothing with potential shaping. Off by default, as in MAPLE.
    success_bonus : float
        Paid once, by the call that ends the episode on success (``reward_success_bonus``;
        needs ``terminate_on_success``). Potential shaping pays a call that stops 1 cm
        short of the target's tolerance almost as much as one that succeeds; this pays
        the success itself. 0 by default.

    Notes
    -----
    ``info`` after a step holds the call's ``primitive``, ``params``, ``stiffness``
    (mean over the call, N/m, or None), ``stiffness_trace`` (per atomic step,
    (n, 3) N/m; empty for open/close), ``primitive_success``, ``affordance``,
    ``atomic_steps`` (this call), ``episode_steps`` and ``success`` (the task, now),
    ``ever_success`` (at any atomic step of the episode so far) and the reward terms, as in
    Gymnasium's MuJoCo environments: ``reward_progress`` (the clipped progress summed over
    the call's atomic steps), ``reward_success`` (its atomic steps in success) and
    ``reward_affordance_penalty`` (−aff_penalty · (1 − affordance)) and
    ``reward_hold_bonus`` and ``reward_success_bonus`` (0 unless the call ends the
    episode on success); the reward is their sum. ``episode_log`` keeps
    these dicts for the running episode. ``observers`` (:class:`EpisodeObserver`) hear of
    every reset, atomic step and call.
    """

    metadata = {"render_modes": []}

    def __init__(self, task: Task, library: PrimitiveLibrary, budget: int | None = None,
                 aff_penalty: float = AFFORDANCE_PENALTY, seed: int | None = None,
                 potential_shaping: float | None = None,
                 terminate_on_success: bool = False, success_bonus: float = 0.0) -> None:
        self.task, self.library = task, library
        self.potential_shaping = (None if potential_shaping is None else finite_scalar(
            "potential_shaping", potential_shaping, 0.0, low_open=True))
        if not isinstance(terminate_on_success, bool):
            raise InvalidArgumentError(f"terminate_on_success must be a bool, got "
                                       f"{terminate_on_success!r}")
        self.terminate_on_success = terminate_on_success
        self.success_bonus = finite_scalar("success_bonus", success_bonus, 0.0)
        if self.success_bonus > 0 and not terminate_on_success:
            raise InvalidArgumentError(f"success_bonus={success_bonus!r} is paid by the call "
                                       "that ends the episode on success: it needs "
                                       "terminate_on_success=True")
        self.budget = positive_int("budget", DEFAULT_BUDGET_ATOMIC_STEPS if budget is None
                                   else budget)
        self.aff_penalty = finite_scalar("aff_penalty", aff_penalty, 0.0)
        self.names = tuple(library.names)
        self.param_dims = [int(library.param_dims[n]) for n in self.names]
        self.max_params = max(1, max(self.param_dims))
        self.action_space = spaces.Tuple((
            spaces.Discrete(len(self.names)),
            spaces.Box(-1.0, 1.0, shape=(self.max_params,), dtype=np.float32)))
        n_obs = 3 + 1 + 3 + task.object_state().shape[0] + 1
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float64)
        self._seed_next = seed
        self.steps = 0
        self.ever_success = self.terminated = False
        self.episode_log: list[dict[str, Any]] = []
        self.observers: list[EpisodeObserver] = []

    def _observe(self) -> np.ndarray:
        t = self.task
        return np.concatenate((t.robot.tcp_pose()[0], [t.robot.gripper_width()],
                               t.robot.wrench()[:3] / FORCE_SCALE_N,
                               np.asarray(t.object_state(), dtype=np.float64),
                               [self.steps / self.budget]))

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if options:
            raise InvalidArgumentError(f"reset takes no options, got {options!r}")
        super().reset(seed=seed)
        if seed is None and self._seed_next is not None:
            seed = self._seed_next
        self._seed_next = None
        self.task.reset(seed=seed)
        self.library.reset()
        self.steps = 0
        self.ever_success = self.terminated = False
        self.episode_log = []
        for o in self.observers:
            o.on_reset(self)
        return self._observe(), {"success": False, "ever_success": False}

    def split_action(self, action: tuple[int, np.ndarray]) -> tuple[str, np.ndarray]:
        """The primitive name and its own parameters of a Tuple action."""
        try:
            index, params = action
        except (TypeError, ValueError):
            raise InvalidArgumentError(
                f"action must be a (primitive index, params) pair, got {action!r}") from None
        index = positive_int("primitive index", index, zero=True)
        if index >= len(self.names):
            raise InvalidArgumentError(
                f"primitive index must be an int in [0, {len(self.names)}), got {index}")
        params = np.asarray(params, dtype=np.float64)
        if params.shape != (self.max_params,) or not np.all(np.isfinite(params)):
            raise InvalidArgumentError(
                f"params must be a finite array of shape ({self.max_params},), got {params!r}")
        return self.names[index], params[:self.param_dims[index]]

    def step(self, action: tuple[int, np.ndarray]
             ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        name, params = self.split_action(action)
        if self.steps >= self.budget or self.terminated:
            raise InvalidArgumentError("the episode is over (budget spent or success "
                                       "reached); call reset()")
        task = self.task
        progress, successes = 0.0, 0.0
        shaped = self.potential_shaping is not None
        before = float(np.clip(task.progress(), 0.0, 1.0)) if shaped else 0.0

        def on_step() -> bool:
            nonlocal progress, successes
            success = task.success()
            self.ever_success |= success
            gain = float(np.clip(task.progress(), 0.0, 1.0))
            progress += gain
            successes += float(success)
            self.steps += 1
            if self.observers:
                step = AtomicStep(name, len(self.episode_log), gain + float(success),
                                  bool(success))
                for o in self.observers:
                    o.on_atomic_step(self, step)
            return self.steps >= self.budget

        result = self.library.execute(name, params, on_step)
        held = HELD_SUCCESS_REWARD
        if shaped:
            after = float(np.clip(task.progress(), 0.0, 1.0))
            progress, successes, held = self.potential_shaping * (after - before), 0.0, 0.0
        success = bool(task.success())
        terminated = self.terminated = self.terminate_on_success and success
        terms = {"reward_progress": progress, "reward_success": successes,
                 "reward_affordance_penalty": -self.aff_penalty * (1.0 - result.affordance),
                 "reward_hold_bonus": held * (self.budget - self.steps) if terminated
                 else 0.0,
                 "reward_success_bonus": self.success_bonus if terminated else 0.0}
        reward = sum(terms.values())
        truncated = self.steps >= self.budget and not terminated
        k = result.stiffness
        info = {
            "primitive": name, "params": params.copy(),
            "stiffness": None if k.shape[0] == 0 else k.mean(axis=0),
            "stiffness_trace": k.copy(),
            "primitive_success": result.success, "affordance": result.affordance,
            "atomic_steps": result.atomic_steps, "episode_steps": self.steps,
            "success": success, "ever_success": self.ever_success, **terms,
        }
        self.episode_log.append(info)
        for o in self.observers:
            o.on_call(self, info)
        return self._observe(), reward, terminated, truncated, info
