"""`vistiff bench sim` and `vistiff robot check`."""

from __future__ import annotations

import json
from typing import Annotated

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from vistiff.cli._app import bench_app, console, robot_app


@bench_app.command("sim")
def bench_sim(
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
    = False,
    steps: Annotated[int, typer.Option(min=100, help="Physics steps per timed loop.")] = 20_000,
    repeats: Annotated[int, typer.Option(min=1, help="Interleaved repetitions.")] = 5,
) -> None:
    """Throughput: raw mj_step vs. the controller in the loop, and the robosuite-style setting.

    Rows: the empty scene, the contact-heavy wipe and cut scenes and the scene
    with the most geoms at 1 kHz with the target held; and the empty scene at a
    2 ms step with a random Command at 20 Hz (robosuite Lift's physics and
    control rates).
    """
    from vistiff.experiments import throughput

    runs = [throughput.measure(name, steps, repeats=repeats) for name in throughput.bench_tasks()]
    runs.append(throughput.measure("empty", steps, timestep=0.002, policy_hz=20.0,
                                   repeats=repeats))
    if json_out:
        typer.echo(json.dumps(runs, indent=2))
        return
    table = Table(title="simulation throughput (physics steps/s; controller at every step)")
    for col in ("task", "step", "policy", "raw mj_step", "controlled", "ratio", "real-time ×"):
        table.add_column(col, justify="right")
    for r in runs:
        table.add_row(
            r["task"], f"{1000 * r['timestep_s']:.0f} ms",
            "held" if r["policy_hz"] is None else f"{r['policy_hz']:.0f} Hz",
            f"{r['raw_steps_per_s']:,.0f}", f"{r['controlled_steps_per_s']:,.0f}",
            f"{r['ratio']:.2f}", f"{r['controlled_real_time_factor']:.0f}",
        )
    console.print(table)


@robot_app.command("check")
def robot_check(
    backend: Annotated[str, typer.Option(help="sim, franky or panda-py.")] = "franky",
    host: Annotated[str | None, typer.Option(help="Robot address (franky, panda-py).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Connection, control mode, TCP pose and joint state; takes no control, moves nothing.

    Exits 1 with the reason when the robot cannot be reached or read within 10 s.
    """
    from vistiff.backends.factory import BACKENDS
    from vistiff.errors import VistiffError

    if backend not in BACKENDS:
        console.print(f"[red]unknown backend {backend!r}[/red]; choose one of: "
                      + ", ".join(BACKENDS))
        raise typer.Exit(2)
    try:
        info = _robot_info(backend, host)
    except (VistiffError, ImportError, OSError) as exc:
        console.print(f"[red]robot check failed:[/red] {escape(str(exc))}")
        raise typer.Exit(1) from None
    if json_out:
        typer.echo(json.dumps(info, indent=2))
        return
    for key in ("connection", "robot_mode", "control_signal", "errors"):
        console.print(f"{key:>14}: {escape(str(info[key]))}")
    for key in ("position", "orientation", "q", "dq"):
        console.print(f"{key:>14}: {np.round(info[key], 4).tolist()}")


def _robot_info(backend: str, host: str | None) -> dict:
    """What ``robot check`` prints, from the sim or (read-only) from a robot."""
    from vistiff.errors import InvalidArgumentError

    if backend == "sim":
        from vistiff.backends.sim import SimBackend

        with SimBackend("empty") as robot:
            s = robot.state()
        return {"connection": "simulation (vistiff task 'empty')", "robot_mode": "simulated",
                "control_signal": "vistiff Cartesian impedance (torques)", "errors": "[]",
                "position": s.position.tolist(), "orientation": s.orientation.tolist(),
                "q": s.q.tolist(), "dq": s.dq.tolist(), "time": s.time}
    if not host:
        raise InvalidArgumentError(f"backend {backend!r} needs --host, the robot's address")
    if backend == "franky":
        from vistiff.backends.franky import check

        return check(host, timeout=5.0)
    from vistiff.backends.pandapy import check as check_pandapy

    return check_pandapy(host, timeout=5.0)
