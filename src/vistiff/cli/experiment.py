"""`vistiff experiment`: the papers' experiments."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from vistiff.cli._app import WorkersOption, _check_workers, _ray_or_exit, _rl_or_exit, app, console
from vistiff.errors import VistiffError

EXPERIMENTS = ("groove", "screw", "force", "cut", "hrl")


@app.command()
def experiment(
    name: Annotated[str, typer.Argument(help=f"Experiment: {', '.join(EXPERIMENTS)}.")],
    out: Annotated[Path, typer.Option(help="Folder for figures, metrics.json and report.md.")]
    = Path("vistiff-experiment"),
    quick: Annotated[bool, typer.Option(help="Fewer demonstrations: a quick look.")] = False,
    seed: Annotated[int, typer.Option(min=0, help="Random seed.")] = 0,
    tasks: Annotated[str, typer.Option(help="hrl: comma-separated tasks.")]
    = "lift,door,push,wipe",
    seeds: Annotated[int, typer.Option(min=1, help="hrl: seeds per task and method.")] = 3,
    steps: Annotated[int | None, typer.Option(min=1, help="hrl: atomic steps per run "
                                                         "(default 200000; quick 900).")]
    = None,
    minutes: Annotated[float | None, typer.Option(help="hrl: wall-clock limit per run.")]
    = None,
    workers: WorkersOption = None,
    recipe: Annotated[str, typer.Option(
        metavar="NAME|FILE",
        help="hrl: how every run learns: a recipe (`vistiff recipes`) or a TOML file; "
             "each arm's method and stiffness go over it. maple and vistiff, the earlier "
             "names, are maple-reward-cpu and oracle-bootstrapped-20.")] = "maple",
    ray: Annotated[str | None, typer.Option(
        help="hrl: train the task x method x seed grid as Ray Tune trials: 'local' (Ray on "
             "this machine), 'auto' (the cluster this machine is in) or the head's "
             "HOST:PORT; results and checkpoints under OUT/ray (needs "
             "vistiff\\[distributed]).")] = None,
    video: Annotated[bool, typer.Option(
        "--video", help="Also write MP4s of the key rollouts (demonstration, reproduction, "
        "perturbation trials; hrl: an evaluation episode per task and method) next to the "
        "figures, linked from report.md (needs vistiff\\[video]).")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace an existing OUT (groove, screw, force, cut: each run writes "
        "into a staging folder beside OUT and renames it when done).")] = False,
    demos: Annotated[Path | None, typer.Option(
        help="cut: learn from these recorded demonstrations (e.g. `vistiff teach cut "
             "--stiffness emg`) instead of the simulated teacher.")] = None,
) -> None:
    """Run one of the papers' experiments end to end.

    groove: a simulated teacher following the paper's instructed strategy (from
    what it sees and feels) teaches slide-in-the-groove by teleoperation with a
    stiffness channel; periodic DMPs learn motion and stiffness online (RLS); the
    robot reproduces it at periods 6/10/18 s with a stop; a push in the air, a
    displaced insertion and a displaced base while sliding score the paper's three
    reasons, for the learned, the variability-based and a sweep of constant
    stiffnesses.

    screw: the instructed teacher drives a self-tapping screw, its stiffness
    channel setting the rotational stiffness about the tool axis; a periodic DMP
    learns the ratchet cycle and drives the screw alone (paper Figs. 10-11); the
    learned stiffness, the paper's schedule and constant ones on misaligned slots
    (seating, depth, withdrawal), and an ablation of the seating stiffness.

    force: the reactive teacher (tremor, signal-dependent noise) holds 10/15/20 N on a
    rigid plate at 100/300/1000 N/m with force feedback, over independent trials; the
    report gives the measured trend of the force error with stiffness (paper Fig. 3).

    cut: sEMG paper: an instructed tutor wearing synthetic sEMG sensors teaches
    cutting on a board, its co-contraction setting the stiffness; the dual-stage
    GMM/GMR model cuts unseen bars alone, scored on an obstacle in free motion, the
    cut, its forces and the plunge against a sweep of constant stiffnesses and the
    paper's 300 N/m.

    hrl: HRL paper: hybrid SAC over impedance primitives (stiffness in the action,
    coupled affordance, adaptive stiffness) against MAPLE's static-stiffness
    primitives on lift, door, push and wipe: learning curves, success, contact
    force, energy, primitive sequences (needs vistiff\\[rl]).
    """
    if name not in EXPERIMENTS:
        console.print(f"[red]unknown experiment {name!r}[/red]; choose one of: "
                      + ", ".join(EXPERIMENTS))
        raise typer.Exit(2)
    if name == "hrl":
        _experiment_hrl(out, quick, seed, tasks, seeds, steps, minutes, video, workers, ray,
                        recipe)
    else:
        if demos is not None and name != "cut":
            console.print(f"[red]error:[/red] --demos is for the cut experiment, not {name}")
            raise typer.Exit(2)
        try:
            if name == "cut":
                _experiment_cut(out, quick, seed, video, force, demos)
            else:
                _EXPERIMENT_SUMMARIES[name](out, quick, seed, video, force)
        except VistiffError as exc:
            console.print(f"[red]error:[/red] {escape(str(exc))}")
            raise typer.Exit(2) from None
    if video:
        metrics = json.loads((out / "metrics.json").read_text())
        for key, v in metrics.get("videos", {}).items():
            console.print(f"  video {key}: [bold]{out / v['file']}[/bold] ({v['frames']} "
                          f"frames, {v['bytes'] / 1e6:.1f} MB, encoded in {v['encode_s']:.0f} s)")


def _experiment_hrl(out: Path, quick: bool, seed: int, tasks: str, seeds: int,
                    steps: int | None, minutes: float | None, video: bool,
                    workers: int | None, ray: str | None, recipe: str = "maple") -> None:
    """Run ``vistiff experiment hrl`` and print success and contact force per task and method."""
    _rl_or_exit()
    _check_workers(workers)
    if ray is not None:
        _ray_or_exit()
    from vistiff.errors import VistiffError
    from vistiff.experiments import hrl

    try:
        m = hrl.run(out, tasks=tuple(t.strip() for t in tasks.split(",") if t.strip()),
                    seeds=seeds, steps=steps, quick=quick, seed=seed, minutes=minutes,
                    video=video, workers=workers or 0, ray=ray, recipe=recipe)
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    for task in m["config"]["tasks"]:
        row = ", ".join(f"{meth} {100 * m[task][meth]['success_rate']:.0f} % "
                        f"({m[task][meth]['mean_force_N']:.1f} N)"
                        for meth in ("impedance", "maple", "maple_paper"))
        console.print(f"  {task}: {row}")
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_force(out: Path, quick: bool, seed: int, video: bool,
                      force: bool = False) -> None:
    """Run ``vistiff experiment force`` and print the force error per stiffness and force."""
    from vistiff.experiments import force

    metrics = force.run(out, quick=quick, seed=seed, video=video, force=force)
    for c in metrics["cells"]:
        e, v = c["error_std_N"], c["fluctuation_std_N"]
        console.print(f"  {c['stiffness']:6.0f} N/m, {c['force']:4.0f} N: error std "
                      f"{e['mean']:.3f} ± {e['std']:.3f} N, fluctuation {v['mean']:.3f} ± "
                      f"{v['std']:.3f} N over {c['n_trials']} trials")
    for label, d in metrics["paper_baseline"].items():
        console.print(f"  {label}: 100 N/m better on {', '.join(d['learned_wins']) or 'none'}"
                      f", worse on {', '.join(d['learned_loses']) or 'none'}")
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_cut(out: Path, quick: bool, seed: int, video: bool,
                    force: bool = False, demos: Path | None = None) -> None:
    """Run ``vistiff experiment cut`` and print every axis and the paper's comparison."""
    from vistiff.experiments import cut, verdicts

    metrics = cut.run(out, quick=quick, seed=seed, video=video, force=force, demos=demos)
    _print_profiles(metrics)
    for label, d in metrics["paper_baseline"].items():
        console.print(f"  vs {label}: {verdicts.axes_sentence(d)}")
    console.print(verdicts.dominance_sentence(metrics, "N/m"))
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_screw(out: Path, quick: bool, seed: int, video: bool,
                      force: bool = False) -> None:
    """Run ``vistiff experiment screw`` and print the autonomous screwing and every axis."""
    from vistiff.experiments import screw
    from vistiff.experiments.verdicts import axes_sentence

    metrics = screw.run(out, quick=quick, seed=seed, video=video, force=force)
    rep = metrics["reproduction"]
    console.print(f"autonomous screwing: "
                  f"{'[green]success[/green]' if rep['success'] else '[red]failure[/red]'}, "
                  f"depth {1000 * rep['depth_m']:.2f} mm in {rep['time_s']:.1f} s")
    _print_profiles(metrics)
    for label, d in metrics["paper_baseline"].items():
        console.print(f"  vs {label}: {axes_sentence(d)}")
    console.print(screw.seating_sentence(metrics["seating_ablation"]))
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _print_profiles(metrics: dict) -> None:
    """Every profile's mean on every axis, one row each."""
    names = [a["name"] for a in metrics["axes"]]
    console.print(f"  per profile, mean over {metrics['trials']} trials: "
                  + ", ".join(escape(f"{a['name']} [{a['unit']}]") for a in metrics["axes"]))
    for name, s in metrics["profiles"].items():
        console.print(f"  {name:>15}: " + "  ".join(f"{s[n]['mean']:7.3g}" for n in names))


def _experiment_groove(out: Path, quick: bool, seed: int, video: bool,
                       force: bool = False) -> None:
    """Run ``vistiff experiment groove`` and print the reproduction and displacement outcomes."""
    from vistiff.experiments import groove, verdicts

    metrics = groove.run(out, quick=quick, seed=seed, video=video, force=force)
    rep = metrics["reproduction"]
    console.print(f"reproduction at T = 6/10/18 s with a stop: "
                  f"{'[green]success[/green]' if rep['success'] else '[red]failure[/red]'}, "
                  f"path RMSE {1000 * rep['position_rmse_m']:.1f} mm")
    _print_profiles(metrics)
    for label, d in metrics["paper_baseline"].items():
        console.print(f"  vs {label}: {verdicts.axes_sentence(d)}")
    console.print(groove.dominance_sentence(metrics))
    console.print(f"report: [bold]{out / 'report.md'}[/bold] (figures and metrics.json beside it)")


#: ``vistiff experiment NAME`` for every NAME but hrl (which takes more options).
_EXPERIMENT_SUMMARIES = {"groove": _experiment_groove, "screw": _experiment_screw,
                         "force": _experiment_force, "cut": _experiment_cut}
