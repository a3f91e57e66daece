"""Measure the static load that the controller's model does not know, and offset for it.

A learned skill commands poses and stiffnesses; the impedance law turns them into a
wrench assuming that gravity is compensated exactly. On a real arm it is not: the
links are heavier or lighter than the model, a tool or payload is not configured,
friction holds the joints. At rest in free space the arm then settles off its
target by ``e = x_target - x``, and the spring supplies the unmodelled load
``f = K e``. A compliant skill (a few hundred N/m) turns a few newtons of it into
centimetres: in the groove a sag presses the bolt onto the floor and friction holds it.

:class:`LoadOffset` is measured once, circling the skill's start pose in free space
(:class:`LoadProbe`: the dither frees the reading of friction), and then shifts every
target by ``K(t)⁻¹ f`` so that the spring supplies ``f`` on top of what the skill asked
for, whatever its stiffness. A target shift is realisable on every backend, unlike a
feed-forward wrench (franky and panda-py refuse those). The load is treated as
constant over the skill's workspace (a few cm), and only its force part is compensated:
a torque bias tilts the tool by ``K_rot⁻¹ τ``, well under a degree at the skills'
rotational stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from vistiff._checks import finite_array, finite_scalar, stiffness_matrix
from vistiff.backends.base import Backend, RobotState
from vistiff.backends.safety import SafetyLayer, SafetyLimits
from vistiff.command import Command
from vistiff.errors import BackendError

#: Settle this long at the start pose, dithering, before measuring, s.
SETTLE_S = 1.0
#: Dither amplitude (m) and frequency (Hz) while measuring, and how many periods.
DITHER = 0.01
DITHER_HZ = 1.0
PERIODS = 2
#: The per-period load readings may differ by this much, N: measured 0.04-0.11 N at
#: rest (no mismatch, the default set, friction alone) and 8 N on an arm oscillating
#: under 2 ms of latency at 2000 N/m.
MAX_SPREAD = 1.0
#: The largest target shift, m: a stiffness near zero cannot supply the load anyway.
MAX_SHIFT = 0.05


@dataclass(frozen=True, eq=False)
class LoadOffset:
    """A constant force (3,) N, world frame, that the spring must supply beyond the model.

    Parameters
    ----------
    force : array_like, shape (3,)
        ``K e`` at rest: positive along an axis where the arm sagged against it.
    max_shift : float
        Cap on the target shift's norm, m (default :data:`MAX_SHIFT`).
    spread : float
        How far apart the per-period readings were, N (the norm of their largest
        difference); 0 when unknown.
    """

    force: np.ndarray
    max_shift: float = MAX_SHIFT
    spread: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", finite_array("force", self.force, ((3,),)))
        object.__setattr__(self, "max_shift",
                           finite_scalar("max_shift", self.max_shift, 0.0, 1.0))
        object.__setattr__(self, "spread", finite_scalar("spread", self.spread, 0.0))

    def shift(self, stiffness: np.ndarray) -> np.ndarray:
        """Target shift (3,) m that makes ``stiffness`` (6, 6) supply :attr:`force`."""
        k = stiffness[:3, :3]
        try:
            d = np.linalg.solve(k, self.force)
        except np.linalg.LinAlgError:  # a singular stiffness supplies nothing along its null space
            d = np.linalg.lstsq(k, self.force, rcond=None)[0]
        norm = float(np.linalg.norm(d))
        return d if norm <= self.max_shift else d * (self.max_shift / norm)

    def apply(self, cmd: Command, current: np.ndarray) -> Command:
        """``cmd`` with its target shifted; ``current`` (6, 6) stands in for no stiffness."""
        k = current if cmd.stiffness is None else stiffness_matrix(
            "stiffness", cmd.stiffness, current)
        return replace(cmd, position=cmd.position + self.shift(k))


@dataclass
class LoadProbe:
    """Hold ``hold`` in free space, dithering, and measure the :class:`LoadOffset`.

    Dry joint friction holds a compliant arm anywhere within a dead band around its
    equilibrium, so a pose error measured at rest mixes the load with friction.
    Measured on the groove's start pose under the default mismatch set, at 2000 N/m:
    held still, the probe read −1.81 N along x; dithered, −0.84 N. Shifted by the
    held-still reading, the groove skill stopped 6.4 mm short of the fixation point at
    300 N/m; by the dithered one, it reached it. The probe therefore moves the target
    around ``hold`` on a small 3-D Lissajous circle (``dither`` m, ``frequency`` Hz,
    the axes 120° apart) and averages ``K e`` over whole periods: friction opposes the
    velocity and the lag follows the sinusoid, so both average out and the static
    load remains.

    Call :meth:`step` with each :class:`~vistiff.backends.RobotState` and send the
    Command it returns; it returns ``None`` once the offset is measured
    (:attr:`offset`), after ``settle_s`` + ``periods`` / ``frequency`` seconds. ``K`` is
    the stiffness the backend reports it applies. A reading whose per-period means
    differ by more than ``max_spread`` N raises :class:`~vistiff.errors.BackendError`:
    the arm was not at rest around the pose, and the reading would mislead.
    """

    hold: Command
    dither: float = DITHER
    frequency: float = DITHER_HZ
    settle_s: float = SETTLE_S
    periods: int = PERIODS
    max_spread: float = MAX_SPREAD
    offset: LoadOffset | None = None
    _t0: float | None = None
    _forces: list[np.ndarray] = field(default_factory=list)

    def _phase(self, t: float) -> np.ndarray:
        w = 2 * np.pi * self.frequency * t
        return self.dither * np.sin(w + np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3]))

    def step(self, state: RobotState) -> Command | None:
        """Record one tick; the Command to send, or ``None`` once :attr:`offset` is set."""
        if self.offset is not None:
            return None
        if self._t0 is None:
            self._t0 = state.time
        t = state.time - self._t0
        if t >= self.settle_s + self.periods / self.frequency:
            self.offset = self._result()
            return None
        target = self.hold.position + self._phase(t)
        if t >= self.settle_s:
            self._forces.append(state.stiffness[:3, :3] @ (target - state.position))
        return replace(self.hold, position=target)


    def _result(self) -> LoadOffset:
        """The mean over all periods, and how far the per-period means spread."""
        per = np.array([f.mean(axis=0) for f in np.array_split(np.array(self._forces),
                                                                 self.periods)])
        spread = max(float(np.linalg.norm(a - b)) for a in per for b in per)
        if spread > self.max_spread:
            raise BackendError(
                f"the load reading is unsteady: its per-period means differ by {spread:.2f} N "
                f"(at most {self.max_spread:g} N allowed), so the arm is not at rest around "
                "the start pose (oscillating, or touching something); not calibrating")
        return LoadOffset(per.mean(axis=0), spread=spread)


def measure_load(backend: Backend, hold: Command | None = None,
                 limits: SafetyLimits | None = None) -> LoadOffset:
    """Measure the unmodelled static load on a connected ``backend`` (:class:`LoadProbe`).

    Parameters
    ----------
    backend : Backend
        Connected; the TCP must be free to move ``DITHER`` m around ``hold``.
    hold : Command, optional
        Pose and stiffness to measure at; default the present pose at the present stiffness.
    limits : SafetyLimits, optional
        The safety layer's limits (default the Panda's).

    Returns
    -------
    LoadOffset
        The force (3,) N the spring supplies beyond the model, world frame.
    """
    if hold is None:
        state = backend.state()
        hold = Command(position=state.position, orientation=state.orientation,
                       stiffness=state.stiffness)
    probe = LoadProbe(hold)
    SafetyLayer(backend, limits).run(probe.step, probe.settle_s + probe.periods / probe.frequency
                                     + 2 * backend.control_period)
    if probe.offset is None:
        raise BackendError(f"the load probe did not finish on the {backend.name} backend")
    return probe.offset
