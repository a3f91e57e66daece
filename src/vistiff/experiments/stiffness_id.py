"""Stiffness identification: push the TCP, measure the deflection, compare with the command.

This is ``vistiff demo``: for each commanded stiffness and axis, a constant
force (or torque) is applied at the TCP through ``xfrc_applied`` while the
controller holds its target; the steady-state deflection gives the effective
stiffness k = F / Δx, which should equal the commanded one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import vistiff
from vistiff._progress import progress as progress_bar
from vistiff.experiments import output
from vistiff.tasks import Task
from vistiff.tasks.mismatch import DEFAULT, PlantMismatch
from vistiff.tasks.perturb import push_tcp, release

AXES = ("x", "y", "z")


def measure_deflection(task: Task, force: np.ndarray, torque: np.ndarray | None = None,
                       seconds: float = 3.0, average: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Push the TCP with a constant wrench and return the steady deflection.

    Parameters
    ----------
    task : Task
        A task whose controller holds a target.
    force, torque : array_like, shape (3,)
        Wrench applied at the TCP (N, Nm), world frame.
    seconds : float
        How long to push, s.
    average : float
        Averaging window at the end, s.

    Returns
    -------
    dpos : ndarray, shape (3,)
        Mean TCP position minus target, m.
    drot : ndarray, shape (3,)
        Mean rotation vector from target to TCP orientation, rad, world frame.
    """
    steps = int(round(seconds / task.timestep))
    tail = max(1, int(round(average / task.timestep)))
    target_pos, target_quat = task.controller.target
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, target_quat)
    rot = rot.reshape(3, 3)
    local = np.empty(3)
    dpos, drot = np.zeros(3), np.zeros(3)
    for i in range(steps):
        push_tcp(task, force, torque)
        task.step()
        if i >= steps - tail:
            pos, quat = task.robot.tcp_pose()
            mujoco.mju_subQuat(local, quat, target_quat)
            dpos += pos - target_pos
            drot += rot @ local
    release(task)
    return dpos / tail, drot / tail


#: One mismatch at a time, then the default set (see :mod:`vistiff.tasks.mismatch`).
MISMATCHES: dict[str, PlantMismatch | None] = {
    "none": None,
    "link masses +10 %": PlantMismatch(mass_scale=1.1),
    "payload 0.5 kg": PlantMismatch(payload_kg=0.5),
    "joint friction 0.3 Nm": PlantMismatch(joint_friction_nm=0.3),
    "latency 1 ms": PlantMismatch(latency_steps=1),
    "latency 2 ms": PlantMismatch(latency_steps=2),
    "F/T noise 0.5 N": PlantMismatch(ft_noise_n=0.5),
    "F/T bias 1 N": PlantMismatch(ft_bias_n=1.0),
    "default set": DEFAULT,
}


def _tail_mean(task: Task, steps: int, tail: int, force: np.ndarray,
               axis: int) -> tuple[float, float]:
    """Step ``steps`` pushing ``force``; mean TCP coordinate and F/T force on ``axis``."""
    pos = read = 0.0
    for i in range(steps):
        push_tcp(task, force)
        task.step()
        if i >= steps - tail:
            pos += float(task.robot.tcp_pose()[0][axis])
            read += float(task.robot.wrench()[axis])
    return pos / tail, read / tail


def identify_under_mismatch(k: float = 1000.0, seed: int = 0, seconds: float = 3.0,
                            labels: tuple[str, ...] | None = None
                            ) -> dict[str, dict[str, float]]:
    """Identify a commanded translational stiffness on a mismatched plant.

    For each entry of :data:`MISMATCHES` and axis: settle 1 s, push 1.5 cm worth of
    force at the TCP for ``seconds``, and take k = F/Δx with F the mean F/T reading
    (as a lab would, bias and noise included) and Δx the displacement from the rest
    pose before the push (a gravity sag cancels out).

    ``labels`` picks entries of :data:`MISMATCHES` (default: all).

    Returns
    -------
    dict
        Per mismatch: ``k_x``, ``k_y``, ``k_z`` (N/m) and ``max_relative_error``.
    """
    table: dict[str, dict[str, float]] = {}
    for label in labels or tuple(MISMATCHES):
        plant = MISMATCHES[label]
        task = vistiff.make("empty", seed=seed, plant=plant,
                            controller={"stiffness_filter": 1.0, "target_filter": 1.0})
        row: dict[str, float] = {}
        for axis, name in enumerate(AXES):
            task.reset()
            task.controller.set_stiffness([k] * 3 + [50.0] * 3)
            tail = int(round(0.3 / task.timestep))
            rest, _ = _tail_mean(task, int(round(1.0 / task.timestep)), tail, np.zeros(3), axis)
            push = np.zeros(3)
            push[axis] = 0.015 * k
            pos, read = _tail_mean(task, int(round(seconds / task.timestep)), tail, push, axis)
            release(task)
            row[f"k_{name}"] = read / (pos - rest)
        row["max_relative_error"] = max(abs(row[f"k_{a}"] - k) / k for a in AXES)
        table[label] = row
    return table


@dataclass
class Sweep:
    """Commanded and measured stiffness per axis for one kind (translation or rotation)."""

    commanded: list[float]
    measured: dict[str, list[float]]

    def relative_errors(self) -> np.ndarray:
        """|measured − commanded| / commanded, shape (len(commanded), 3)."""
        k = np.asarray(self.commanded)[:, None]
        m = np.column_stack([self.measured[a] for a in AXES])
        return np.abs(m - k) / k


def run(out: Path | str = "vistiff-demo", quick: bool = False, seed: int = 0,
        show_progress: bool = True, write_summary: bool = True) -> dict:
    """Run the identification sweep and write figure, metrics.json and report.md to ``out``.

    Parameters
    ----------
    out : path
        Output folder (created).
    quick : bool
        Fewer stiffness values (a few seconds in all).
    seed : int
        Task seed.
    show_progress : bool
        Show a rich progress bar.
    write_summary : bool
        Write ``metrics.json`` and ``report.md`` (the figure is always written);
        False when a caller combines several experiments into one summary.

    Returns
    -------
    dict
        The metrics; ``metrics["report"]`` holds the Markdown section.
    """
    out = output.prepare(out)
    k_trans = [200.0, 1000.0, 3000.0] if quick else [100.0, 250.0, 500.0, 1000.0, 2000.0, 3000.0]
    k_rot = [20.0, 100.0] if quick else [10.0, 25.0, 50.0, 100.0, 200.0]
    seconds = 3.0  # the slowest (200 N/m) axis needs ~2.5 s to settle within 1 %
    task = vistiff.make("empty", seed=seed,
                        controller={"stiffness_filter": 1.0, "target_filter": 1.0})
    trans = Sweep(k_trans, {a: [] for a in AXES})
    rot = Sweep(k_rot, {a: [] for a in AXES})
    total = 3 * (len(k_trans) + len(k_rot))
    with progress_bar(show_progress) as progress:
        bar = progress.add_task("identifying stiffness", total=total)
        for sweep, rotational in ((trans, False), (rot, True)):
            for k in sweep.commanded:
                for axis, name in enumerate(AXES):
                    task.reset()
                    stiff = [1000.0] * 3 + [k] * 3 if rotational else [k] * 3 + [50.0] * 3
                    task.controller.set_stiffness(stiff)
                    push = np.zeros(3)
                    # 1.5 cm or 0.02 rad expected: large enough to measure, small enough to
                    # stay clear of the wrist's 12 Nm torque limit.
                    push[axis] = 0.02 * k if rotational else 0.015 * k
                    if rotational:
                        _, d = measure_deflection(task, np.zeros(3), push, seconds)
                    else:
                        d, _ = measure_deflection(task, push, None, seconds)
                    sweep.measured[name].append(float(push[axis] / d[axis]))
                    progress.advance(bar)

    metrics = {
        "translational": {"commanded_N_per_m": trans.commanded, "measured_N_per_m": trans.measured,
                          "max_relative_error": float(trans.relative_errors().max())},
        "rotational": {"commanded_Nm_per_rad": rot.commanded, "measured_Nm_per_rad": rot.measured,
                       "max_relative_error": float(rot.relative_errors().max())},
        # Quick: no mismatch against the default set only (the full table takes ~10 s).
        "mismatch": {"commanded_N_per_m": 1000.0, "identified": identify_under_mismatch(
            1000.0, seed, labels=("none", "default set") if quick else None)},
        "quick": quick, "seed": seed, "timestep_s": task.timestep,
        "vistiff_version": vistiff.__version__,
    }
    _plot(out / "stiffness_id.png", trans, rot)
    report = _report(metrics, trans, rot)
    if write_summary:
        output.write_metrics(out, metrics)
        output.write_report(out, report)
    return {**metrics, "report": report}


def _plot(path: Path, trans: Sweep, rot: Sweep) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    for ax, sweep, unit, title, law in ((axes[0], trans, "N/m", "translational", "F/Δx"),
                                        (axes[1], rot, "Nm/rad", "rotational", "τ/Δθ")):
        k = np.asarray(sweep.commanded)
        ax.plot(k, k, color="0.6", lw=1, label="commanded = measured")
        ax.fill_between(k, 0.95 * k, 1.05 * k, color="0.85", label="±5 %")
        for name, marker in zip(AXES, "os^", strict=True):
            ax.plot(k, sweep.measured[name], marker, ms=7, mfc="none", label=f"axis {name}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        # Log axes over one decade label every minor tick and the labels collide: label
        # the commanded values only.
        ax.set_xticks(k, [f"{v:g}" for v in k], minor=False)
        ax.set_yticks(k, [f"{v:g}" for v in k], minor=False)
        ax.minorticks_off()
        ax.set_xlabel(f"commanded stiffness [{unit}]")
        ax.set_ylabel(f"measured stiffness {law} [{unit}]")
        ax.set_title(f"{title}: worst error {100 * sweep.relative_errors().max():.2f} %")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Franka Panda (MuJoCo, 1 kHz Cartesian impedance): stiffness identification")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _report(metrics: dict, trans: Sweep, rot: Sweep) -> str:
    lines = [
        "# Stiffness identification",
        "",
        "A constant force (torque) was applied at the TCP while the controller held its target;",
        "the steady deflection gives the effective stiffness F/Δx per axis.",
        "",
        f"- translational: worst relative error "
        f"{100 * metrics['translational']['max_relative_error']:.2f} %",
        f"- rotational: worst relative error "
        f"{100 * metrics['rotational']['max_relative_error']:.2f} %",
        "",
        "| kind | commanded | measured x | measured y | measured z |",
        "|---|---|---|---|---|",
    ]
    for kind, sweep in (("N/m", trans), ("Nm/rad", rot)):
        for i, k in enumerate(sweep.commanded):
            row = " | ".join(f"{sweep.measured[a][i]:.1f}" for a in AXES)
            lines.append(f"| {kind} | {k:.0f} | {row} |")
    lines += ["", "## Under plant mismatch", "",
              "k = 1000 N/m commanded; the plant perturbed, the controller nominal; k from",
              "the F/T reading over the displacement from the rest pose",
              "(see `vistiff.tasks.mismatch`).",
              "", "| mismatch | k_x | k_y | k_z | worst error |", "|---|---|---|---|---|"]
    for label, row in metrics["mismatch"]["identified"].items():
        ks = " | ".join(f"{row[f'k_{a}']:.1f}" for a in AXES)
        lines.append(f"| {label} | {ks} | {100 * row['max_relative_error']:.2f} % |")
    lines += ["", "![stiffness identification](stiffness_id.png)"]
    return "\n".join(lines)
