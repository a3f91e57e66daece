"""Plant randomisation for training: every episode on a plant drawn afresh.

A policy trained on one plant learns that plant's quirks. :class:`PlantRanges` states
how far the simulated Panda may differ from the controller's model (the fields of
:class:`~vistiff.tasks.mismatch.PlantMismatch`, each drawn uniformly), and
:class:`RandomPlantEnv` plays each episode on a new draw: it builds the episode's
environment around a plant sampled at :meth:`~RandomPlantEnv.reset` (a few ms) and
passes everything else through. The controller keeps the nominal model, as on a robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import InvalidArgumentError
from vistiff.tasks.mismatch import PlantMismatch

__all__ = ["PlantRanges", "RandomPlantEnv"]

#: Largest link mass factor a range may reach (a plant 10x the model is no Panda).
MAX_MASS_SCALE = 10.0
#: Builds the environment of one episode on the given plant.
EnvFactory = Callable[[PlantMismatch], PrimitiveEnv]


@dataclass
class PlantRanges:
    """How far each training episode's plant may differ from the model (uniform draws).

    All at their defaults, there is nothing to draw: the plant is the model.

    Attributes
    ----------
    mass_scale_low, mass_scale_high : float
        Each of links 1..7 gets its own mass and inertia factor in this range (> 0).
    payload_kg_max : float
        Unmodelled payload at the flange, kg, in [0, max].
    joint_friction_nm_max : float
        Dry friction on every arm joint, Nm, in [0, max].
    latency_steps_max : int
        Command latency, whole physics steps (1 ms), in {0, …, max} (max ≤ 2).
    ft_noise_n_max : float
        F/T noise standard deviation, N, in [0, max].
    ft_bias_n_max : float
        F/T bias of each force axis, N, in [−max, max].
    """

    mass_scale_low: float = 1.0
    mass_scale_high: float = 1.0
    payload_kg_max: float = 0.0
    joint_friction_nm_max: float = 0.0
    latency_steps_max: int = 0
    ft_noise_n_max: float = 0.0
    ft_bias_n_max: float = 0.0

    def __post_init__(self) -> None:
        from vistiff.rl.config import check_types  # config builds on this section

        for key, value in check_types(PlantRanges, asdict(self), "plant").items():
            setattr(self, key, value)
        low = finite_scalar("plant.mass_scale_low", self.mass_scale_low, 0.0,
                            MAX_MASS_SCALE, low_open=True)
        finite_scalar("plant.mass_scale_high", self.mass_scale_high, low, MAX_MASS_SCALE)
        # PlantMismatch's own bounds, here so that a run is refused before it starts.
        for name, high in (("payload_kg_max", 50.0), ("joint_friction_nm_max", 100.0),
                           ("ft_noise_n_max", np.inf), ("ft_bias_n_max", np.inf)):
            finite_scalar(f"plant.{name}", getattr(self, name), 0.0, high)
        if not 0 <= self.latency_steps_max <= 2:
            raise InvalidArgumentError(f"plant.latency_steps_max must be 0, 1 or 2, got "
                                       f"{self.latency_steps_max!r}")

    @classmethod
    def from_dict(cls, d: dict) -> PlantRanges:
        """Build from a dict (e.g. ``config.json``'s, which may list only some keys)."""
        from vistiff.rl.config import check_types

        return cls(**check_types(cls, d, "plant"))

    @property
    def varies(self) -> bool:
        """Whether any field draws something other than the model."""
        return any(getattr(self, f.name) != f.default for f in fields(self))

    def sample(self, rng: np.random.Generator) -> PlantMismatch:
        """One plant drawn from the ranges; its F/T noise seeded from ``rng`` too."""
        # Drawn in this order, one field after the other: a run's plants depend on it.
        scale = tuple(map(float, rng.uniform(self.mass_scale_low, self.mass_scale_high, 7)))
        payload = float(rng.uniform(0.0, self.payload_kg_max))
        friction = float(rng.uniform(0.0, self.joint_friction_nm_max))
        noise = float(rng.uniform(0.0, self.ft_noise_n_max))
        bx, by, bz = map(float, rng.uniform(-self.ft_bias_n_max, self.ft_bias_n_max, 3))
        return PlantMismatch(mass_scale=scale, payload_kg=payload, joint_friction_nm=friction,
                             ft_noise_n=noise, ft_bias_n=(bx, by, bz),
                             latency_steps=int(rng.integers(self.latency_steps_max + 1)),
                             seed=int(rng.integers(2**31)))


class RandomPlantEnv(gym.Env):
    """A primitive environment whose every episode runs on a newly drawn plant.

    Parameters
    ----------
    make : callable
        ``make(plant)`` builds the environment of one episode (e.g. a
        :func:`~vistiff.rl.pamdp.make_env` with ``plant`` among its task options).
    ranges : PlantRanges
        Where the plants are drawn from.
    seed : int, optional
        Seed of the first reset, as :class:`~vistiff.envs.PrimitiveEnv`'s. Each reset
        draws its plant from its seed (a reset without one draws a seed from the
        environment's stream first), so an episode's seed fixes its plant and scene.

    Reading an attribute this class does not own (``task``, ``library``, ``steps``,
    ``names``, ...) reads the current episode's environment's (:attr:`current`), so read
    them after ``reset``; a change made to that environment lasts for its episode only.
    Setting such an attribute here is refused: give it to ``make`` instead.
    """

    metadata = {"render_modes": []}
    _OWN = frozenset({"ranges", "plant", "current", "action_space", "observation_space",
                      "observers", "spec"})  # gymnasium.make sets spec

    def __init__(self, make: EnvFactory, ranges: PlantRanges, seed: int | None = None
                 ) -> None:
        if not isinstance(ranges, PlantRanges):
            raise InvalidArgumentError(f"ranges must be PlantRanges, got "
                                       f"{type(ranges).__name__}")
        if seed is not None:
            positive_int("seed", seed, zero=True)
        self._make, self.ranges = make, ranges
        self._rng = np.random.default_rng(seed)
        self._seed_next = seed
        #: The current episode's plant and environment.
        self.plant = ranges.sample(self._rng)
        self.current = make(self.plant)
        self.action_space = self.current.action_space
        self.observation_space = self.current.observation_space
        #: Shared by every episode's environment (evaluation's force probes attach here).
        self.observers = self.current.observers

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a plant from the episode's seed, build the episode's environment on it and
        reset that."""
        if seed is None:
            seed = self._seed_next
        self._seed_next = None
        if seed is None:
            seed = int(self._rng.integers(2**31))
        positive_int("seed", seed, zero=True)
        self.plant = self.ranges.sample(np.random.default_rng([seed, 0x91A7]))
        episodes = self.current.task.episode
        self.current = self._make(self.plant)
        # A new task counts from 0; carried on, the count tells policies (the oracle's
        # memory) that a new episode began, as one task's own resets do.
        self.current.task.episode = episodes
        self.current.observers = self.observers
        return self.current.reset(seed=seed, options=options)

    def step(self, action: tuple[int, np.ndarray]) -> tuple[np.ndarray, float, bool, bool,
                                                            dict[str, Any]]:
        """One primitive call on the current episode's environment."""
        return self.current.step(action)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in self._OWN or name == "_make":
            raise AttributeError(name)  # not set yet: no forwarding during __init__
        return getattr(self.current, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if not (name.startswith("_") or name in self._OWN):
            raise InvalidArgumentError(
                f"RandomPlantEnv builds a new environment every episode: setting {name!r} "
                "here would last one episode; give it to the environment's factory")
        super().__setattr__(name, value)
