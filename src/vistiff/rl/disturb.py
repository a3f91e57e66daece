"""The disturbance axis of an evaluation: one disturbance per episode, inside a primitive call.

At an atomic step drawn uniformly from a share of the episode's budget (:attr:`Disturbance.window`),
so inside whichever primitive call is running then, one of:

* ``object-shift``: the task's object moves 1–3 cm in a random horizontal direction,
  ramped over :data:`SHIFT_RAMP_S` (a free or mocap body through
  :meth:`vistiff.tasks.Task.perturb`; door's frame, fixed to the world, through its
  model position, restored at the episode's end);
* ``arm-push``: a horizontal force on the hand for :data:`PUSH_S` (``Task.perturb`` at the
  hand's centre of mass);
* ``obstacle``: a rigid box appears in the arm's path, centred on the segment from the TCP
  to the primitive's target, where it touches nothing yet; it stays to the episode's end.
  The scene needs the box, parked out of reach until placed: :func:`with_obstacle` builds
  that twin of an environment.

Every draw (onset step, magnitude, direction) comes from a generator seeded with
``(seed, episode seed)``, so an episode's disturbance depends on nothing but the two seeds:
the same evaluation seeds give the same disturbances whatever else runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import mujoco
import numpy as np

from vistiff._checks import positive_int
from vistiff.envs.primitive_env import AtomicStep, PrimitiveEnv
from vistiff.errors import InvalidArgumentError
from vistiff.rl.primitives import ImpedancePrimitives, impedance_library
from vistiff.tasks.base import Task
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

Kind = Literal["object-shift", "arm-push", "obstacle"]
KINDS: tuple[str, ...] = ("object-shift", "arm-push", "obstacle")
#: Allowed magnitude range per kind: shift (m), push force (N), obstacle half-side (m).
LIMITS: dict[str, tuple[float, float]] = {
    "object-shift": (0.01, 0.03), "arm-push": (1.0, 60.0), "obstacle": (0.01, 0.04)}
#: Magnitudes drawn unless the caller gives a range.
DEFAULTS: dict[str, tuple[float, float]] = {
    "object-shift": (0.01, 0.03), "arm-push": (10.0, 30.0), "obstacle": (0.02, 0.02)}
UNITS = {"object-shift": "m", "arm-push": "N", "obstacle": "m"}
SHIFT_RAMP_S = 0.05  #: The object's shift is ramped over this long, s.
PUSH_S = 0.2  #: How long the push on the hand lasts, s.
#: The body each task's object shift moves (its object, or what carries it).
SHIFT_BODY = {"lift": "cube", "push": "block", "wipe": "surface", "door": "door_frame"}
OBSTACLE = "disturbance_obstacle"
PARKED = np.array([0.0, 2.0, -1.0])  #: Where the obstacle waits, out of the scene, m.
#: The obstacle's centre is tried at these shares of the TCP-to-target segment, in turn.
OBSTACLE_SHARES = (0.5, 0.65, 0.8, 0.35)
#: Shortest TCP-to-target distance with room for the obstacle in between, m.
OBSTACLE_MIN_PATH = 0.06


class DisturbanceRangeError(InvalidArgumentError):
    """A disturbance's magnitude, window or kind is outside what the axis allows."""


def _range(name: str, value: Any, low: float, high: float, unit: str) -> tuple[float, float]:
    """``value`` as a (low, high) pair inside [low, high], or a clear error."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise DisturbanceRangeError(f"{name} must be two numbers (low, high) in {unit}, got "
                                    f"{value!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and low <= a <= b <= high):
        raise DisturbanceRangeError(f"{name} must satisfy {low} ≤ low ≤ high ≤ {high} "
                                    f"({unit}), got ({a}, {b})")
    return a, b


@dataclass(frozen=True)
class Disturbance:
    """What to disturb, how hard, and when.

    Attributes
    ----------
    kind : {"object-shift", "arm-push", "obstacle"}
    magnitude : (float, float), optional
        Range the magnitude is drawn from, uniformly: the shift (m, within 0.01–0.03), the
        push (N, within 1–60) or the obstacle's half-side (m, within 0.01–0.04);
        default :data:`DEFAULTS`.
    seed : int
        Seed of the disturbance stream (with each episode's seed).
    window : (float, float)
        The onset's atomic step is drawn from this share of the budget (within [0, 1]).
    """

    kind: str
    magnitude: tuple[float, float] | None = None
    seed: int = 0
    window: tuple[float, float] = (0.02, 0.4)
    _range: tuple[float, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise DisturbanceRangeError(f"kind must be one of {list(KINDS)}, got {self.kind!r}")
        unit = UNITS[self.kind]
        given = DEFAULTS[self.kind] if self.magnitude is None else self.magnitude
        object.__setattr__(self, "_range", _range(f"magnitude ({self.kind})", given,
                                                  *LIMITS[self.kind], unit))
        object.__setattr__(self, "window", _range("window", self.window, 0.0, 1.0,
                                                  "share of the budget"))
        positive_int("seed", self.seed, zero=True)

    @property
    def magnitude_range(self) -> tuple[float, float]:
        """The range magnitudes are drawn from, in :data:`UNITS` of the kind."""
        return self._range

    def as_dict(self) -> dict:
        """The disturbance as a record stores it."""
        return {"kind": self.kind, "magnitude": list(self._range), "unit": UNITS[self.kind],
                "seed": self.seed, "window": list(self.window)}


def parse_range(text: str) -> tuple[float, float]:
    """``"LOW:HIGH"`` (or one number for both) as a pair, for the command line."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise DisturbanceRangeError(f"a range must be LOW:HIGH or one number, got {text!r}"
                                    ) from None
    if len(values) not in (1, 2):
        raise DisturbanceRangeError(f"a range must be LOW:HIGH or one number, got {text!r}")
    return values[0], values[-1]


@dataclass
class _Plan:
    """One episode's draws and what came of them."""

    step: int
    magnitude: float
    direction: np.ndarray
    applied: bool = False
    time: float = float("nan")
    call: int = -1
    primitive: str = ""
    detail: dict = field(default_factory=dict)


class Disturber:
    """Applies one :class:`Disturbance` per episode (an :class:`EpisodeObserver`).

    Call :meth:`begin` after each reset, :meth:`tick` after each logic period (the
    evaluation's drive does) and :meth:`end` when the episode is over; in between it hears
    the environment's atomic steps as an observer.
    """

    def __init__(self, disturbance: Disturbance) -> None:
        if not isinstance(disturbance, Disturbance):
            raise InvalidArgumentError(f"disturbance must be a Disturbance, got "
                                       f"{type(disturbance).__name__}")
        self.disturbance = disturbance
        self.plan: _Plan | None = None
        self._restore: Callable[[], None] | None = None
        self._ramp: tuple[int, np.ndarray, int] | None = None  # body, step (3,), ticks left

    def begin(self, env: PrimitiveEnv, seed: int) -> None:
        """Draw the disturbance of the episode with seed ``seed`` (just reset)."""
        d = self.disturbance
        rng = np.random.default_rng([d.seed, positive_int("seed", seed, zero=True)])
        lo, hi = (max(1, round(w * env.budget)) for w in d.window)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        self.plan = _Plan(int(rng.integers(lo, max(lo, hi) + 1)),
                          float(rng.uniform(*d.magnitude_range)),
                          np.array([np.cos(angle), np.sin(angle), 0.0]))
        if d.kind == "obstacle":
            _park(env.task)

    # ------------------------------------------------------------ observer
    def on_reset(self, env: PrimitiveEnv) -> None:
        """Nothing: :meth:`begin` draws the episode's disturbance."""

    def on_call(self, env: PrimitiveEnv, info: dict[str, Any]) -> None:
        """Nothing: the disturbance acts inside calls."""

    def on_atomic_step(self, env: PrimitiveEnv, step: AtomicStep) -> None:
        """Apply the disturbance at its drawn step (an obstacle: at the first step from
        there with room for it in the arm's path)."""
        p = self.plan
        if p is None or p.applied or env.steps < p.step:
            return
        done = {"object-shift": self._shift, "arm-push": self._push,
                "obstacle": self._obstacle}[self.disturbance.kind](env)
        if done:
            p.applied, p.time = True, env.task.time
            p.call, p.primitive = step.call, step.primitive

    def tick(self, task: Task) -> None:
        """Advance a ramp on a body fixed to the world (one logic period)."""
        if self._ramp is None:
            return
        body, delta, left = self._ramp
        task.model.body_pos[body] += delta
        self._ramp = None if left <= 1 else (body, delta, left - 1)

    def end(self, env: PrimitiveEnv) -> dict:
        """Undo what outlives the episode; return what was applied (``disturbed``,
        ``disturbance_time`` s, ``disturbance_call``, ``disturbance_primitive``,
        ``disturbance_magnitude`` in the kind's unit, and its details)."""
        if self._restore is not None:
            self._restore()
            self._restore = None
        self._ramp = None
        if self.disturbance.kind == "obstacle":
            _park(env.task)
        p = self.plan
        if p is None:
            raise InvalidArgumentError("end() without begin()")
        return {"disturbed": p.applied, "disturbance_time": p.time,
                "disturbance_call": p.call, "disturbance_primitive": p.primitive,
                "disturbance_magnitude": p.magnitude, **p.detail}

    # ------------------------------------------------------------ the three kinds
    def _planned(self) -> _Plan:
        """The episode's plan; the three kinds run only once :meth:`begin` drew it."""
        if self.plan is None:
            raise InvalidArgumentError("a disturbance acts only after begin()")
        return self.plan

    def _shift(self, env: PrimitiveEnv) -> bool:
        task, p = env.task, self._planned()
        name = SHIFT_BODY.get(task.name, (task.object_bodies or ("",))[0])
        m = task.model
        bid = int(m.body(name).id)
        shift = p.magnitude * p.direction
        p.detail = {"shift_body": name}
        if m.body_mocapid[bid] >= 0 or m.body_jntnum[bid] > 0:
            task.perturb(name, displacement=shift, duration=SHIFT_RAMP_S)
            return True
        # Fixed to the world: move its model position, ramped at the logic rate.
        home = m.body_pos[bid].copy()
        ticks = max(1, round(SHIFT_RAMP_S / (task.logic_every * task.timestep)))
        self._ramp = (bid, shift / ticks, ticks)

        def restore() -> None:
            m.body_pos[bid] = home
        self._restore = restore
        return True

    def _push(self, env: PrimitiveEnv) -> bool:
        task, p = env.task, self._planned()
        hand = task.model.body(int(task.model.site_bodyid[task.robot.tcp_id])).name
        task.perturb(hand, force=p.magnitude * p.direction, duration=PUSH_S)
        p.detail = {"push_body": hand}
        return True

    def _obstacle(self, env: PrimitiveEnv) -> bool:
        task, p = env.task, self._planned()
        target = np.asarray(impedance_library(env).drive.target, dtype=np.float64)
        tcp = task.robot.tcp_pose()[0]
        path = target - tcp
        if np.linalg.norm(path) < OBSTACLE_MIN_PATH:
            return False
        for share in OBSTACLE_SHARES:
            centre = tcp + share * path
            centre[2] = max(centre[2], p.magnitude)  # resting on the table at the lowest
            if _place(task, centre, p.magnitude):
                p.detail = {"obstacle_center": [float(c) for c in centre]}
                return True
        _park(task)
        return False


# ------------------------------------------------------------ the obstacle in the scene
def _obstacle_geom(task: Task) -> int:
    try:
        return int(task.model.geom(OBSTACLE).id)
    except KeyError:
        raise InvalidArgumentError(
            "the obstacle disturbance needs a scene with the obstacle: build the environment "
            "with vistiff.rl.disturb.with_obstacle(env)") from None


def _place(task: Task, centre: np.ndarray, half: float) -> bool:
    """Put the obstacle at ``centre`` (3,) m with half-side ``half`` m; True if it touches
    nothing there (else it is parked again)."""
    m, d = task.model, task.data
    gid = _obstacle_geom(task)
    m.geom_size[gid] = half
    # The broadphase reads the compiled bounds: keep them those of the box.
    m.geom_aabb[gid] = [0.0, 0.0, 0.0, half, half, half]
    m.geom_rbound[gid] = float(np.sqrt(3.0) * half)
    m.body_pos[m.geom_bodyid[gid]] = centre
    mujoco.mj_forward(m, d)
    g = d.contact.geom[:d.ncon]
    if np.any(g == gid):
        _park(task)
        return False
    return True


def _park(task: Task) -> None:
    """Move the obstacle out of the scene."""
    m = task.model
    m.body_pos[m.geom_bodyid[_obstacle_geom(task)]] = PARKED
    mujoco.mj_forward(m, task.data)


def _obstacle_task(cls: type[Task]) -> type[Task]:
    """``cls`` with a rigid box parked out of the scene (compiled at its largest size)."""

    class WithObstacle(cls):  # type: ignore[misc, valid-type]
        def build_scene(self, spec: mujoco.MjSpec) -> None:
            super().build_scene(spec)
            body = spec.worldbody.add_body(name=OBSTACLE, pos=PARKED.tolist())
            body.add_geom(name=OBSTACLE, type=mujoco.mjtGeom.mjGEOM_BOX,
                          size=[LIMITS["obstacle"][1]] * 3, rgba=[0.85, 0.15, 0.15, 1.0],
                          contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)

    WithObstacle.__name__ = WithObstacle.__qualname__ = f"{cls.__name__}WithObstacle"
    return WithObstacle


def with_obstacle(env: PrimitiveEnv, **task_options: Any) -> PrimitiveEnv:
    """A twin of ``env`` whose scene holds the parked obstacle: the same task options,
    primitives and episode settings. Until placed, the box sits below the floor, fixed,
    where MuJoCo tests it against nothing, so episodes run as in ``env``.

    Parameters
    ----------
    env : PrimitiveEnv
        An environment of :func:`vistiff.rl.pamdp.make_env`.
    **task_options
        The task options ``env`` was made with (a policy's ``settings["task_options"]``).
    """
    lib = env.library
    if not isinstance(lib, ImpedancePrimitives):
        raise InvalidArgumentError(f"with_obstacle needs an environment over "
                                   f"ImpedancePrimitives, got {type(lib).__name__}")
    options = dict(task_options)
    # As make_task builds it: critical damping on the arm's inertia unless told otherwise.
    controller = dict(options.pop("controller", {}) or {})
    controller.setdefault("damping", "inertia")
    task = _obstacle_task(type(env.task))(controller=controller, **options)
    library = ImpedancePrimitives(
        task, variable_stiffness=lib.variable, adaptive=lib.adaptive,
        static_stiffness=lib.static_k, atomic_dt=lib.physics_steps * task.timestep,
        tolerance=lib.tolerance, spec=lib.spec, coupled_affordance=lib.coupled)
    return PrimitiveEnv(task, library, budget=env.budget, aff_penalty=env.aff_penalty,
                        potential_shaping=env.potential_shaping,
                        terminate_on_success=env.terminate_on_success,
                        success_bonus=env.success_bonus)


def from_options(kind: str | None, magnitude: str | None = None, seed: int = 0
                 ) -> Disturbance | None:
    """The disturbance of ``vistiff eval --disturb KIND [--disturb-range LOW:HIGH]
    [--disturb-seed N]``; None without a kind.

    Raises
    ------
    DisturbanceRangeError
        An unknown kind, or a range outside the kind's :data:`LIMITS`.
    """
    if kind is None:
        if magnitude is not None:
            raise DisturbanceRangeError("--disturb-range needs --disturb KIND")
        return None
    return Disturbance(kind, None if magnitude is None else parse_range(magnitude), seed)


def disturbed_env(env: PrimitiveEnv, disturbance: Disturbance | None,
                  **task_options: Any) -> PrimitiveEnv:
    """``env``, or its :func:`with_obstacle` twin where ``disturbance`` places an obstacle."""
    if disturbance is None or disturbance.kind != "obstacle":
        return env
    return with_obstacle(env, **task_options)
