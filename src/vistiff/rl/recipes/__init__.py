"""Recipes: the settings of a training run as a TOML file, named for what it is.

A recipe holds a ``[recipe]`` table (``description``; ``imitates``, what the learner
imitates, "nothing: reward alone" for none; optionally ``base``, a recipe it starts
from, ``task``, the one task it is for, and ``shipped``, the pretrained policy it made)
and a ``[train]`` table of :class:`~vistiff.rl.config.TrainConfig` fields, with the
sections ``[train.sac]``, ``[train.env_options]``, ``[train.task_options]`` and
``[train.plant]``. Fields a
recipe leaves out keep their defaults (MAPLE's). The shipped recipes are the files of
this package (:data:`RECIPES`); any other TOML file of the same form works too::

    vistiff train lift --recipe lift-oracle-bootstrapped --seed 1
    vistiff train door --recipe my-door.toml --set sac.lr=3e-4
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from vistiff.errors import InvalidArgumentError
from vistiff.rl.config import SECTIONS, TrainConfig, apply_settings, check_types

__all__ = ["DEFAULTS", "RECIPES", "Recipe", "RecipeError", "default_recipe", "load_recipe"]

#: Names of the recipes that ship with vistiff (the package's ``*.toml`` files).
RECIPES: tuple[str, ...] = tuple(sorted(
    p.name.removesuffix(".toml") for p in resources.files(__name__).iterdir()
    if p.name.endswith(".toml")))

_RECIPE_KEYS = {"description": str, "imitates": str, "base": str, "task": str,
                "shipped": str}


class RecipeError(InvalidArgumentError):
    """A recipe is unknown, unreadable, or sets a key that does not exist or has the
    wrong type."""


@dataclass(frozen=True)
class Recipe:
    """A recipe, resolved through its ``base`` chain.

    Attributes
    ----------
    name : str
        The shipped name, or the file's path.
    description, imitates : str
    task : str or None
        The task the recipe is for (None: any).
    shipped : str or None
        The pretrained policy (``<task>-<method>``) this recipe made.
    train : dict
        The ``[train]`` table, merged over its bases'.
    """

    name: str
    description: str
    imitates: str
    task: str | None = None
    shipped: str | None = None
    train: dict[str, Any] = field(default_factory=dict)

    def config(self, task: str, seed: int | None = None,
               settings: list[str] | tuple[str, ...] = (),
               **fields: Any) -> TrainConfig:
        """The :class:`~vistiff.rl.config.TrainConfig` of this recipe on ``task``.

        Parameters
        ----------
        task : str
            The task to train; must be the recipe's own when it names one.
        seed : int, optional
            The run's seed (None: TrainConfig's default).
        settings : list of str
            ``key=value`` overrides (:func:`vistiff.rl.config.apply_settings`), applied
            after the recipe.
        **fields
            TrainConfig fields set last (e.g. ``steps``, ``workers``).
        """
        if self.task is not None and task != self.task:
            raise RecipeError(f"recipe {self.name!r} is for task {self.task!r}, got task "
                              f"{task!r}")
        data = apply_settings(self.train, settings)
        data.update({"task": task, **({} if seed is None else {"seed": seed}), **fields})
        try:
            return TrainConfig.from_dict(data)
        except InvalidArgumentError as exc:
            raise RecipeError(f"recipe {self.name!r}: {exc}") from None

    def made(self, config: dict) -> bool:
        """Whether a run's ``config.json`` (as a dict) is this recipe's configuration
        for its task and seed, but for ``steps``, which a resume may extend."""
        want = self.config(config["task"], seed=config["seed"]).to_dict()
        return {**TrainConfig.from_dict(config).to_dict(), "steps": 0} == {**want, "steps": 0}


def load_recipe(recipe: str | Path) -> Recipe:
    """A shipped recipe by name (:data:`RECIPES`), or a recipe file by path.

    Raises
    ------
    RecipeError
        For an unknown name (the message lists the shipped ones), an unreadable file, or
        a key that does not exist or has the wrong type (named with its file).
    """
    return _load(recipe, ())


def _load(recipe: str | Path, seen: tuple[str, ...]) -> Recipe:
    name, text = _read(recipe)
    if name in seen:
        raise RecipeError(f"recipe {name!r} is its own base (through {' -> '.join(seen)})")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RecipeError(f"recipe {name!r} is not valid TOML: {exc}") from None
    head, train = _check(name, data)
    if "base" in head:
        base = _load(head["base"], (*seen, name))
        train = _merge(base.train, train)
        head = {"task": base.task} | head  # a base's task carries over, its policy not
    return Recipe(name=name, description=head["description"], imitates=head["imitates"],
                  task=head.get("task"), shipped=head.get("shipped"), train=train)


def _read(recipe: str | Path) -> tuple[str, str]:
    text_name = str(recipe)
    if text_name in RECIPES:
        return text_name, resources.files(__name__).joinpath(f"{text_name}.toml").read_text()
    path = Path(recipe)
    if path.suffix == ".toml" and path.is_file():
        return str(path), path.read_text()
    raise RecipeError(f"unknown recipe {text_name!r}: give a TOML file or one of "
                      f"{', '.join(RECIPES)}")


def _check(name: str, data: dict) -> tuple[dict, dict]:
    """The ``[recipe]`` and ``[train]`` tables, every key known and typed."""
    unknown = sorted(set(data) - {"recipe", "train"})
    if unknown:
        raise RecipeError(f"recipe {name!r} has unknown table(s) {unknown}; a recipe holds "
                          "[recipe] and [train]")
    head, train = data.get("recipe", {}), data.get("train", {})
    for key, value in head.items():
        if key not in _RECIPE_KEYS or not isinstance(value, _RECIPE_KEYS[key]):
            raise RecipeError(f"recipe {name!r}: [recipe] key {key!r} = {value!r} is not "
                              f"one of {sorted(_RECIPE_KEYS)} (strings)")
    for key in ("description", "imitates"):
        if key not in head:
            raise RecipeError(f"recipe {name!r}: [recipe] needs {key!r}")
    if "task" in train or "seed" in train:
        raise RecipeError(f"recipe {name!r}: [train] must not set task or seed; name the "
                          "task in [recipe] and give the seed when training")
    try:
        check_types(TrainConfig, train, "[train]")
        for section, cls in SECTIONS.items():
            check_types(cls, train.get(section, {}), f"[train.{section}]")
    except InvalidArgumentError as exc:
        raise RecipeError(f"recipe {name!r}: {exc}") from None
    return head, train


def _merge(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``, sections merged key by key."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for key, value in over.items():
        if isinstance(value, dict):
            out[key] = {**out.get(key, {}), **value}
        else:
            out[key] = value
    return out


#: The library's defaults (MAPLE's learner and reward, 100 000 steps): the recipe of a
#: run configured by options alone, as ``vistiff train`` before recipes.
DEFAULTS = Recipe(name="defaults", description="TrainConfig's defaults (MAPLE's learner "
                  "and reward, 100 000 atomic steps)", imitates="nothing: reward alone")


def default_recipe(task: str, method: str) -> Recipe:
    """The recipe of vistiff's pretrained policy for ``task`` and ``method`` (what the
    docs recommend), e.g. ``lift-oracle-bootstrapped`` for lift with impedance."""
    for name in RECIPES:
        recipe = load_recipe(name)
        if recipe.shipped == f"{task}-{method}":
            return recipe
    raise RecipeError(f"no shipped recipe for task {task!r} and method {method!r}; pass "
                      f"--recipe (one of {', '.join(RECIPES)})")
