"""Force metrics that measure compliance, as pure functions of per-sample traces.

The episode meter of a task (``peak_force``, ``mean_force``) averages the F/T force over the
whole episode, so it counts loads no compliance can change: a held cube's weight, the
force a push or a wipe needs. The metrics here separate them (definitions and formulas in
``docs/hrl.md``, *Force metrics that measure compliance*):

* **impact force**: the peak F/T force within :data:`IMPACT_WINDOW_S` of each contact
  onset (:func:`impact_forces`);
* **unintended contact**: the force through every robot contact other than the tool on the
  task's object (:func:`unintended_summary`);
* **object force beyond need**: lift with the held cube's weight removed, push and wipe
  above the force their success requires (:func:`excess_forces`);
* the same while a disturbance acts (:func:`window_metrics`).

:class:`ForceProbe` samples the traces at the task's logic rate (100 Hz) while an episode
runs; the F/T peak of each sample is the maximum over its physics steps (1 kHz), read from
the task's meter (:meth:`vistiff.tasks.physics.Physics.take_peak_force`), so no impact
between two samples goes unseen. Everything else is read at the sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from vistiff.tasks.base import Task
from vistiff.tasks.wipe import Wipe

#: Length of the window after a contact onset in which the impact force is the peak, s.
IMPACT_WINDOW_S = 0.05
#: F/T force at which a contact starts, N (the sEMG paper's contact test, |F| ≥ 5 N).
ONSET_N = 5.0
#: F/T force below which a contact has ended and the next rise is a new onset, N.
RELEASE_N = 1.0
#: Length of the window after a disturbance's onset over which its forces are measured, s.
DISTURBANCE_WINDOW_S = 1.0
#: The keys of :func:`episode_metrics`.
METRIC_KEYS = ("impact_force", "impacts", "peak_unintended_force", "mean_unintended_force",
               "unintended_contact_time", "peak_excess_force", "mean_excess_force")


@dataclass(frozen=True)
class ForceTrace:
    """Per-sample forces of one episode, every ``dt`` s (S samples).

    Attributes
    ----------
    dt : float
        Sample period, s (the task's logic period, 0.01 s).
    time : (S,) float
        Simulated time of each sample, s.
    ft_peak : (S,) float
        Peak F/T force magnitude over the physics steps since the previous sample, N.
    ft : (S, 3) float
        F/T force at the sample (what the environment exerts on the tool), world frame, N.
    tool_object : (S,) float
        Sum of the contact force magnitudes between the tool and the task's object, N.
    unintended : (S,) float
        Sum of the contact force magnitudes of every other robot contact, N.
    touching : (S,) bool
        The tool touches the object.
    held : (S,) bool
        The object touches the tool and nothing but the robot (lifted clear of the table).
    """

    dt: float
    time: np.ndarray
    ft_peak: np.ndarray
    ft: np.ndarray
    tool_object: np.ndarray
    unintended: np.ndarray
    touching: np.ndarray
    held: np.ndarray

    def __len__(self) -> int:
        return int(self.ft_peak.shape[0])

    def window(self, start: int, stop: int) -> ForceTrace:
        """The samples ``start:stop`` as a trace of their own."""
        cut = slice(start, stop)
        return ForceTrace(self.dt, self.time[cut], self.ft_peak[cut], self.ft[cut],
                          self.tool_object[cut], self.unintended[cut], self.touching[cut],
                          self.held[cut])


@dataclass(frozen=True)
class ObjectNeed:
    """The object force a task needs, which the excess-force metric leaves out.

    Attributes
    ----------
    kind : {"weight", "above", "none"}
        ``weight``: remove ``force`` N of weight (downwards) from the F/T force while the
        object is held; ``above``: count what ``signal`` exceeds ``force`` N by;
        ``none``: the task states no needed force (the metric is NaN).
    force : float
        The weight or the least force that succeeds, N.
    signal : {"ft", "ft_z", "tool_object"}
        What is compared: the F/T force vector, its upward component (a surface's
        normal reaction on the tool), or the tool-object contact force.
    """

    kind: Literal["weight", "above", "none"]
    force: float = 0.0
    signal: Literal["ft", "ft_z", "tool_object"] = "ft"


# ---------------------------------------------------------------- pure metrics
def contact_onsets(ft_peak: np.ndarray, onset: float = ONSET_N,
                   release: float = RELEASE_N, armed: bool = True) -> np.ndarray:
    """Indices (k,) of the samples at which a contact starts.

    A contact starts where the F/T force reaches ``onset`` N while the probe is armed; it
    is armed at the start (unless ``armed`` is False: a contact is under way) and again
    once the force falls below ``release`` N, so a force hovering around ``onset`` is one
    contact, not many.
    """
    out = []
    for i, f in enumerate(np.asarray(ft_peak, dtype=np.float64)):
        if armed and f >= onset:
            out.append(i)
            armed = False
        elif not armed and f < release:
            armed = True
    return np.array(out, dtype=int)


def armed_after(ft_peak: np.ndarray, onset: float = ONSET_N,
                release: float = RELEASE_N) -> bool:
    """Whether the probe is armed after the samples ``ft_peak`` (N): no contact under way."""
    f = np.asarray(ft_peak, dtype=np.float64)
    onsets = contact_onsets(f, onset, release)
    return onsets.size == 0 or bool((f[onsets[-1]:] < release).any())


def impact_forces(ft_peak: np.ndarray, dt: float, window: float = IMPACT_WINDOW_S,
                  onset: float = ONSET_N, release: float = RELEASE_N,
                  armed: bool = True) -> np.ndarray:
    """The impact force (N) of each contact onset, shape (k,).

    ``max(ft_peak[i : i + n])`` with ``n = round(window / dt)`` samples for each onset
    ``i`` of :func:`contact_onsets`: the peak F/T force from the onset's sample to
    ``window`` s after its start.
    """
    f = np.asarray(ft_peak, dtype=np.float64)
    n = max(1, round(window / dt))
    return np.array([f[i:i + n].max() for i in contact_onsets(f, onset, release, armed)])


def unintended_summary(unintended: np.ndarray, dt: float) -> dict[str, float]:
    """``peak_unintended_force`` and ``mean_unintended_force`` (N, over all samples) and
    ``unintended_contact_time`` (s with any unintended contact force)."""
    u = np.asarray(unintended, dtype=np.float64)
    if u.size == 0:
        return {"peak_unintended_force": 0.0, "mean_unintended_force": 0.0,
                "unintended_contact_time": 0.0}
    return {"peak_unintended_force": float(u.max()), "mean_unintended_force": float(u.mean()),
            "unintended_contact_time": float(np.count_nonzero(u > 0.0) * dt)}


def excess_forces(trace: ForceTrace, need: ObjectNeed) -> np.ndarray:
    """Object force beyond what the task needs (N) at each sample the tool touches it, (m,).

    ``weight``: ``|f_ft + held · w ẑ|`` (the F/T force with the held object's weight w
    removed; it hangs as −w ẑ); ``above``: ``max(0, s − F_need)`` for the chosen signal s.
    Empty for ``none`` or where the tool never touches the object.
    """
    on = np.asarray(trace.touching, dtype=bool)
    if need.kind == "none" or not on.any():
        return np.zeros(0)
    if need.kind == "weight":
        f = np.array(trace.ft[on], dtype=np.float64)
        f[:, 2] += np.where(trace.held[on], need.force, 0.0)
        return np.linalg.norm(f, axis=1)
    signal = {"ft": np.linalg.norm(trace.ft, axis=1), "ft_z": trace.ft[:, 2],
              "tool_object": trace.tool_object}[need.signal][on]
    return np.maximum(0.0, signal - need.force)


def excess_summary(trace: ForceTrace, need: ObjectNeed) -> dict[str, float]:
    """``peak_excess_force`` and ``mean_excess_force`` (N, over the samples the tool
    touches the object); NaN where the task states no need or the tool never touches it."""
    e = excess_forces(trace, need)
    if e.size == 0:
        return {"peak_excess_force": float("nan"), "mean_excess_force": float("nan")}
    return {"peak_excess_force": float(e.max()), "mean_excess_force": float(e.mean())}


def episode_metrics(trace: ForceTrace, need: ObjectNeed, armed: bool = True
                    ) -> dict[str, float]:
    """The compliance metrics of one trace: ``impact_force`` (the largest impact, N; 0
    without a contact onset), ``impacts`` (onsets), the unintended-contact and the
    excess-force summaries; ``armed`` False: the trace starts inside a contact."""
    hits = impact_forces(trace.ft_peak, trace.dt, armed=armed)
    return {"impact_force": float(hits.max()) if hits.size else 0.0,
            "impacts": int(hits.size),
            **unintended_summary(trace.unintended, trace.dt),
            **excess_summary(trace, need)}


def window_metrics(trace: ForceTrace, need: ObjectNeed, onset_time: float | None,
                   length: float = DISTURBANCE_WINDOW_S) -> dict[str, float]:
    """The metrics while a disturbance acts: from the first sample at or after
    ``onset_time`` (s) for ``length`` s, prefixed ``disturbed_``.

    ``disturbed_peak_force`` and ``disturbed_mean_force`` (N, F/T: the peak over physics
    steps and the mean of the samples) join :func:`episode_metrics`' keys; NaN for all of
    them without a disturbance (``onset_time`` None).
    """
    keys = ("peak_force", "mean_force", *METRIC_KEYS)
    start = (None if onset_time is None else
             int(np.searchsorted(trace.time, onset_time - 1e-9)))
    if start is None or start >= len(trace):
        return {f"disturbed_{k}": float("nan") for k in keys}
    w = trace.window(start, start + max(1, round(length / trace.dt)))
    # A contact under way when the disturbance starts is no impact of the disturbance.
    out = {"peak_force": float(w.ft_peak.max()),
           "mean_force": float(np.linalg.norm(w.ft, axis=1).mean()),
           **episode_metrics(w, need, armed=armed_after(trace.ft_peak[:start]))}
    return {f"disturbed_{k}": float(v) for k, v in out.items()}


# ---------------------------------------------------------------- what each task needs
def object_need(task: Task) -> ObjectNeed:
    """The object force ``task`` needs (see :class:`ObjectNeed`).

    * lift: the cube's weight m·g while held;
    * push: Coulomb friction μ·m·g to slide the block, μ the larger of the block's and
      the table's sliding friction (MuJoCo's default contact mixing);
    * wipe: the bottom of the force band that wipes a marker (2 N), on the surface's
      normal reaction;
    * door and any other task: none stated.
    """
    m = task.model
    g = float(np.linalg.norm(m.opt.gravity))
    if task.name == "lift":
        return ObjectNeed("weight", float(m.body_subtreemass[m.body("cube").id]) * g, "ft")
    if task.name == "push":
        mu = max(float(m.geom_friction[m.geom("block").id, 0]),
                 float(m.geom_friction[m.geom("table").id, 0]))
        return ObjectNeed("above", mu * float(m.body_subtreemass[m.body("block").id]) * g,
                          "tool_object")
    if isinstance(task, Wipe):
        return ObjectNeed("above", float(task.force_band[0]), "ft_z")
    return ObjectNeed("none")


# ---------------------------------------------------------------- sampling
class ForceProbe:
    """Samples a task's forces into a :class:`ForceTrace`, one sample per :meth:`sample`.

    Call :meth:`start` after each reset and :meth:`sample` after each logic period (the
    evaluation does it from the primitives' drive). Per sample it reads the F/T sensor,
    the meter's peak since the last sample, and splits the robot's contacts with
    ``mj_contactForce`` into the tool on the object and everything else; the geom masks
    are built once, the contact list is filtered with them as arrays, and only robot
    contacts are resolved.

    Parameters
    ----------
    task : Task
        The task to watch.
    """

    def __init__(self, task: Task) -> None:
        self.task = task
        m, robot = task.model, task.robot
        body = m.geom_bodyid
        objects = {m.body(b).id for b in task.object_bodies}
        self._robot = np.array([robot.owns_body(int(b)) for b in body], dtype=bool)
        self._tool = np.isin(body, robot.load_bodies)
        self._object = np.isin(body, list(objects))
        self.dt = task.logic_every * task.timestep
        self._f6 = np.zeros(6)
        self.start()

    def start(self) -> None:
        """Forget the samples (call after ``task.reset``)."""
        self.task.physics.take_peak_force()
        self._rows: list[tuple[float, ...]] = []

    def _contacts(self) -> tuple[float, float, bool, bool]:
        """Tool-object and other robot contact force (N), touching, held."""
        m, d = self.task.model, self.task.data
        if d.ncon == 0:
            return 0.0, 0.0, False, False
        g = d.contact.geom[:d.ncon]
        robot = self._robot[g]
        obj = self._object[g]
        on_robot = robot[:, 0] ^ robot[:, 1]  # robot with something else, not self-contact
        intended = ((self._tool[g[:, 0]] & obj[:, 1]) | (self._tool[g[:, 1]] & obj[:, 0]))
        elsewhere = (obj[:, 0] | obj[:, 1]) & ~(robot[:, 0] | robot[:, 1])
        mine = unintended = 0.0
        for i in np.flatnonzero(on_robot):
            mujoco.mj_contactForce(m, d, int(i), self._f6)
            f = float(np.linalg.norm(self._f6[:3]))
            if intended[i]:
                mine += f
            else:
                unintended += f
        touching = bool(intended.any())
        return mine, unintended, touching, touching and not bool(elsewhere.any())

    def sample(self) -> None:
        """Record one sample of the present state."""
        mine, other, touching, held = self._contacts()
        f = self.task.robot.wrench()
        self._rows.append((self.task.time, self.task.physics.take_peak_force(),
                           f[0], f[1], f[2], mine, other, touching, held))

    def trace(self) -> ForceTrace:
        """The samples since :meth:`start`."""
        a = np.array(self._rows, dtype=np.float64).reshape(-1, 9)
        return ForceTrace(self.dt, a[:, 0], a[:, 1], a[:, 2:5], a[:, 5], a[:, 6],
                          a[:, 7] > 0.5, a[:, 8] > 0.5)
