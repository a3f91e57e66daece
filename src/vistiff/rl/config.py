"""The typed configuration of a training run: one place for every setting and default.

:class:`TrainConfig` holds what a run does; its sections are typed too: :class:`SACConfig`
(the learner's hyperparameters, MAPLE's defaults), :class:`EnvOptions` (the primitive
environment, :func:`vistiff.rl.pamdp.make_env`) and :class:`TaskOptions` (the task,
:func:`vistiff.make`). Recipe files (:mod:`vistiff.rl.recipes`) and the ``vistiff train``
command set these fields by name, so a field's name is its key everywhere: in
``config.json``, in a recipe and after ``--set``. Nothing here needs PyTorch.
"""

from __future__ import annotations

import difflib
import tomllib
import types
import typing
from dataclasses import MISSING, asdict, dataclass, field, fields
from typing import Any, Union

from vistiff._checks import finite_scalar, known_keys, positive_int
from vistiff.envs.primitive_env import AFFORDANCE_PENALTY
from vistiff.errors import InvalidArgumentError
from vistiff.rl.plants import PlantRanges
from vistiff.rl.spec import TASKS
from vistiff.tasks.registry import task_class

__all__ = ["ENV_OPTIONS", "METHODS", "SAC_PRESETS", "EnvOptions", "SACConfig", "TaskOptions",
           "TrainConfig", "apply_settings", "resolve_adaptive", "setting_keys"]

#: "impedance": stiffness in the action and coupled affordance (HRL paper);
#: "maple": static stiffness, position affordance only (MAPLE).
METHODS = ("impedance", "maple")


def resolve_adaptive(method: str, adaptive: bool | None) -> bool:
    """Default adaptive stiffness: on for impedance primitives, off (and not allowed) for MAPLE."""
    if method not in METHODS:
        raise InvalidArgumentError(f"method must be one of {list(METHODS)}, got {method!r}")
    if adaptive is None:
        return method == "impedance"
    if adaptive and method == "maple":
        raise InvalidArgumentError("adaptive stiffness needs method='impedance': MAPLE keeps "
                                   "its stiffness fixed")
    return bool(adaptive)


def check_types(cls: type, data: dict, what: str) -> dict:
    """``data`` with ints given for float fields made floats, if every key is a field of
    dataclass ``cls`` and every value has the field's declared type (a bool is never a
    number); else an error naming the key, its value and what is allowed."""
    hints = typing.get_type_hints(cls)
    known_keys(what, data, {f.name for f in fields(cls)})
    out = dict(data)
    for key, value in data.items():
        allowed = _allowed(hints[key])
        if dataclass_in(allowed) and isinstance(value, dict):
            continue
        if not any(_is(value, t) for t in allowed):
            names = " or ".join("None" if t is type(None) else t.__name__ for t in allowed)
            raise InvalidArgumentError(f"{what} option {key!r} must be {names}, got "
                                       f"{type(value).__name__} {value!r}")
        if float in allowed and int not in allowed and _is(value, int):
            out[key] = float(value)
    return out


def _allowed(hint: Any) -> tuple[type, ...]:
    if typing.get_origin(hint) in (Union, types.UnionType):
        return tuple(t for arg in typing.get_args(hint) for t in _allowed(arg))
    return (typing.get_origin(hint) or hint,)


def dataclass_in(types_: tuple[type, ...]) -> bool:
    """Whether one of ``types_`` is a dataclass (a section given as a dict)."""
    return any(hasattr(t, "__dataclass_fields__") for t in types_)


def _is(value: Any, t: type) -> bool:
    if t is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if t is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, t)


@dataclass
class SACConfig:
    """Hyperparameters of :class:`~vistiff.rl.sac.HybridSAC`; the defaults are MAPLE's.

    Attributes
    ----------
    hidden : int
        Width of the two hidden layers of every network.
    batch_size : int
    lr : float
        Adam learning rate of every network and both temperatures.
    gamma : float
        Discount per primitive call.
    tau : float
        Polyak rate of the target networks.
    reward_scale : float
        Multiplies rewards in the critic target.
    discrete_entropy_factor : float
        Discrete target entropy = factor · log K.
    entropy_warmup : int
        Updates during which the parameter target entropy is 0 instead of −P.
    independent_heads : bool
        Train each parameter head on its own critic with equal weight (and its
        temperature on the heads' mean entropy), instead of weighting head k by
        π(k|s) as MAPLE does. With MAPLE's weighting, the head of a primitive the task
        policy avoids gets gradients scaled down by its small π(k|s).
    max_alpha : float, optional
        Upper bound of both temperatures (None: unbounded, as in MAPLE). A task policy that
        the critic pushes below its target entropy raises α, whose entropy bonus inflates
        every soft value and with it the critic's noise, which pushes the policy further
        from the target: bounded, the loop cannot run away.
    normalize_obs : bool
        Standardise every observation entry by the mean and standard deviation of the
        replay buffer before the first update (the random phase's data; see
        :meth:`~vistiff.rl.sac.HybridSAC.fit_obs_normalization`), frozen from then on and
        stored with the actor. Positions in metres vary by centimetres, so unscaled they
        reach the networks as differences of ~0.01. Off in MAPLE.
    critic_layer_norm : bool
        Layer normalisation after each hidden layer of the critics (RLPD, Ball et al.
        2023): it bounds how far a critic can extrapolate to actions the data lacks (the
        critic targets of lift grew to 2557 without it, docs/journal/hrl-passes.md). Off
        in MAPLE.
    bc_weight : float
        Weight of a behaviour-cloning term on the demonstrations in the policy loss
        (Nair et al. 2018, with their Q-filter unless ``bc_filter`` is off): on each
        demonstration transition of the batch (``batch["kept"]``) whose action the critic
        rates above the policy's, the cross-entropy of the demonstrated primitive plus
        the squared distance of its head's mean parameters (tanh of the mean) to the
        demonstrated ones, summed over them, divided by the batch size and scaled by the
        batch's mean |Q| (as TD3+BC does, so that the weight does not depend on the
        reward's scale). 0 (the default, MAPLE's) learns from the critic alone.
    bc_filter : bool
        Keep the Q-filter of ``bc_weight`` (the default). Off, every demonstration
        transition of the batch is cloned, as TD3+BC does: a critic that overrates the
        policy's own actions shuts the filter (on push, 24 % of the demonstrations
        passed while the critic valued the policy at 261 and its episodes returned 11).
    actor_ema : float, optional
        Rate r in (0, 1] of an exponential moving average of the actor's weights, updated
        after every policy step (θ̄ ← (1 − r)·θ̄ + r·θ, over about 1/r updates): the
        deterministic policy (evaluation, ``best_policy.npz``, ``policy.npz``) acts with
        the average, exploration with the current actor. On push, two deterministic
        policies 91 updates apart scored 96 and 86 %. None (the default, MAPLE's): the
        current actor acts in both.
    """

    hidden: int = 256
    batch_size: int = 1024
    lr: float = 3e-5
    gamma: float = 0.99
    tau: float = 1e-3
    reward_scale: float = 5.0
    discrete_entropy_factor: float = 0.5
    entropy_warmup: int = 0
    independent_heads: bool = False
    max_alpha: float | None = None
    normalize_obs: bool = False
    critic_layer_norm: bool = False
    bc_weight: float = 0.0
    bc_filter: bool = True
    actor_ema: float | None = None

    def __post_init__(self) -> None:
        self.hidden = positive_int("hidden", self.hidden)
        self.batch_size = positive_int("batch_size", self.batch_size)
        self.entropy_warmup = positive_int("entropy_warmup", self.entropy_warmup, zero=True)
        for name in ("independent_heads", "normalize_obs", "critic_layer_norm", "bc_filter"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidArgumentError(f"{name} must be a bool, got "
                                           f"{getattr(self, name)!r}")
        for name in ("lr", "gamma", "tau"):
            setattr(self, name, finite_scalar(name, getattr(self, name), 0.0, 1.0, True))
        self.reward_scale = finite_scalar("reward_scale", self.reward_scale, 0.0, low_open=True)
        self.discrete_entropy_factor = finite_scalar(
            "discrete_entropy_factor", self.discrete_entropy_factor, 0.0, 1.0)
        self.bc_weight = finite_scalar("bc_weight", self.bc_weight, 0.0)
        if not self.bc_filter and self.bc_weight == 0:
            raise InvalidArgumentError("bc_filter=False only acts on behaviour cloning, which "
                                       "is off: set bc_weight > 0 or keep the filter")
        if self.max_alpha is not None:
            self.max_alpha = finite_scalar("max_alpha", self.max_alpha, 0.0, low_open=True)
        if self.actor_ema is not None:
            self.actor_ema = finite_scalar("actor_ema", self.actor_ema, 0.0, 1.0, True)

    @classmethod
    def from_dict(cls, d: dict) -> SACConfig:
        """Build from a dict, rejecting unknown keys."""
        return cls(**known_keys("SAC", d, {f.name for f in fields(cls)}))


#: Hyperparameter presets (:class:`SACConfig` fields over MAPLE's defaults), with the time
#: of one update on one core of the 2-core machine: "maple" (MAPLE's own: batch 1024, lr
#: 3e-5; 143 ms), "cpu" (batch 256: 38 ms), "small" (cpu with hidden 128: 17.5 ms),
#: "vistiff" (small at lr 1e-4, with standardised observations, independent heads and
#: temperatures bounded at 1: the settings of the oracle-bootstrapped recipes) and
#: "quick" (tiny networks for pipeline checks).
SAC_PRESETS: dict[str, dict[str, float | int]] = {
    "maple": {},
    "cpu": {"batch_size": 256, "hidden": 256, "lr": 3e-4, "tau": 5e-3},
    "small": {"batch_size": 256, "hidden": 128, "lr": 3e-4, "tau": 5e-3},
    "vistiff": {"batch_size": 256, "hidden": 128, "lr": 1e-4, "tau": 5e-3,
                "normalize_obs": True, "independent_heads": True, "max_alpha": 1.0},
    "quick": {"batch_size": 16, "hidden": 32, "lr": 3e-3, "tau": 5e-3},
}


@dataclass
class EnvOptions:
    """Options of the primitive environment (:func:`vistiff.rl.pamdp.make_env`).

    Attributes
    ----------
    budget : int, optional
        Atomic steps per episode (None: the task's ``episode_budget``,
        :mod:`vistiff.rl.spec`).
    aff_penalty : float
        Affordance penalty weight per call.
    static_stiffness : float, optional
        N/m, MAPLE's fixed stiffness (method "maple" only; None: the top of the task's
        range).
    coupled_affordance : bool
        The impedance method's stiffness affordance coupled to the position one; False is
        the ablation that scores position only (method "impedance" only).
    potential_shaping : float, optional
        Pay progress by its change over a call, times this weight (None: MAPLE's
        per-step sum).
    terminate_on_success : bool
        End an episode once the task succeeds, paying what holding the success to the
        end would earn; MAPLE runs the whole budget.
    success_bonus : float
        Reward paid once, on the call that ends an episode on success (needs
        ``terminate_on_success``).
    """

    budget: int | None = None
    aff_penalty: float = AFFORDANCE_PENALTY
    static_stiffness: float | None = None
    coupled_affordance: bool = True
    potential_shaping: float | None = None
    terminate_on_success: bool = False
    success_bonus: float = 0.0

    def __post_init__(self) -> None:
        for key, value in check_types(EnvOptions, asdict(self), "environment").items():
            setattr(self, key, value)
        # The bounds PrimitiveEnv applies, here too so that --dry-run refuses the same.
        if self.budget is not None:
            positive_int("env_options.budget", self.budget)
        finite_scalar("env_options.aff_penalty", self.aff_penalty, 0.0)
        finite_scalar("env_options.success_bonus", self.success_bonus, 0.0)
        for name in ("potential_shaping", "static_stiffness"):
            if getattr(self, name) is not None:
                finite_scalar(f"env_options.{name}", getattr(self, name), 0.0, low_open=True)

    @classmethod
    def from_dict(cls, d: dict) -> EnvOptions:
        """Build from a dict (e.g. ``config.json``'s, which may list only some keys)."""
        return cls(**check_types(cls, d, "environment"))


#: :func:`vistiff.rl.pamdp.make_env` options a run may set (``env_options``).
ENV_OPTIONS = tuple(f.name for f in fields(EnvOptions))


@dataclass
class TaskOptions:
    """Options of the task (:func:`vistiff.make`); None keeps the task's own default.

    Attributes
    ----------
    timestep : float, optional
        Physics step, s.
    tool : str, optional
        The end effector (e.g. "gripper").
    controller : dict, optional
        Options of the Cartesian impedance controller
        (:class:`~vistiff.control.CartesianImpedance`); ``damping`` defaults to
        "inertia" for primitives (:func:`vistiff.rl.spec.make_task`).
    options : dict, optional
        The task's own constructor options (e.g. door's ``friction``, wipe's
        ``strict``), checked by :func:`vistiff.make` when the task is built.
    """

    timestep: float | None = None
    tool: str | None = None
    controller: dict | None = None
    options: dict | None = None

    def __post_init__(self) -> None:
        for key, value in check_types(TaskOptions, asdict(self), "task").items():
            setattr(self, key, value)

    @classmethod
    def from_dict(cls, d: dict) -> TaskOptions:
        """Build from a dict, rejecting wrong types; keys that are no field are the task's
        own options (as a ``config.json`` of before the typed sections holds them)."""
        known = {f.name for f in fields(cls)}
        given = {k: v for k, v in d.items() if k in known}
        own = {k: v for k, v in d.items() if k not in known}
        if own:
            given["options"] = {**(given.get("options") or {}), **own}
        return cls(**check_types(cls, given, "task"))

    def to_kwargs(self) -> dict:
        """The options that are set, as keyword arguments of :func:`vistiff.make`."""
        common = {k: v for k, v in asdict(self).items() if v is not None and k != "options"}
        return {**common, **(self.options or {})}


def _section(cls: Any, value: Any, name: str) -> Any:
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise InvalidArgumentError(f"{name} must be a {cls.__name__} or a dict, got "
                                   f"{type(value).__name__}")
    return cls.from_dict(value)


@dataclass
class TrainConfig:
    """What a training run does; stored as ``config.json`` in the run folder.

    Attributes
    ----------
    task : str
        "lift", "door", "push" or "wipe".
    method : {"impedance", "maple"}
    adaptive : bool, optional
        Adaptive stiffness (default: on for impedance).
    steps : int
        Atomic steps to train for (the run stops at the first episode end past it).
    seed : int
    random_steps : int
        Atomic steps of uniformly random actions before the policy acts.
    updates_per_call : int
        Gradient steps per primitive call once the buffer holds a batch.
    n_step : int
        Calls per critic target (:mod:`vistiff.rl.nstep`): each stored transition's
        reward sums the next ``n_step`` calls' rewards, discounted, and its target
        bootstraps from the state after them. 1 (the default, MAPLE's) is one-step SAC.
    eval_every, eval_episodes : int
        Evaluate (deterministic policy, seeds from 10000) every so many atomic steps.
    checkpoint_every : int
        Atomic steps between checkpoints (written at the next episode end).
    buffer_size : int
    threads : int
        torch CPU threads (results are bit-identical only for the same count).
    demo_episodes : int
        Episodes of the primitive oracle (:mod:`vistiff.rl.oracle`) played first, from
        seeds ``DEMO_SEED + i``, each at a stiffness drawn uniformly in the task's range
        (impedance method; ``demo_stiffness`` fixes it). They go through the same
        learning as every episode (buffer, updates, ``train.csv`` rows with ``demo`` = 1)
        and count towards ``steps``. 0 (the default, MAPLE's) learns from its own
        experience only. Their transitions stay in the replay buffer for the whole run.
    demo_fraction : float
        Share of every batch drawn from the demonstrations' transitions once the first
        demonstration has ended (the rest uniformly from the whole buffer), in [0, 1);
        needs ``demo_episodes`` > 0. RLPD (Ball et al. 2023) draws half of each batch
        from its offline data; 0 (the default) samples the buffer uniformly.
    demo_noise : float
        Standard deviation of the noise on the demonstrations' motion parameters ([−1, 1]
        units; :class:`~vistiff.rl.oracle.PrimitiveOracle` ``noise``): the oracle
        corrects its own perturbed calls, so the demonstrations also show recoveries.
        Needs ``demo_episodes`` > 0; 0 (the default) plays the oracle exactly.
    demo_stiffness : float, optional
        N/m, in the task's stiffness range: every demonstration plays the oracle at this
        stiffness instead of a uniform draw (impedance method only; MAPLE's play its
        ``static_stiffness``). None (the default) draws.
    bc_stiffness : bool
        Behaviour cloning (``sac.bc_weight``) copies the demonstrations' stiffness
        parameters too (the default). Off, it copies their primitives and motion
        parameters only and leaves stiffness to the critic: the oracle's stiffness is a
        random draw per episode, not a choice to imitate. Needs ``bc_weight`` > 0.
    oracle_labels : float
        Share of every batch's size of oracle labels cloned in each update, in [0, 1)
        (:mod:`vistiff.rl.labels`, DAgger): the primitive oracle labels every training
        call of the learner from the scene before the call (at ``demo_stiffness``, or
        the top of the task's range), and ``bc_weight`` clones round(share · batch)
        labels drawn uniformly beside the demonstrations, without the Q-filter. Needs
        ``bc_weight`` > 0. 0 (the default) asks the oracle nothing after the
        demonstrations.
    workers : int
        Worker processes collecting experience (:mod:`vistiff.rl.workers`); 0 collects
        in the learner's own process, the only mode in which a resumed run ends
        bit-identical to an uninterrupted one.
    max_wall_s : float, optional
        Also stop at the first episode end past this much wall-clock time (s), counted
        over resumes; the stopping point then depends on the machine.
    sac : SACConfig
        The learner's hyperparameters (a dict of its fields is accepted).
    task_options : TaskOptions
        Passed to :func:`vistiff.make` (a dict is accepted).
    env_options : EnvOptions
        Passed to :func:`vistiff.rl.pamdp.make_env` (a dict is accepted).
    plant : PlantRanges
        Training episodes run on plants drawn from these ranges
        (:mod:`vistiff.rl.plants`; a dict is accepted); evaluation always runs on the
        model. The defaults draw nothing.
    """

    task: str
    method: str = "impedance"
    adaptive: bool | None = None
    steps: int = 100_000
    seed: int = 0
    random_steps: int = 3_000
    updates_per_call: int = 1
    n_step: int = 1
    eval_every: int = 10_000
    eval_episodes: int = 10
    checkpoint_every: int = 10_000
    buffer_size: int = 1_000_000
    threads: int = 1
    demo_episodes: int = 0
    demo_fraction: float = 0.0
    demo_noise: float = 0.0
    demo_stiffness: float | None = None
    bc_stiffness: bool = True
    oracle_labels: float = 0.0
    workers: int = 0
    max_wall_s: float | None = None
    sac: SACConfig = field(default_factory=SACConfig)
    task_options: TaskOptions = field(default_factory=TaskOptions)
    env_options: EnvOptions = field(default_factory=EnvOptions)
    plant: PlantRanges = field(default_factory=PlantRanges)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise InvalidArgumentError(f"task must be one of {list(TASKS)}, got {self.task!r}")
        self.sac = _section(SACConfig, self.sac, "sac")
        self.task_options = _section(TaskOptions, self.task_options, "task_options")
        self.env_options = _section(EnvOptions, self.env_options, "env_options")
        self.plant = _section(PlantRanges, self.plant, "plant")
        self.adaptive = resolve_adaptive(self.method, self.adaptive)
        self.steps = positive_int("steps", self.steps)
        self.seed = positive_int("seed", self.seed, zero=True)
        self.random_steps = positive_int("random_steps", self.random_steps, zero=True)
        self.updates_per_call = positive_int("updates_per_call", self.updates_per_call,
                                              zero=True)
        self.n_step = positive_int("n_step", self.n_step)
        self.eval_every = positive_int("eval_every", self.eval_every)
        self.eval_episodes = positive_int("eval_episodes", self.eval_episodes)
        self.checkpoint_every = positive_int("checkpoint_every", self.checkpoint_every)
        self.buffer_size = positive_int("buffer_size", self.buffer_size)
        self.threads = positive_int("threads", self.threads)
        self.workers = positive_int("workers", self.workers, zero=True)
        if self.max_wall_s is not None:
            self.max_wall_s = finite_scalar("max_wall_s", self.max_wall_s, 0.0, low_open=True)
        self._check_demonstrations()
        self._check_method_options()

    def _check_method_options(self) -> None:
        """Environment options that one method only uses are refused for the other."""
        stiffness = self.env_options.static_stiffness
        if stiffness is not None:
            if self.method != "maple":
                raise InvalidArgumentError(
                    f"env_options.static_stiffness={stiffness!r} needs method='maple', got "
                    f"method={self.method!r} (impedance picks its own)")
            lo, hi = task_class(self.task).stiffness_range  # checked before any file
            finite_scalar("env_options.static_stiffness", stiffness, lo, hi)
        if not self.env_options.coupled_affordance and self.method != "impedance":
            raise InvalidArgumentError("env_options.coupled_affordance=False needs "
                                       "method='impedance': MAPLE's affordance scores "
                                       "position only anyway")

    def _check_demo_stiffness(self) -> None:
        if self.demo_stiffness is None:
            return
        if self.method != "impedance" or self.demo_episodes == 0:
            raise InvalidArgumentError(
                f"demo_stiffness={self.demo_stiffness!r} needs method 'impedance' and "
                f"demo_episodes > 0, got method {self.method!r} and demo_episodes "
                f"{self.demo_episodes}: MAPLE's demonstrations play its static_stiffness")
        lo, hi = task_class(self.task).stiffness_range
        self.demo_stiffness = finite_scalar("demo_stiffness", self.demo_stiffness, lo, hi)

    def _check_demonstrations(self) -> None:
        """Demonstration settings: counts and fractions in range, and none of them
        set while there are no demonstrations to apply them to."""
        self.demo_episodes = positive_int("demo_episodes", self.demo_episodes, zero=True)
        self.demo_fraction = finite_scalar("demo_fraction", self.demo_fraction, 0.0, 1.0)
        self.demo_noise = finite_scalar("demo_noise", self.demo_noise, 0.0)
        if self.demo_fraction == 1.0:
            raise InvalidArgumentError("demo_fraction must be below 1, got 1.0: the run "
                                       "would never learn from its own experience")
        for name in ("demo_fraction", "demo_noise"):
            if getattr(self, name) > 0 and self.demo_episodes == 0:
                raise InvalidArgumentError(f"{name}={getattr(self, name)!r} needs "
                                           "demo_episodes > 0: there are no demonstrations")
        self._check_demo_stiffness()
        bc_weight = self.sac.bc_weight
        if bc_weight > 0 and self.demo_episodes == 0:
            raise InvalidArgumentError(f"sac.bc_weight={bc_weight!r} needs demo_episodes "
                                       "> 0: there is nothing to clone")
        if not isinstance(self.bc_stiffness, bool):
            raise InvalidArgumentError(f"bc_stiffness must be a bool, got {self.bc_stiffness!r}")
        self.oracle_labels = finite_scalar("oracle_labels", self.oracle_labels, 0.0, 1.0)
        if self.oracle_labels == 1.0:
            raise InvalidArgumentError("oracle_labels must be below 1, got 1.0: a share of "
                                       "the batch's size, in [0, 1)")
        if self.oracle_labels > 0 and bc_weight == 0:
            raise InvalidArgumentError(f"oracle_labels={self.oracle_labels!r} needs "
                                       "sac.bc_weight > 0: the labels are cloned")
        if not self.bc_stiffness and bc_weight == 0:
            raise InvalidArgumentError("bc_stiffness=False only acts on behaviour cloning, "
                                       "which is off: set sac.bc_weight > 0")

    def labels_per_batch(self, batch_size: int) -> int:
        """Oracle labels cloned in each update of ``batch_size`` transitions: round(share ·
        batch), at least one while ``oracle_labels`` > 0; 0 without labels."""
        return max(1, round(self.oracle_labels * batch_size)) if self.oracle_labels else 0

    def env_kwargs(self) -> dict:
        """Arguments of :func:`vistiff.rl.pamdp.make_env` for this run's environment."""
        return {"task": self.task, "method": self.method, "adaptive": self.adaptive,
                **asdict(self.env_options), **self.task_options.to_kwargs()}

    def train_env_kwargs(self) -> dict:
        """Arguments of :func:`vistiff.rl.pamdp.make_env` for the training episodes: those
        of :meth:`env_kwargs`, and the plant ranges when they draw anything."""
        if not self.plant.varies:
            return self.env_kwargs()
        return {**self.env_kwargs(), "plant_ranges": asdict(self.plant)}

    def to_dict(self) -> dict:
        """Every field, sections as dicts (what ``config.json`` holds)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Build from a dict (e.g. ``config.json``), rejecting unknown keys and values of
        the wrong type; sections may list only some of their keys."""
        return cls(**check_types(cls, d, "training"))


#: The sections of :class:`TrainConfig`, by field name.
SECTIONS: dict[str, type] = {"sac": SACConfig, "env_options": EnvOptions,
                             "task_options": TaskOptions, "plant": PlantRanges}


def setting_keys() -> dict[str, tuple[str, Any]]:
    """Every key a recipe or ``--set`` may give: ``{"sac.lr": (type, default), ...}``
    (top-level fields by name, section fields as ``section.field``; ``task`` excluded)."""
    hints = typing.get_type_hints(TrainConfig)
    keys: dict[str, tuple[str, Any]] = {}
    for f in fields(TrainConfig):
        if f.name in SECTIONS:
            sub = typing.get_type_hints(SECTIONS[f.name])
            for g in fields(SECTIONS[f.name]):
                keys[f"{f.name}.{g.name}"] = (_type_name(sub[g.name]), g.default)
        elif f.name != "task":
            keys[f.name] = (_type_name(hints[f.name]), f.default if f.default is not MISSING
                            else None)
    return keys


def _type_name(hint: Any) -> str:
    return " | ".join("None" if t is type(None) else t.__name__ for t in _allowed(hint))


def resolve_key(key: str) -> str:
    """The full key of ``key``: itself, or ``section.key`` when ``key`` names a field of
    exactly one section (e.g. ``lr`` → ``sac.lr``)."""
    keys = setting_keys()
    if key in keys:
        return key
    matches = [k for k in keys if k.split(".")[-1] == key]
    if len(matches) == 1:
        return matches[0]
    close = difflib.get_close_matches(key, list(keys), n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise InvalidArgumentError(f"unknown setting {key!r}{hint} (`vistiff recipes --keys` "
                               "lists them all)")


def parse_value(text: str) -> Any:
    """A ``--set`` value as TOML reads it (``3``, ``1e-4``, ``true``, ``"a"``); anything
    TOML cannot read is a string, so ``tool=gripper`` needs no quotes; ``none`` is None."""
    if text.strip().lower() in ("none", "null"):
        return None
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_settings(data: dict, settings: list[str] | tuple[str, ...]) -> dict:
    """``data`` (a configuration as a dict) with each ``key=value`` of ``settings`` set.

    Parameters
    ----------
    data : dict
        Top-level fields and section dicts, e.g. a recipe's ``train`` table.
    settings : list of str
        ``key=value`` strings; keys as in :func:`setting_keys`, or a field name that only
        one section has (``lr`` for ``sac.lr``); values as :func:`parse_value` reads them.

    Returns
    -------
    dict
        A new dict; ``data`` is left unchanged. Types are checked when the configuration
        is built.
    """
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for item in settings:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise InvalidArgumentError(f"a setting must read key=value, got {item!r}")
        full = resolve_key(key.strip())
        section, _, name = full.rpartition(".")
        target = out.setdefault(section, {}) if section else out
        target[name] = parse_value(text.strip())
    return out
