"""Play a primitive policy (a trained HRL run, or the oracle) through the safety layer.

The impedance primitives (:mod:`vistiff.rl.primitives`) send their Commands through a
:class:`~vistiff.rl.primitives.Drive`. :class:`SafetyDrive` is the one ``vistiff play``
uses: every Command goes through a :class:`~vistiff.backends.SafetyLayer` to a
:class:`~vistiff.backends.SimBackend`, re-filtered at every control period (1 kHz), as
the skills are. Only the simulation can play a policy: the policy observes the object's
state (the cube, the door, the block, the markers), which no robot backend measures.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from vistiff._checks import positive_int, stiffness_matrix
from vistiff.backends.safety import SafetyLayer, SafetyLimits
from vistiff.backends.sim import SimBackend
from vistiff.command import Command
from vistiff.errors import SkillFileError, UnsupportedCommandError


class SafetyDrive:
    """A :class:`~vistiff.rl.primitives.Drive` through ``layer`` to a :class:`SimBackend`.

    The primitive's latest Command is the layer's goal; each physics step sends the
    layer's next limited step towards it, or lets the layer tick (the watchdog counts
    from the primitive's last Command).
    """

    def __init__(self, backend: SimBackend, layer: SafetyLayer) -> None:
        self._backend, self._layer = backend, layer
        self._goal: Command | None = None
        self._pending = False

    def reset(self) -> None:
        """After the task's reset: restart the layer's limits from the robot's new state."""
        self._goal, self._pending = None, False
        self._layer.start()

    def command(self, cmd: Command) -> None:
        """Make ``cmd`` the goal from the next physics step on."""
        self._goal, self._pending = cmd, True

    def step(self, n: int) -> None:
        """``n`` physics steps, each one through the safety layer."""
        task = self._backend.task
        for _ in range(n):
            if self._pending:
                assert self._goal is not None, "command() sets the goal it marks pending"
                self._layer.send(self._goal, task.time)
                self._pending = False
            else:
                self._layer.tick(task.time)
            self._backend.advance()

    @property
    def target(self) -> np.ndarray:
        """The position (3,) m the primitive asked for (the controller's before any)."""
        if self._goal is None:
            return self._backend.task.controller.target[0]
        return self._goal.position

    @property
    def stiffness(self) -> np.ndarray:
        """The stiffness (6, 6) the primitive asked for (the controller's before any)."""
        current = self._backend.task.controller.stiffness
        if self._goal is None or self._goal.stiffness is None:
            return current
        return stiffness_matrix("stiffness", self._goal.stiffness, current)


def through_backend(env: Any, limits: SafetyLimits | None = None) -> SafetyLayer:
    """Route a :class:`~vistiff.envs.PrimitiveEnv`'s Commands through a safety layer.

    Returns
    -------
    SafetyLayer
        The layer (its :attr:`~SafetyLayer.counts` say which limits acted), on a
        connected :class:`SimBackend` around ``env.task``.
    """
    backend = SimBackend(env.task).connect()
    layer = SafetyLayer(backend, limits)
    env.library.drive = SafetyDrive(backend, layer)
    return layer


def refuse_on_hardware(backend: str, what: str) -> None:
    """Raise unless ``backend`` is ``"sim"``: a primitive policy needs the object's state."""
    if backend != "sim":
        raise UnsupportedCommandError(
            f"{what} observes the object's state (its pose, from the simulation), which the "
            f"{backend!r} backend does not measure: vistiff has no perception for a real "
            "robot yet. Play it with --backend sim.")


def load_policy(source: Path | str) -> tuple[dict, Any]:
    """The environment settings and the actor of a run folder or an ``hrl-policy`` file.

    Returns
    -------
    settings : dict
        ``task``, ``method``, ``adaptive``, ``task_options`` and ``env_options`` for
        :func:`vistiff.rl.pamdp.make_env`.
    agent : HybridSAC
        Acts with ``agent.act(obs, deterministic=True)``.

    Raises
    ------
    SkillFileError
        A file that is not an ``hrl-policy`` skill, or one without those settings.
    """
    import vistiff.rl  # noqa: F401  (registers the hrl-policy kind; needs PyTorch)
    from vistiff.skills import load_skill, read_header

    source = Path(source)
    if not source.exists():
        raise SkillFileError(f"{source}: no such run folder or policy file (give a folder "
                             "written by `vistiff train`, or its policy.npz)")
    if source.is_dir():
        from vistiff.rl.train import load_agent

        config, agent = load_agent(source)
        return {"task": config.task, "method": config.method, "adaptive": config.adaptive,
                "task_options": config.task_options.to_kwargs(),
                "env_options": asdict(config.env_options)}, agent
    header = read_header(source)
    if header["kind"] != "hrl-policy":
        raise SkillFileError(f"{source} holds a {header['kind']!r} skill, not an hrl-policy")
    meta = header.get("metadata", {})
    missing = [k for k in ("task", "method", "adaptive", "task_options") if k not in meta]
    if missing:
        raise SkillFileError(f"{source} lacks the metadata {missing} that rebuild the policy's "
                             "environment (files written by `vistiff train` have them)")
    settings = {k: meta[k] for k in ("task", "method", "adaptive", "task_options")}
    # Files from before env_options ran their environment with make_env's defaults.
    settings["env_options"] = meta.get("env_options", {})
    return settings, load_skill(source)


def policy_env(settings: dict) -> Any:
    """The :class:`~vistiff.envs.PrimitiveEnv` a policy acts in, from :func:`load_policy`'s
    ``settings``."""
    from vistiff.rl.pamdp import make_env

    return make_env(settings["task"], method=settings["method"],
                    adaptive=settings["adaptive"], **settings.get("env_options", {}),
                    **settings["task_options"])


def play_run(source: Path | str, backend: str = "sim", episodes: int = 1, seed: int = 10_000,
             limits: SafetyLimits | None = None, rerun: str | Path | None = None) -> dict:
    """Play a trained policy's deterministic actions for ``episodes`` episodes, every
    Command through the safety layer.

    Parameters
    ----------
    source : path
        A run folder written by ``vistiff train`` (``config.json``, ``checkpoint.pt``)
        or its ``policy.npz``; needs PyTorch.
    backend : str
        Only ``"sim"`` (see :func:`refuse_on_hardware`).
    episodes, seed : int
        Episodes to play, and the seed of the first.
    limits : SafetyLimits, optional
        The safety layer's limits (default the Panda's).
    rerun : str or Path, optional
        Also stream every atomic step to Rerun: ``"spawn"`` or a ``.rrd`` file
        (:class:`vistiff.viz.live.LiveRerun`, needs ``vistiff[viz]``).

    Returns
    -------
    dict
        ``task``, ``method``, :func:`vistiff.rl.evaluate.evaluate`'s summary
        (``success_rate`` and the rest, without the per-episode list), and ``limits``:
        how often each safety limit acted.
    """
    refuse_on_hardware(backend, "an HRL policy")
    episodes = positive_int("episodes", episodes)
    from vistiff.rl.evaluate import evaluate
    settings, agent = load_policy(source)
    env = policy_env(settings)
    layer = through_backend(env, limits)
    live = None
    if rerun is not None:
        from vistiff.viz.live import LiveRerun

        live = LiveRerun(env.task, rerun).attach_env(env)
    try:
        result = evaluate(env, lambda o: agent.act(o, deterministic=True), episodes, seed=seed)
    finally:
        if live is not None:
            live.close()
    result.pop("episodes")
    return {"task": settings["task"], "method": settings["method"], **result,
            "limits": layer.counts}


class _Captured(Exception):
    """Carries the first Command out of a primitive, before anything steps."""

    def __init__(self, cmd: Command) -> None:
        super().__init__("first command captured")
        self.cmd = cmd


class _CaptureDrive(SafetyDrive):
    """Stops the primitive at its first Command: nothing steps."""

    def command(self, cmd: Command) -> None:
        raise _Captured(cmd)


def dry_run_policy(source: Path | str, backend: str = "sim", seed: int = 10_000,
                   limits: SafetyLimits | None = None) -> dict:
    """The policy's first primitive call from the reset of episode ``seed``, its first
    Command and what the safety layer would send instead; the simulation does not step.

    Returns
    -------
    dict
        ``primitive`` (name), ``params`` (its parameters in [-1, 1]), ``requested`` and
        ``sent`` (:class:`~vistiff.Command`).
    """
    refuse_on_hardware(backend, "an HRL policy")
    settings, agent = load_policy(source)
    env = policy_env(settings)
    obs, _ = env.reset(seed=seed)
    backend_ = SimBackend(env.task).connect()
    layer = SafetyLayer(backend_, limits)
    env.library.drive = _CaptureDrive(backend_, layer)
    name, params = env.split_action(agent.act(obs, deterministic=True))
    try:
        env.library.execute(name, params)
    except _Captured as got:
        cmd = got.cmd
    else:
        raise UnsupportedCommandError(f"the policy's first primitive ({name}) sent no Command")
    return {"primitive": name, "params": params.tolist(), "requested": cmd,
            "sent": layer.filter(cmd, env.task.time)}
