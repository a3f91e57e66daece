"""Play a primitive policy (a trained HRL run, or the oracle) through the safety layer.

The impedance primitives (:mod:`vistiff.rl.primitives`) send their Commands through a
:class:`~vistiff.rl.primitives.Drive`. In simulation that is :class:`SafetyDrive`: every
Command goes through a :class:`~vistiff.backends.SafetyLayer` to a
:class:`~vistiff.backends.SimBackend`, re-filtered at every control period (1 kHz), as
the skills are. On a robot (:func:`play_on_robot`) it is
:class:`~vistiff.backends.mirror.MirrorDrive`: the policy observes the objects through an
:class:`~vistiff.signals.poses.ObjectSource` (a tracker), and its task mirrors the robot
and the tracked objects (:mod:`vistiff.backends.mirror`).
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from vistiff._checks import positive_int, stiffness_matrix
from vistiff.backends.base import Backend
from vistiff.backends.mirror import HOLD_TIMEOUT, MAX_POSE_AGE, Mirror, MirrorDrive
from vistiff.backends.safety import SafetyLayer, SafetyLimits
from vistiff.backends.sim import SimBackend
from vistiff.command import Command
from vistiff.errors import (
    BackendError,
    InvalidArgumentError,
    SkillFileError,
    StalePoseError,
    UnsupportedCommandError,
)

logger = logging.getLogger(__name__)

#: m: an episode starts only this close to the task's start pose.
HOME_TOLERANCE = 0.02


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
    """Raise unless ``backend`` is ``"sim"``: without an object source (``--objects``), a
    primitive policy has no object state on a robot."""
    if backend != "sim":
        raise UnsupportedCommandError(
            f"{what} observes the objects' state, which the {backend!r} backend does not "
            "measure: give their poses from a tracker with --objects udp:PORT or "
            "--objects file:POSES.jsonl (docs/robot.md), or play it with --backend sim.")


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


def policy_env(settings: dict, plant: Any = None) -> Any:
    """The :class:`~vistiff.envs.PrimitiveEnv` a policy acts in, from :func:`load_policy`'s
    ``settings``; with ``plant`` (a :class:`~vistiff.tasks.mismatch.PlantMismatch`) its
    task steps that plant under the nominal-model controller."""
    from vistiff.rl.pamdp import make_env

    extra = {} if plant is None else {"plant": plant}
    return make_env(settings["task"], method=settings["method"],
                    adaptive=settings["adaptive"], **settings.get("env_options", {}),
                    **settings["task_options"], **extra)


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
    name, params, cmd = _first_command(env, agent, obs)
    return {"primitive": name, "params": params.tolist(), "requested": cmd,
            "sent": layer.filter(cmd, env.task.time)}


def _first_command(env: Any, agent: Any, obs: np.ndarray) -> tuple[str, np.ndarray, Command]:
    """The policy's first call on ``obs`` and its first Command, caught by a capturing
    drive before anything steps."""
    name, params = env.split_action(agent.act(obs, deterministic=True))
    try:
        env.library.execute(name, params)
    except _Captured as got:
        return name, params, got.cmd
    raise UnsupportedCommandError(f"the policy's first primitive ({name}) sent no Command")


def check_robot_for(settings: dict, backend: Backend) -> None:
    """Refuse a backend that cannot realise the policy's task: a gripper task on a robot
    without a measured, driven gripper (panda-py), or a task without tracked objects."""
    import vistiff

    task_cls = type(vistiff.make(settings["task"]))
    if not task_cls.tracked:
        raise UnsupportedCommandError(
            f"{settings['task']}: its state has no tracked form yet (Task.tracked), so its "
            "policy cannot take its objects from a tracker; lift, push and door can")
    if task_cls.tool == "gripper" and not backend.capabilities.gripper:
        raise UnsupportedCommandError(
            f"the {backend.name} backend does not drive the gripper, which every "
            f"{settings['task']} policy opens and closes; use --backend franky")


def go_home(backend: Backend, layer: SafetyLayer, pose: tuple[np.ndarray, np.ndarray],
            stiffness: np.ndarray, gripper: float | None = 0.08, tolerance: float = 0.005,
            timeout: float = 10.0) -> float:
    """Bring the TCP to ``pose`` (position (3,) m, quaternion (4,)) at ``stiffness``
    ((6, 6) or (6,), N/m and Nm/rad) through ``layer``, the gripper opening to ``gripper``
    m, until within ``tolerance`` m and at rest, or ``timeout`` s.

    Returns
    -------
    float
        The distance left, m.
    """
    cmd = Command(position=pose[0], orientation=pose[1], stiffness=stiffness, gripper=gripper)
    k = stiffness_matrix("stiffness", np.asarray(stiffness, dtype=float), np.zeros((6, 6)))
    layer.start()
    t0 = backend.now()
    while True:
        state = backend.state()
        left = float(np.linalg.norm(state.position - pose[0]))
        # Arrived, at rest, the rate-limited stiffness ramped to the start's, the fingers
        # open (the policy observes their opening).
        if (left <= tolerance and np.linalg.norm(state.twist[:3]) < 0.01
                and np.allclose(state.stiffness, k, atol=1e-6)
                and (gripper is None or backend.gripper_width() >= gripper - 0.001)
                ) or state.time - t0 >= timeout:
            return left
        layer.send(cmd, state.time)
        backend.advance()


def play_on_robot(source: Path | str, backend: Backend, objects: Any, episodes: int = 1,
                  seed: int = 10_000, limits: SafetyLimits | None = None,
                  max_pose_age: float = MAX_POSE_AGE, hold_timeout: float = HOLD_TIMEOUT,
                  before_episode: Any = None, after_episode: Any = None) -> dict:
    """Play a trained policy on a connected robot ``backend``, its objects from a tracker.

    Each episode: the TCP goes to the task's start pose with the gripper open
    (:func:`go_home`); ``before_episode(seed)`` runs (a scene reset, or a prompt to place
    the object); the policy's calls run to the task's budget, every Command through the
    safety layer, the task mirrored from the robot and ``objects``
    (:mod:`vistiff.backends.mirror`). The robot is left holding compliantly.

    Parameters
    ----------
    source : path
        A run folder or ``policy.npz`` (needs PyTorch).
    backend : Backend
        Connected; it must drive a gripper for gripper tasks.
    objects : ObjectSource
        The tracked objects' poses (``Task.tracked`` names).
    episodes, seed : int
        Episodes to play; the first one's seed (the task's randomised settings, e.g.
        push's target, follow it).
    limits : SafetyLimits, optional
        The safety layer's limits (default the Panda's).
    max_pose_age, hold_timeout : float
        s: a pose older holds the robot; a hold longer ends the episode.
    before_episode : callable, optional
        Called with the episode's seed once the robot is home.
    after_episode : callable, optional
        Called with the episode's seed at its end; what it returns is kept as the
        episode's ``scene`` (e.g. a simulated plant's own success test).

    Returns
    -------
    dict
        ``task``, ``method``, ``success_rate`` (the task's test on the mirrored state at
        the end: what the robot believes), ``episodes`` (per episode: ``seed``,
        ``success``, ``calls``, ``atomic_steps``, ``sequence``, ``held`` (the reason an
        episode ended on stale poses, or None), ``holds`` (holds it recovered from),
        ``home_error`` m), and ``limits``: how often each safety limit acted.
    """
    settings, agent = load_policy(source)
    check_robot_for(settings, backend)
    episodes = positive_int("episodes", episodes)
    for name, hook in (("before_episode", before_episode), ("after_episode", after_episode)):
        if hook is not None and not callable(hook):
            raise InvalidArgumentError(f"{name} must be callable, got {hook!r}")
    env = policy_env(settings)
    env.task.reset(seed=seed)
    env.library.reset()
    # Where and how stiff an episode starts in simulation: the arm at home, holding it
    # at the library's starting stiffness.
    home = (*env.task.robot.tcp_pose(), env.task.controller.stiffness.copy())
    layer = SafetyLayer(backend, limits)
    drive = MirrorDrive(backend, layer, Mirror(env.task, objects, max_pose_age), hold_timeout)
    env.library.drive = drive
    check_scene(drive.mirror, backend)
    rows = []
    try:
        for i in range(episodes):
            rows.append(_robot_episode(env, agent, drive, layer, home, seed + i,
                                       before_episode))
            if after_episode is not None:
                rows[-1]["scene"] = after_episode(seed + i)
    finally:
        try:
            layer.hold()
        except Exception as exc:  # the link is gone: the robot's own reflex holds it
            logger.error("could not hold the robot after the episodes: %s", exc)
    return {"task": settings["task"], "method": settings["method"],
            "success_rate": float(np.mean([r["success"] for r in rows])),
            "episodes": rows, "limits": layer.counts}


def check_scene(mirror: Mirror, backend: Backend, timeout: float = 2.0) -> None:
    """Refuse a tracker that does not deliver the policy's objects within ``timeout`` s
    (the robot's clock): another task's scene, or a tracker that sends nothing.

    Raises
    ------
    UnsupportedCommandError
        Naming the objects heard and the ones the policy's task needs.
    """
    heard = _await_poses(mirror, backend, -np.inf, timeout)
    if heard is not None:
        raise UnsupportedCommandError(
            f"the tracker sends poses of {heard or 'nothing'} in {timeout:g} s; a "
            f"{mirror.task.name} policy needs {list(mirror.names)} (is it the scene of "
            "another task, or is the tracker off?)")


def _await_new_poses(mirror: Mirror, backend: Backend, timeout: float = 2.0) -> None:
    """Wait (the robot holding its pose) until every tracked object has a pose measured
    after now: the scene was just set up, and the poses from before are of the last one.

    Raises
    ------
    StalePoseError
        If one does not come within ``timeout`` s of the robot's clock.
    """
    fresh = _await_poses(mirror, backend, mirror.source.now(), timeout)
    if fresh is not None:
        name = next(n for n in mirror.names if n not in fresh)
        raise StalePoseError(f"no pose of {name!r} measured since the scene was set up, "
                             f"{timeout:g} s ago", name, np.inf)


def _await_poses(mirror: Mirror, backend: Backend, since: float,
                 timeout: float) -> list[str] | None:
    """Advance the robot until every tracked object has a pose stamped after ``since``;
    None once they have, else (after ``timeout`` s) the sorted names whose poses did."""
    t0 = backend.now()
    while True:
        poses = mirror.source.latest()
        fresh = sorted(n for n, p in poses.items() if p.stamp > since)
        if all(n in fresh for n in mirror.names):
            return None
        if backend.now() - t0 > timeout:
            return fresh
        backend.advance()


def _robot_episode(env: Any, agent: Any, drive: MirrorDrive, layer: SafetyLayer,
                   home: tuple[np.ndarray, np.ndarray, np.ndarray], seed: int,
                   before: Any) -> dict:
    """One episode of :func:`play_on_robot`."""
    backend = layer.backend
    home_error = go_home(backend, layer, home[:2], home[2])
    if before is not None:
        before(seed)
        _await_new_poses(drive.mirror, backend)
    left = float(np.linalg.norm(backend.state().position - home[0]))
    if left > HOME_TOLERANCE:
        raise BackendError(
            f"the TCP is {100 * left:.1f} cm from the task's start pose after the move home "
            f"(a wrist turned far cannot be unwound by a Cartesian move): bring the arm to "
            f"its start joints {np.round(env.task.home, 3).tolist()} rad (Desk, or franky's "
            "JointMotion), then start again")
    drive.holds = []
    held = None
    sequence: list[str] = []
    try:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            action = agent.act(obs, deterministic=True)
            sequence.append(env.split_action(action)[0])
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    except StalePoseError as exc:
        held = str(exc)
    success = held is None and bool(env.task.success())
    return {"seed": seed, "success": success, "calls": len(sequence),
            "atomic_steps": env.steps, "sequence": sequence, "held": held,
            "holds": list(drive.holds), "home_error": home_error}


class _CaptureMirrorDrive(MirrorDrive):
    """Stops the primitive at its first Command: nothing moves."""

    def command(self, cmd: Command) -> None:
        raise _Captured(cmd)


def dry_run_on_robot(source: Path | str, backend: Backend, objects: Any, seed: int = 10_000,
                     limits: SafetyLimits | None = None,
                     max_pose_age: float = MAX_POSE_AGE) -> dict:
    """The policy's first call on the robot as it stands, its objects from ``objects``: its
    first Command and what the safety layer would send; nothing is sent.

    Returns
    -------
    dict
        As :func:`dry_run_policy`, plus ``observation`` (the policy's input, (n,)).
    """
    settings, agent = load_policy(source)
    check_robot_for(settings, backend)
    env = policy_env(settings)
    layer = SafetyLayer(backend, limits)
    env.library.drive = _CaptureMirrorDrive(backend, layer,
                                            Mirror(env.task, objects, max_pose_age))
    obs, _ = env.reset(seed=seed)
    name, params, cmd = _first_command(env, agent, obs)
    return {"primitive": name, "params": params.tolist(), "requested": cmd,
            "sent": layer.filter(cmd, backend.now()), "observation": obs.tolist()}
