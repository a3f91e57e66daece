"""`vistiff demo`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from vistiff.cli._app import app, console


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for the figures, metrics.json and report.md.")]
    = Path("vistiff-demo"),
    quick: Annotated[bool, typer.Option(help="Fewer stiffness values, one episode per task.")]
    = False,
    seed: Annotated[int, typer.Option(min=0, help="Random seed.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing OUT (written "
                                                     "beside it, renamed when done).")]
    = False,
) -> None:
    """Stiffness identification and the task suite's scripted experts, with figures.

    1. For each commanded stiffness and axis, a constant force (torque) is
       applied at the TCP while the 1 kHz Cartesian impedance controller holds
       its target; the steady deflection gives the effective stiffness F/Δx.
    2. Every task's scripted expert runs on randomised episodes: success,
       time and contact force.
    """
    from vistiff._staging import staged
    from vistiff.errors import VistiffError
    from vistiff.experiments import output, stiffness_id, suite

    try:
        with staged(out, force) as tmp:
            ident = stiffness_id.run(tmp, quick=quick, seed=seed, write_summary=False)
            tasks_ = suite.run(tmp, episodes=1 if quick else 3, seed=seed,
                               write_summary=False)
            reports = [ident.pop("report"), tasks_.pop("report")]
            output.write_metrics(tmp, {"stiffness_identification": ident,
                                        "task_suite": tasks_})
            output.write_report(tmp, "\n\n".join(reports))
    except VistiffError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None

    table = Table(title="stiffness identification (commanded → measured x / y / z)")
    table.add_column("kind")
    table.add_column("commanded", justify="right")
    table.add_column("measured x / y / z", justify="right")
    for kind, key, unit in (("translational", "N_per_m", "N/m"),
                            ("rotational", "Nm_per_rad", "Nm/rad")):
        block = ident[kind]
        for i, k in enumerate(block[f"commanded_{key}"]):
            measured = " / ".join(f"{block[f'measured_{key}'][a][i]:.1f}" for a in "xyz")
            table.add_row(kind, f"{k:.0f} {unit}", measured)
    console.print(table)
    suite_table = Table(title="task suite: scripted experts")
    for col in ("task", "success", "time to success", "peak force"):
        suite_table.add_column(col, justify="right")
    for name, r in tasks_.items():
        suite_table.add_row(name, f"{100 * r['success_rate']:.0f} %",
                            f"{r['time_to_success_s']:.1f} s", f"{r['peak_force_N']:.1f} N")
    console.print(suite_table)
    worst = max(ident["translational"]["max_relative_error"],
                ident["rotational"]["max_relative_error"])
    console.print(f"worst stiffness error {100 * worst:.2f} %; results in [bold]{out}[/bold] "
                  "(stiffness_id.png, suite.png, metrics.json, report.md)")
