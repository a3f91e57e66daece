"""Experiment ``force``: how well a tutor can hold a force through the robot's impedance
(teleoperation paper §2.3, Fig. 3).

The virtual tutor presses the rigid plate of ``press`` with the robot at a
commanded stiffness of 100, 300 or 1000 N/m, aiming at 10, 15 or 20 N. It feels
the robot force through the device (K_FB) and corrects its hand slowly, as a
person does; its motor noise is the same in every case. The robot force is
K·(x_d − x_a): the same hand tremor gives a force error proportional to K, so
low stiffness makes the force easier to hold — the paper's argument for
letting the tutor command the stiffness.
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np
from rich.progress import Progress

import vistiff
from vistiff.experiments import _output
from vistiff.experiments._films import Films
from vistiff.teach import StiffnessInterface, TeleopLoop, TutorPhase, VirtualTutor

STIFFNESS = (100.0, 300.0, 1000.0)
FORCES = (10.0, 15.0, 20.0)


class ForceSeekingTutor(VirtualTutor):
    """A tutor who, once pressing, nudges the hand until the felt force matches the goal.

    The device renders the robot force F_r (delayed, scaled by K_FB); the tutor
    knows the scale, reads the pressing force −F_r,z and integrates its error
    with gain ``correction`` m/(N s) along z.
    """

    def __init__(self, *args, goal_force: float, correction: float = 0.002,
                 **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.goal_force, self.correction = goal_force, correction
        self._offset = 0.0

    def reset(self, start_pos: np.ndarray) -> None:
        super().reset(start_pos)
        self._offset = 0.0

    def intended_state(self, t: float) -> tuple[np.ndarray, float, float]:
        pos, k, yaw = super().intended_state(t)
        return pos + [0.0, 0.0, self._offset], k, yaw

    def read(self, t: float, dt: float):
        if t >= self.cycle_starts[0] + sum(p.duration for p in self.phases[:2]):
            pressing = -self._felt[2]  # F_r points down into the plate while pressing
            self._offset += dt * self.correction * (pressing - self.goal_force)
        return super().read(t, dt)


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Run the 3 × 3 force-holding study; write ``force.png``, ``metrics.json``, ``report.md``
    (``video``: an MP4 of the middle reference force at each stiffness)."""
    out = _output.prepare(out)
    films = Films(out, video)
    hold = 3.0 if quick else 6.0
    results = []
    traces = {}
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("force: holding", total=len(STIFFNESS) * len(FORCES))
        for k in STIFFNESS:
            for f in FORCES:
                task = vistiff.make("press", seed=seed, force=f)
                plate = task.data.mocap_pos[0].copy()
                iface = StiffnessInterface(k_min=(k, k, k, 0, 0, 0), k_max=(k, k, k, 0, 0, 0),
                                           offset=(0, 0, 0, 200.0, 200.0, 200.0))
                phases = [TutorPhase(plate + [0.0, 0.0, 0.03], 1.5, k),
                          TutorPhase(plate - [0.0, 0.0, f / k], 2.0, k),
                          TutorPhase(plate - [0.0, 0.0, f / k], hold + 1.0, k)]
                tutor = ForceSeekingTutor(phases, iface, np.random.default_rng(seed),
                                          goal_force=f, position_noise=0.001,
                                          channel_noise=0.0)
                forces: list[float] = []
                times: list[float] = []

                def on_tick(t, forces=forces, times=times):
                    if int(round(t.time / t.timestep)) % 10 == 0:
                        forces.append(t.robot.wrench()[2])
                        times.append(t.time)

                with (films.film(task, f"hold_{f:.0f}N_{k:.0f}N_per_m",
                                f"holding {f:.0f} N at {k:.0f} N/m") if f == FORCES[1]
                      else nullcontext()):
                    TeleopLoop(task, tutor, iface).run(3.5 + hold + 1.0, on_tick=on_tick)
                arr, tt = np.asarray(forces), np.asarray(times)
                window = tt >= tt[-1] - hold
                err = arr[window] - f
                results.append({"stiffness": k, "force": f, "error_mean_N": float(err.mean()),
                                "error_std_N": float(err.std())})
                traces[(k, f)] = (tt, arr)
                progress.advance(bar)
    grows = all(
        all(a["error_std_N"] < b["error_std_N"]
            for a, b in zip(rows, rows[1:], strict=False))
        for rows in ([r for r in results if r["force"] == f] for f in FORCES)
    )
    metrics = {"results": results, "std_grows_with_stiffness": grows, "hold_s": hold,
               "seed": seed, "quick": quick}
    _figure(out / "force.png", results, traces)
    if films.write(show_progress):
        metrics["videos"] = films.metrics()
    _output.write_metrics(out, metrics)
    lines = ["# Force production through the impedance (paper §2.3, Fig. 3)", "",
             "| stiffness (N/m) | reference (N) | error mean (N) | error std (N) |",
             "|---|---|---|---|"]
    lines += [f"| {r['stiffness']:.0f} | {r['force']:.0f} | {r['error_mean_N']:+.2f} | "
              f"{r['error_std_N']:.2f} |" for r in results]
    lines += ["", f"Error std grows with stiffness for every reference force: **{grows}**.",
              "", "![force](force.png)"]
    _output.write_report(out, "\n".join(lines) + films.report())
    return metrics


def _figure(path: Path, results: list[dict], traces: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for (k, f), (t, force) in traces.items():
        if f == FORCES[1]:
            a.plot(t, force, label=f"{k:.0f} N/m")
    a.axhline(FORCES[1], color="0.5", lw=0.8)
    a.set_xlabel("time [s]")
    a.set_ylabel("normal force [N]")
    a.set_title(f"holding {FORCES[1]:.0f} N")
    a.legend()
    width = 0.25
    for i, f in enumerate(FORCES):
        rows = [r for r in results if r["force"] == f]
        x = np.arange(len(rows)) + (i - 1) * width
        b.bar(x, [r["error_std_N"] for r in rows], width, label=f"{f:.0f} N")
    b.set_xticks(range(len(STIFFNESS)), [f"{k:.0f} N/m" for k in STIFFNESS])
    b.set_ylabel("force error std [N]")
    b.set_title("force error vs commanded stiffness (cf. Fig. 3)")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
