"""Simulation throughput: raw ``mj_step`` vs. the controller in the loop, same model, one run.

Machines are noisy, so the two loops are interleaved and repeated and the
figures that matter are ratios measured in the same run.
"""

from __future__ import annotations

import time
from statistics import median

import mujoco
import numpy as np

import vistiff
from vistiff.command import Command
from vistiff.tasks import Task


def _raw_rate(task: Task, steps: int) -> float:
    """Physics steps/s of bare ``mj_step``, torques held at the initial gravity load.

    Holding the gravity torques keeps the arm (nearly) where the controlled run
    keeps it, so both loops simulate the same contacts and constraint load.
    """
    task.reset()
    m, d = task.model, task.data
    d.ctrl[task.robot.ctrl_slice] = d.qfrc_bias[task.robot.dof_slice]
    step = mujoco.mj_step
    start = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    return steps / (time.perf_counter() - start)


def _controlled_rate(task: Task, steps: int, policy_every: int | None,
                     rng: np.random.Generator) -> float:
    """Physics steps/s of ``task.step`` with a random Command every ``policy_every`` steps."""
    task.reset()
    ctrl = task.controller
    home, quat = ctrl.target
    if policy_every is None:
        start = time.perf_counter()
        task.step(steps)
        return steps / (time.perf_counter() - start)
    n_cmd = steps // policy_every
    offsets = rng.uniform(-0.05, 0.05, size=(n_cmd, 3))
    gains = rng.uniform(0.0, 300.0, size=(n_cmd, 3))  # robosuite variable_kp's kp range
    start = time.perf_counter()
    for i in range(n_cmd):
        ctrl.command(Command(position=home + offsets[i], orientation=quat,
                             stiffness=np.concatenate((gains[i], [50.0, 50.0, 50.0]))))
        task.step(policy_every)
    return n_cmd * policy_every / (time.perf_counter() - start)


def measure(task_name: str = "empty", steps: int = 20_000, timestep: float = 0.001,
            policy_hz: float | None = None, repeats: int = 3, seed: int = 0) -> dict[str, float]:
    """Measure raw and controlled throughput on one task's model.

    Parameters
    ----------
    task_name : str
        Registered task.
    steps : int
        Physics steps per timed loop.
    timestep : float
        Physics step, s (the controller runs at every physics step).
    policy_hz : float, optional
        If given, a new random :class:`~vistiff.Command` is sent at this rate
        (robosuite-style 20 Hz policy); otherwise the target is held.
    repeats : int
        Interleaved repetitions; medians are reported.
    seed : int
        Seed of the task and the random commands.

    Returns
    -------
    dict
        ``raw_steps_per_s``, ``controlled_steps_per_s``, ``ratio`` (controlled /
        raw), ``raw_real_time_factor`` and ``controlled_real_time_factor``
        (simulated s per wall s), plus the settings.
    """
    task = vistiff.make(task_name, seed=seed, timestep=timestep)
    rng = np.random.default_rng(seed)
    policy_every = None if policy_hz is None else max(1, round(1.0 / (policy_hz * timestep)))
    task.step(10)  # compile / warm caches outside the timing
    raw, ctl = [], []
    for _ in range(repeats):
        raw.append(_raw_rate(task, steps))
        ctl.append(_controlled_rate(task, steps, policy_every, rng))
    raw_rate, ctl_rate = median(raw), median(ctl)
    return {
        "task": task_name,
        "timestep_s": timestep,
        "policy_hz": policy_hz,
        "steps": steps,
        "repeats": repeats,
        "nbody": task.model.nbody,
        "ngeom": task.model.ngeom,
        "raw_steps_per_s": raw_rate,
        "controlled_steps_per_s": ctl_rate,
        "ratio": ctl_rate / raw_rate,
        "raw_real_time_factor": raw_rate * timestep,
        "controlled_real_time_factor": ctl_rate * timestep,
    }


#: Scenes the throughput benchmark always measures: the bare robot and the contact-heaviest.
BENCH_TASKS = ("empty", "wipe", "cut")


def bench_tasks() -> list[str]:
    """:data:`BENCH_TASKS` plus the scene with the most geoms, if it is another one."""
    return list(dict.fromkeys([*BENCH_TASKS, busiest_task()]))


def busiest_task() -> str:
    """The registered task whose model has the most geoms (most collision work)."""
    sizes = {name: vistiff.make(name).model.ngeom for name in vistiff.tasks.names()}
    return max(sizes, key=lambda n: (sizes[n], n))
