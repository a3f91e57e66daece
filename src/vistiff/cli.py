"""The ``vistiff`` command line."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

import vistiff

app = typer.Typer(
    help="vistiff: teach a simulated Franka Panda when to be stiff and when to be compliant.",
    no_args_is_help=True,
    add_completion=False,
)
bench_app = typer.Typer(help="Measure performance.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")
robot_app = typer.Typer(help="Talk to a robot (or its simulator).", no_args_is_help=True)
app.add_typer(robot_app, name="robot")
data_app = typer.Typer(help="Demonstration datasets: export to LeRobot / robomimic, import, "
                            "summarise (docs/data.md).", no_args_is_help=True)
app.add_typer(data_app, name="data")
console = Console()


def _version(value: bool) -> None:
    if value:
        console.print(f"vistiff {vistiff.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """vistiff: variable-impedance skills on a simulated Franka Panda (MuJoCo, 1 kHz)."""


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for the figures, metrics.json and report.md.")]
    = Path("vistiff-demo"),
    quick: Annotated[bool, typer.Option(help="Fewer stiffness values, one episode per task.")]
    = False,
    seed: Annotated[int, typer.Option(min=0, help="Random seed.")] = 0,
) -> None:
    """Stiffness identification and the task suite's scripted experts, with figures.

    1. For each commanded stiffness and axis, a constant force (torque) is
       applied at the TCP while the 1 kHz Cartesian impedance controller holds
       its target; the steady deflection gives the effective stiffness F/Δx.
    2. Every task's scripted expert runs on randomised episodes: success,
       time and contact force.
    """
    from vistiff.experiments import _output, stiffness_id, suite

    ident = stiffness_id.run(out, quick=quick, seed=seed, write_summary=False)
    tasks_ = suite.run(out, episodes=1 if quick else 3, seed=seed, write_summary=False)
    reports = [ident.pop("report"), tasks_.pop("report")]
    _output.write_metrics(out, {"stiffness_identification": ident, "task_suite": tasks_})
    _output.write_report(out, "\n\n".join(reports))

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


EXPERIMENTS = ("groove", "screw", "force", "cut", "hrl")
#: ``--video FILE.mp4`` of expert, play and eval.
VideoOption = Annotated[Path | None, typer.Option(
    "--video", help="Also write an MP4 (25 fps, with time, commanded stiffness and contact "
    "force drawn in) of the first episode to this file (needs vistiff\\[video]).")]
WorkersOption = Annotated[int | None, typer.Option(
    help="Collect experience in N worker processes beside the learner (default: in the "
         "learner's own process). One per free core; the learner needs one too.")]


def _check_video_path(path: Path | None) -> None:
    if path is not None and path.suffix.lower() != ".mp4":
        console.print(f"[red]--video must name an .mp4 file, got {escape(str(path))}[/red]")
        raise typer.Exit(2)


def _write_video(recorder, path: Path) -> None:
    """Render and encode ``recorder``'s snapshots to ``path``; exit 1 when it cannot."""
    from vistiff.errors import VistiffError

    try:
        info = recorder.write(path, console=console)
    except (VistiffError, ValueError) as exc:
        console.print(f"[red]no video:[/red] {escape(str(exc))}")
        raise typer.Exit(1) from None
    console.print(f"video: [bold]{path}[/bold] ({info.frames} frames, {info.seconds:.1f} s, "
                  f"{info.bytes / 1e3:.0f} kB, rendered and encoded in {info.encode_s:.1f} s)")
DEVICES = ("keyboard", "spacemouse", "gamepad")


@app.command()
def teach(
    task: Annotated[str, typer.Argument(help="Task name, see `vistiff tasks`.")],
    device: Annotated[str, typer.Option(help=f"Input device: {', '.join(DEVICES)}.")]
    = "keyboard",
    out: Annotated[Path, typer.Option(help="HDF5 file the demonstration is appended to.")]
    = Path("demos.h5"),
    seconds: Annotated[float, typer.Option(min=1.0, help="Length of the demonstration, s.")]
    = 30.0,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the scene.")] = 0,
) -> None:
    """Teleoperate TASK in the viewer and record a demonstration (motion + stiffness).

    keyboard: arrows and PgUp/PgDn move the target (5 mm per press), +/- set the
    stiffness channel (0.25 V per press); the keys and the stiffness are on screen; Ctrl+Q
    closes the viewer and ends the demonstration early.
    spacemouse / gamepad need their optional packages (pip install 'vistiff\\[devices]').
    """
    _check_task(task)
    if device not in DEVICES:
        console.print(f"[red]unknown device {device!r}[/red]; choose one of: "
                      + ", ".join(DEVICES))
        raise typer.Exit(2)
    from vistiff.data import DemoRecorder
    from vistiff.teach import (
        DeviceUnavailableError,
        GamepadDevice,
        KeyboardDevice,
        SpaceMouseDevice,
        TeleopLoop,
    )

    try:
        dev = {"keyboard": KeyboardDevice, "spacemouse": SpaceMouseDevice,
               "gamepad": GamepadDevice}[device]()
    except DeviceUnavailableError as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(1) from exc
    _require_display("teach")
    t = vistiff.make(task, seed=seed)
    loop = TeleopLoop(t, dev, recorder=DemoRecorder(out), record_every=10)
    callback = dev.key_callback if isinstance(dev, KeyboardDevice) else None
    from vistiff.teach.overlay import LiveOverlay, teach_overlay

    with _open_viewer(t, key_callback=callback) as viewer:
        overlay = LiveOverlay(viewer)

        def started() -> None:
            console.print(f"recording {seconds:g} s of {task} with the {device} (keys, "
                          "stiffness and force on screen)")

        def draw(task_) -> None:
            if not viewer.is_running():
                raise _ViewerClosed(task_.time)
            overlay.show(teach_overlay(task_, dev, task_.time, seconds))

        try:
            loop.run(seconds, on_tick=_paced(viewer, draw, started))
        except _ViewerClosed as closed:
            console.print(f"viewer closed after {closed.args[0]:.1f} s: the demonstration is "
                          f"kept in [bold]{out}[/bold], marked incomplete")
            return
    console.print(f"demonstration appended to [bold]{out}[/bold]")


class _ViewerClosed(Exception):
    """The user closed the viewer while teaching; carries the simulated time, s."""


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
    ray: Annotated[str | None, typer.Option(
        help="hrl: train the task x method x seed grid as Ray Tune trials: 'local' (Ray on "
             "this machine), 'auto' (the cluster this machine is in) or the head's "
             "HOST:PORT; results and checkpoints under OUT/ray (needs "
             "vistiff\\[distributed]).")] = None,
    video: Annotated[bool, typer.Option(
        "--video", help="Also write MP4s of the key rollouts (demonstration, reproduction, "
        "perturbation trials; hrl: an evaluation episode per task and method) next to the "
        "figures, linked from report.md (needs vistiff\\[video]).")] = False,
) -> None:
    """Run one of the papers' experiments end to end.

    groove: a reactive simulated teacher (co-contraction adapting to its tracking
    error) teaches slide-in-the-groove by teleoperation with a stiffness channel;
    periodic DMPs learn motion and stiffness online (RLS); the robot reproduces it
    at periods 6/10/18 s with a stop; the base part is displaced at random while
    the bolt slides, for the learned, the variability-based and a sweep of constant
    stiffnesses.

    screw: the reactive teacher drives a self-tapping screw, its stiffness
    channel setting the rotational stiffness about the tool axis; a periodic DMP
    learns the ratchet cycle and drives the screw alone (paper Figs. 10-11); the
    learned stiffness against constant ones on misaligned slots, and an ablation
    of the seating stiffness.

    force: the reactive teacher (tremor, signal-dependent noise) holds 10/15/20 N on a
    rigid plate at 100/300/1000 N/m with force feedback, over independent trials; the
    report gives the measured trend of the force error with stiffness (paper Fig. 3).

    cut: sEMG paper: a tutor wearing synthetic sEMG sensors teaches cutting, its
    co-contraction setting the stiffness; the dual-stage GMM/GMR model cuts alone
    with variable stiffness, compared with a constant 300 N/m.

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
        _experiment_hrl(out, quick, seed, tasks, seeds, steps, minutes, video, workers, ray)
    else:
        _EXPERIMENT_SUMMARIES[name](out, quick, seed, video)
    if video:
        metrics = json.loads((out / "metrics.json").read_text())
        for key, v in metrics.get("videos", {}).items():
            console.print(f"  video {key}: [bold]{out / v['file']}[/bold] ({v['frames']} "
                          f"frames, {v['bytes'] / 1e6:.1f} MB, encoded in {v['encode_s']:.0f} s)")


def _experiment_hrl(out: Path, quick: bool, seed: int, tasks: str, seeds: int,
                    steps: int | None, minutes: float | None, video: bool,
                    workers: int | None, ray: str | None) -> None:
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
                    video=video, workers=workers or 0, ray=ray)
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    for task in m["config"]["tasks"]:
        row = ", ".join(f"{meth} {100 * m[task][meth]['success_rate']:.0f} % "
                        f"({m[task][meth]['mean_force_N']:.1f} N)"
                        for meth in ("impedance", "maple"))
        console.print(f"  {task}: {row}")
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_force(out: Path, quick: bool, seed: int, video: bool) -> None:
    """Run ``vistiff experiment force`` and print the force error per stiffness and force."""
    from vistiff.experiments import force

    metrics = force.run(out, quick=quick, seed=seed, video=video)
    for c in metrics["cells"]:
        e, v = c["error_std_N"], c["fluctuation_std_N"]
        console.print(f"  {c['stiffness']:6.0f} N/m, {c['force']:4.0f} N: error std "
                      f"{e['mean']:.3f} ± {e['std']:.3f} N, fluctuation {v['mean']:.3f} ± "
                      f"{v['std']:.3f} N over {c['n_trials']} trials")
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_cut(out: Path, quick: bool, seed: int, video: bool) -> None:
    """Run ``vistiff experiment cut`` and print the learned row, the sweep and the claim."""
    from vistiff.experiments import cut

    m = cut.run(out, quick=quick, seed=seed, video=video)
    for e in (m["learned"], *m["constant_sweep"]):
        k = e["stiffness"]
        name = f"{k:6.0f} N/m" if isinstance(k, float) else "   learned"
        console.print(f"  {name}: success {e['success']:.2f}, peak force {e['peak_force']:.1f} "
                      f"± {e['peak_force_std']:.1f} N, plunge "
                      f"{1000 * e['plunge_after_breakthrough']:.1f} mm")
    c = m["claim"]
    console.print("  claim: " + ("not testable" if not c["testable"] else
                                 "holds" if c["holds"] else "does not hold"))
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_screw(out: Path, quick: bool, seed: int, video: bool) -> None:
    """Run ``vistiff experiment screw`` and print the autonomous screwing outcome."""
    from vistiff.experiments import _dominance, screw

    metrics = screw.run(out, quick=quick, seed=seed, video=video)
    rep = metrics["reproduction"]
    console.print(f"autonomous screwing: "
                  f"{'[green]success[/green]' if rep['success'] else '[red]failure[/red]'}, "
                  f"depth {1000 * rep['depth_m']:.2f} mm in {rep['time_s']:.1f} s")
    for e in metrics["constant_sweep"]:
        console.print(f"  constant k_rz {e['stiffness']:5.3g} Nm/rad: success rate "
                      f"{e['success']:.2f}, depth {1000 * e['depth']:.2f} ± "
                      f"{1000 * e['depth_std']:.2f} mm, peak force {e['peak_force']:.1f} N")
    console.print(_dominance.sentence(metrics["constant_sweep"], metrics["learned"],
                                      "Nm/rad", "success rate"))
    for e in metrics["seating_ablation"]:
        console.print(f"  seating at {e['stiffness']:5.3g} Nm/rad: success rate "
                      f"{e['success_rate']:.2f}, depth {1000 * e['depth']:.3f} mm")
    console.print(screw.seating_sentence(metrics["seating_ablation"]))
    console.print(f"report: [bold]{out / 'report.md'}[/bold]")


def _experiment_groove(out: Path, quick: bool, seed: int, video: bool) -> None:
    """Run ``vistiff experiment groove`` and print the reproduction and displacement outcomes."""
    from vistiff.experiments import groove

    metrics = groove.run(out, quick=quick, seed=seed, video=video)
    rep = metrics["reproduction"]
    console.print(f"reproduction at T = 6/10/18 s with a stop: "
                  f"{'[green]success[/green]' if rep['success'] else '[red]failure[/red]'}, "
                  f"path RMSE {1000 * rep['position_rmse_m']:.1f} mm")
    rows = [("learned", metrics["learned"]), ("variability", metrics["variability"])]
    rows += [(f"{e['stiffness']:.0f} N/m", e) for e in metrics["constant_sweep"]]
    for name, e in rows:
        console.print(f"  displaced base, {name:>11}: success {e['success']:.2f}, "
                      f"peak force {e['peak_force']:.1f} ± {e['peak_force_std']:.1f} N")
    console.print(groove.dominance_sentence(metrics))
    console.print(f"report: [bold]{out / 'report.md'}[/bold] (figures and metrics.json beside it)")


#: ``vistiff experiment NAME`` for every NAME but hrl (which takes more options).
_EXPERIMENT_SUMMARIES = {"groove": _experiment_groove, "screw": _experiment_screw,
                         "force": _experiment_force, "cut": _experiment_cut}


@app.command()
def play(
    skill: Annotated[Path, typer.Argument(help="A skill file (skill.npz, docs/skills.md), or a "
                                        "trained run's folder or its policy.npz.")],
    backend: Annotated[str, typer.Option(help="sim, franky or panda-py.")] = "sim",
    host: Annotated[str | None, typer.Option(help="Robot address (franky, panda-py).")] = None,
    duration: Annotated[float, typer.Option(min=0.001, help="Seconds to play.")] = 10.0,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="Print the first Commands and their safety-limited versions; "
        "move nothing.")] = False,
    task: Annotated[str | None, typer.Option(
        help="With --backend sim: the scene (default: the skill's own task, else empty).")]
    = None,
    calibrate: Annotated[bool, typer.Option(
        "--calibrate", help="At the start pose, circle 1 cm for 3 s to measure the static "
        "load the model does not know (payload, link masses), then shift the skill's "
        "targets so the stiffness carries it (docs/robot.md).")] = False,
    episodes: Annotated[int, typer.Option(min=1, help="Policies: episodes to play.")] = 1,
    seed: Annotated[int, typer.Option(min=0, help="Policies: seed of the first episode.")]
    = 10_000,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    video: VideoOption = None,
) -> None:
    """Replay a saved skill on a backend, every Command through the safety layer.

    The robot is first brought to the skill's start pose, paced by the safety limits
    (docs/robot.md), then the skill runs at the backend's control rate. A trained HRL
    policy (a run folder or its policy.npz) plays --episodes episodes in simulation:
    it observes the object's state, which no robot backend measures.
    """
    _check_video_path(video)
    if _is_policy(skill):
        if video is not None:
            console.print("[red]--video films a skill; for a policy use vistiff eval RUN "
                          "--video[/red]")
            raise typer.Exit(2)
        _play_policy(skill, backend, episodes, seed, dry_run, json_out)
        return
    if video is not None and (backend != "sim" or dry_run):
        console.print("[red]--video films the simulation: use it with --backend sim and "
                      "without --dry-run[/red]")
        raise typer.Exit(2)
    result = _play_skill(skill, backend, host, duration, dry_run, task, calibrate, json_out,
                         video)
    if result is None:
        return
    if json_out:
        typer.echo(json.dumps(result, indent=2))
        return
    acted = {k: v for k, v in result["limits"].items() if v}
    console.print(f"played {skill} on {backend} for {duration:g} s ({result['ticks']} ticks); "
                  f"TCP at {np.round(result['tcp_position'], 4).tolist()} m; limits that "
                  f"acted: {acted or 'none'}")
    if result["load_offset_n"] is not None:
        console.print(f"measured unmodelled load {np.round(result['load_offset_n'], 2).tolist()}"
                      " N (carried by shifted targets)")


def _play_skill(skill: Path, backend: str, host: str | None, duration: float, dry_run: bool,
                task: str | None, calibrate: bool, json_out: bool,
                video: Path | None) -> dict | None:
    """Play (or dry-run: print and return None) a skill file; exit 2 on bad input."""
    from vistiff.backends.factory import make_backend
    from vistiff.backends.play import dry_run as preview
    from vistiff.backends.play import play as run
    from vistiff.errors import VistiffError
    from vistiff.skills import load_skill, read_header

    recorder = None
    try:
        options = {}
        if backend == "sim":
            own = read_header(skill).get("metadata", {}).get("task")
            options["task"] = task or (own if own in vistiff.tasks.names() else "empty")
        robot = make_backend(backend, host, **options)
        with robot:
            if dry_run:
                _print_preview(preview(load_skill(skill), robot), json_out)
                return None
            if video is not None:
                from vistiff.video import VideoRecorder

                recorder = VideoRecorder(robot.task).attach()
            result = run(skill, robot, duration, calibrate=calibrate)
    except (VistiffError, ValueError, ImportError, OSError) as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(2) from None
    if recorder is not None:
        recorder.detach()
        _write_video(recorder, video)
    return result


def _is_policy(path: Path) -> bool:
    from vistiff.errors import SkillFileError
    from vistiff.skills import read_header

    if path.is_dir():
        return True
    try:
        return read_header(path)["kind"] == "hrl-policy"
    except (SkillFileError, OSError):
        return False  # the skill path reports the file's problem


def _play_policy(source: Path, backend: str, episodes: int, seed: int, dry_run: bool,
                 json_out: bool) -> None:
    _rl_or_exit()
    from vistiff.backends.policy import dry_run_policy, play_run
    from vistiff.errors import VistiffError

    try:
        if dry_run:
            first = dry_run_policy(source, backend, seed)
            if json_out:
                typer.echo(json.dumps({"primitive": first["primitive"], "params": first["params"],
                                       "requested": _command_dict(first["requested"]),
                                       "sent": _command_dict(first["sent"])}, indent=2))
                return
            console.print(f"first call: {first['primitive']} {np.round(first['params'], 3)}")
            _print_preview([(first["requested"], first["sent"])], json_out)
            return
        result = play_run(source, backend, episodes, seed)
    except (VistiffError, ValueError, OSError) as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(2) from None
    if json_out:
        typer.echo(json.dumps(_finite(result), indent=2))
        return
    acted = {k: v for k, v in result["limits"].items() if v}
    console.print(f"played {result['task']} ({result['method']}) for {episodes} episode(s) "
                  f"from seed {seed}: success {100 * result['success_rate']:.0f} %, peak force "
                  f"{result['peak_force']:.1f} N; limits that acted: {acted or 'none'}")


def _print_preview(pairs: list, json_out: bool) -> None:
    rows = [{"requested": _command_dict(a), "sent": _command_dict(b)} for a, b in pairs]
    if json_out:
        typer.echo(json.dumps(rows, indent=2))
        return
    for i, row in enumerate(rows):
        console.print(f"[bold]{i}[/bold] requested {row['requested']}\n  sent      {row['sent']}")


def _command_dict(cmd: vistiff.Command) -> dict:
    k = cmd.stiffness
    if k is not None:
        k = np.round(k if k.ndim == 1 else np.diag(k), 1).tolist()
    return {"position": np.round(cmd.position, 4).tolist(),
            "orientation": np.round(cmd.orientation, 4).tolist(), "stiffness": k}


@app.command()
def tasks() -> None:
    """List the registered tasks with a one-line description."""
    table = Table(title="vistiff tasks: vistiff.make(name), gymnasium.make('vistiff/<Name>-v0')")
    table.add_column("name")
    table.add_column("tool")
    table.add_column("description")
    for name in vistiff.tasks.names():
        cls = vistiff.tasks.registry.task_class(name)
        table.add_row(name, cls.tool, cls.description)
    console.print(table)


@app.command()
def expert(
    task: Annotated[str, typer.Argument(help="Task name, see `vistiff tasks`.")],
    episodes: Annotated[int, typer.Option(min=1, help="Randomised episodes.")] = 20,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the first episode.")] = 0,
    primitives: Annotated[bool, typer.Option(
        "--primitives", help="Run the primitive oracle instead: scripted primitives and "
        "parameters from the privileged object state, through the same primitive "
        "environment a learner uses (lift, door, push, wipe).")] = False,
    method: Annotated[str, typer.Option(help="With --primitives: impedance (stiffness in "
                                              "the action) or maple (static).")] = "impedance",
    stiffness: Annotated[float | None, typer.Option(
        help="With --primitives --method impedance: the oracle's stiffness, N/m "
             "(default: the top of the task's range).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    video: VideoOption = None,
) -> None:
    """Run TASK's scripted expert (or, with --primitives, its primitive oracle) over
    randomised episodes: success rate and mean metrics. --video films the scripted
    expert's first episode (seed SEED)."""
    _check_task(task)
    _check_video_path(video)
    if video is not None and primitives:
        console.print("[red]--video films the scripted expert; leave out --primitives[/red]")
        raise typer.Exit(2)
    if video is not None:
        _film_expert(task, seed, video)
    if primitives:
        result = _oracle(task, method, episodes, seed, stiffness, json_out)
    else:
        result = _scripted_expert(task, episodes, seed, json_out)
    if json_out:
        typer.echo(json.dumps(_finite(result), indent=2))
        return
    kind = f"primitive oracle ({method})" if primitives else "scripted expert"
    table = Table(title=f"{task}: {kind}, {episodes} episodes from seed {seed}")
    table.add_column("metric")
    table.add_column("mean", justify="right")
    table.add_row("success rate", f"{100 * result['success_rate']:.0f} %")
    values = result["metrics"] if not primitives else result
    for key, value in values.items():
        if key != "success" and isinstance(value, float) and key != "success_rate":
            table.add_row(key, f"{value:.4g}")
    console.print(table)


def _film_expert(task: str, seed: int, path: Path) -> None:
    """Film one episode of TASK's scripted expert from ``seed`` to ``path``."""
    from vistiff.tasks.expert import run_policy
    from vistiff.video import VideoRecorder

    t = vistiff.make(task, seed=seed)
    recorder = VideoRecorder(t)
    with recorder, console.status(f"{task}: filming the expert's episode (seed {seed})"):
        run_policy(t, t.expert())
    _write_video(recorder, path)


def _scripted_expert(task: str, episodes: int, seed: int, quiet: bool) -> dict:
    from rich.progress import Progress

    from vistiff.tasks.expert import evaluate

    with Progress(disable=quiet, transient=True, console=console) as progress:
        bar = progress.add_task(f"{task}: expert episodes", total=episodes)
        return evaluate(task, episodes, seed, on_episode=lambda i, m: progress.advance(bar))


def _oracle(task: str, method: str, episodes: int, seed: int, stiffness: float | None,
            quiet: bool) -> dict:
    from vistiff.errors import VistiffError
    from vistiff.rl.oracle import evaluate_oracle

    try:
        with console.status(f"{task}: primitive oracle, {episodes} episodes",
                            spinner="dots") if not quiet else nullcontext():
            return evaluate_oracle(task, method=method, episodes=episodes, seed=seed,
                                   stiffness=stiffness)
    except (VistiffError, ValueError) as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(2) from None


def _finite(value: object) -> object:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, float) and value != value:
        return None
    return value


def _require_display(command: str) -> None:
    """Exit with a clear message when MuJoCo's viewer has no screen to open on."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        console.print("[red]no display available[/red] (DISPLAY/WAYLAND_DISPLAY unset): the "
                      "viewer needs a screen. Use a desktop session, X forwarding (ssh -X) "
                      f"or a virtual display (xvfb-run vistiff {command} ...).")
        raise typer.Exit(1)


def _check_task(task: str) -> None:
    if task not in vistiff.tasks.names():
        console.print(f"[red]unknown task {task!r}[/red]; choose one of: "
                      + ", ".join(vistiff.tasks.names()))
        raise typer.Exit(2)


@app.command()
def view(
    task: Annotated[str, typer.Argument(help="Task name, see `vistiff tasks`.")],
    seed: Annotated[int, typer.Option(min=0, help="Random seed (with --policy: of the "
                                                  "first episode).")] = 0,
    with_expert: Annotated[bool, typer.Option("--expert", help="Let the scripted expert act.")]
    = False,
    policy: Annotated[Path | None, typer.Option(
        "--policy", help="Let a trained HRL policy act: a run folder written by `vistiff "
        "train` or its policy.npz (needs PyTorch). Its deterministic action plays episode "
        "after episode.")] = None,
    pretrained: Annotated[bool, typer.Option(
        "--pretrained", help="A policy shipped with vistiff (none ships yet: use --policy).")]
    = False,
) -> None:
    """Open TASK in MuJoCo's interactive viewer: the controller holds the pose, or the
    scripted expert (--expert) or a trained policy (--policy RUN) acts."""
    _check_task(task)
    if with_expert + (policy is not None) + pretrained > 1:
        console.print("[red]choose one of --expert, --policy and --pretrained[/red]")
        raise typer.Exit(2)
    if pretrained:
        console.print("[red]no pretrained policy ships with vistiff yet[/red] (the HRL "
                      "learner does not reach its targets; docs/hrl.md). Train one and "
                      f"watch it: vistiff train {task} --out RUN, then vistiff view {task} "
                      "--policy RUN")
        raise typer.Exit(2)
    if policy is not None:
        _view_policy(task, policy, seed)
        return
    _require_display("view")
    from vistiff.teach.overlay import LiveOverlay, view_overlay

    t = vistiff.make(task, seed=seed)
    expert = t.expert() if with_expert else None
    acting = "scripted expert acting" if with_expert else "controller holding the pose"
    with _open_viewer(t) as viewer:
        overlay = LiveOverlay(viewer)
        pace = _paced(viewer, lambda task_: overlay.show(view_overlay(task_, acting)))
        frame = max(1, round(1 / (FPS * t.timestep)))  # physics steps per drawn frame
        while viewer.is_running():
            if expert is not None:
                t.controller.command(expert(t))
                if t.time > t.horizon:
                    t.reset()
            t.step(frame)
            pace(t)


def _view_policy(task: str, source: Path, seed: int) -> None:
    """``vistiff view TASK --policy SOURCE``: the policy's primitive environment in the
    viewer, redrawn inside every primitive call; exit 2 on a bad or mismatched policy."""
    _rl_or_exit()
    from collections import Counter

    from vistiff.backends.policy import load_policy, policy_env
    from vistiff.errors import VistiffError
    from vistiff.rl.watch import Watch
    from vistiff.teach.overlay import LiveOverlay, view_overlay

    try:
        settings, agent = load_policy(source)
    except (ValueError, VistiffError, OSError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    if settings["task"] != task:
        console.print(f"[red]--policy {escape(str(source))} was trained on "
                      f"{settings['task']!r}, not {task!r}[/red]: run vistiff view "
                      f"{settings['task']} --policy {escape(str(source))}")
        raise typer.Exit(2)
    _require_display("view")
    env = policy_env(settings)
    act = lambda o: agent.act(o, deterministic=True)  # noqa: E731
    with _open_viewer(env.task) as viewer:
        overlay = LiveOverlay(viewer)
        label = f"policy ({settings['method']}): "
        pace = _paced(viewer, lambda t: overlay.show(view_overlay(t, label + watch.acting)))
        frame = max(1, round(1 / (FPS * env.task.timestep)))
        watch = Watch(env, act, frame, pace, viewer.is_running)
        console.print(f"policy {escape(str(source))} ({task}, {settings['method']}) acting "
                      f"from seed {seed}; Ctrl+Q closes the viewer", soft_wrap=True)
        for r in watch.episodes(seed):
            outcome = "success" if r["success"] else "no success"
            uses = ", ".join(f"{n} {c}" for n, c in Counter(r["calls"]).items())
            console.print(f"episode seed {r['seed']}: {outcome}, return {r['return']:.2f}, "
                          f"{len(r['calls'])} calls ({uses})", soft_wrap=True)


#: Frames per second the viewer is redrawn at.
FPS = 60.0


@contextmanager
def _open_viewer(task, key_callback=None) -> Iterator:
    """MuJoCo's passive viewer on ``task``, its panels hidden (Tab shows them); exit 1 with
    the reason when no window opens. On leaving, close it and wait for its thread."""
    import threading

    import mujoco.viewer

    before = set(threading.enumerate())
    try:
        handle = mujoco.viewer.launch_passive(task.model, task.data, key_callback=key_callback,
                                              show_left_ui=False, show_right_ui=False)
    except Exception as exc:  # the GL context can fail even with DISPLAY set
        console.print(f"[red]could not open the viewer:[/red] {escape(str(exc))} (set "
                      "MUJOCO_GL=glfw; on a virtual display start Xvfb with +extension GLX)")
        raise typer.Exit(1) from exc
    try:
        yield handle
    finally:
        handle.close()
        # The viewer's (daemon) thread still draws a frame after close(): a process that
        # exits under it crashes in GLX (GLXBadDrawable, segfaults, hangs). Wait for it.
        for thread in set(threading.enumerate()) - before:
            thread.join(timeout=10.0)


def _paced(viewer, draw, started=None):
    """A per-physics-step callback: redraw and sync the viewer at :data:`FPS` and hold the
    simulation to real time (it never runs ahead of the wall clock)."""
    import time

    start: float | None = None
    last = 0.0

    def tick(task) -> None:
        nonlocal start, last
        if start is None and started is not None:
            started()
        if start is None or task.time < last:  # the first step, or a reset
            start = time.perf_counter() - task.time
        last = task.time
        if int(round(task.time / task.timestep)) % max(1, round(1 / (FPS * task.timestep))):
            return
        draw(task)
        viewer.sync()
        lag = task.time - (time.perf_counter() - start)
        if lag > 0:
            time.sleep(lag)

    return tick


PRESETS = ("maple", "cpu", "small")


def _ray_or_exit() -> None:
    try:
        import ray.tune  # noqa: F401
    except ImportError:
        from vistiff.rl.ray_grid import INSTALL

        console.print("[red]--ray needs Ray Tune[/red]: " + escape(INSTALL))
        raise typer.Exit(1) from None


def _check_workers(workers: int | None) -> None:
    if workers is None:
        return
    if workers < 1:
        console.print(f"[red]error:[/red] --workers must be at least 1, got {workers} (leave "
                      "it out to collect in the learner's own process)")
        raise typer.Exit(2)
    from vistiff.rl.workers import usable_cores

    if workers > usable_cores():
        console.print(f"[yellow]warning:[/yellow] --workers {workers} exceeds the "
                      f"{usable_cores()} usable CPU cores; workers and learner will share them")


def _rl_or_exit() -> None:
    try:
        import torch  # noqa: F401
    except ImportError:
        # escape(): the console's markup would swallow "[rl]" and print "pip install 'vistiff'".
        console.print("[red]training needs PyTorch[/red]: " + escape(
            "pip install 'vistiff[rl]' (on a CPU machine: pip install torch==2.13.0 first, for "
            "the CPU build)"))
        raise typer.Exit(1) from None


@app.command()
def train(
    task: Annotated[str, typer.Argument(help="lift, door, push or wipe.")],
    out: Annotated[Path, typer.Option(help="Run folder: config, checkpoint, CSV and "
                                           "TensorBoard logs, metrics.json.")],
    method: Annotated[str, typer.Option(help="impedance: stiffness in the action (HRL "
                                             "paper); maple: static stiffness.")]
    = "impedance",
    adaptive: Annotated[bool | None, typer.Option(
        "--adaptive/--no-adaptive", help="Adapt stiffness during primitives (default: on "
                                         "for impedance, off for maple).")] = None,
    steps: Annotated[int | None, typer.Option(help="Atomic steps to train for (default "
                                                   "100000; with --resume: the run's own).")]
    = None,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    preset: Annotated[str, typer.Option(help="SAC hyperparameters: maple (batch 1024, lr "
                                             "3e-5), cpu (batch 256, lr 3e-4) or small "
                                             "(cpu with hidden 128).")]
    = "maple",
    eval_every: Annotated[int, typer.Option(help="Atomic steps between evaluations.")]
    = 10_000,
    eval_episodes: Annotated[int, typer.Option(help="Episodes per evaluation.")] = 10,
    checkpoint_every: Annotated[int, typer.Option(help="Atomic steps between checkpoints.")]
    = 10_000,
    minutes: Annotated[float | None, typer.Option(help="Also stop after this much "
                                                       "wall-clock time.")] = None,
    workers: WorkersOption = None,
    resume: Annotated[bool, typer.Option(help="Continue the run in OUT from its checkpoint "
                                              "(--steps sets the new total).")] = False,
    force: Annotated[bool, typer.Option(help="Overwrite an existing run folder.")] = False,
) -> None:
    """Train hybrid SAC over impedance primitives (or MAPLE's static ones) on TASK.

    Steps count atomic steps (50 ms of the 1 kHz controller each), as in MAPLE.
    Evaluation uses the deterministic policy on seeds 10000, 10001, ...; the
    checkpoint is written at episode ends, so --resume continues exactly (without
    --workers; with them, a resumed run continues the same logs but not bit for bit).
    """
    _rl_or_exit()
    _check_workers(workers)
    from vistiff.errors import VistiffError
    from vistiff.rl.sac import SAC_PRESETS
    from vistiff.rl.train import TrainConfig
    from vistiff.rl.train import train as run_training

    if preset not in PRESETS:
        console.print(f"[red]unknown preset {preset!r}[/red]; choose one of: "
                      + ", ".join(PRESETS))
        raise typer.Exit(2)
    try:
        config = None if resume else TrainConfig(
            task=task, method=method, adaptive=adaptive,
            steps=100_000 if steps is None else steps, seed=seed,
            eval_every=eval_every, eval_episodes=eval_episodes,
            checkpoint_every=checkpoint_every, sac=dict(SAC_PRESETS[preset]),
            workers=workers or 0, max_wall_s=None if minutes is None else 60.0 * minutes)
        res = run_training(out, config, resume=resume, force=force,
                           steps=steps if resume else None)  # None keeps the run's total
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        console.print(f"interrupted; continue with: vistiff train {task} --out {out} --resume")
        raise typer.Exit(130) from None
    console.print(f"{task} ({method}): success {100 * res['success_rate']:.0f} % after "
                  f"{res['atomic_steps']} atomic steps, {res['wall_s']:.0f} s; run in "
                  f"[bold]{out}[/bold]")


@app.command("eval")
def eval_run(
    run: Annotated[Path, typer.Argument(help="A run folder written by `vistiff train`.")],
    episodes: Annotated[int, typer.Option(min=1, help="Evaluation episodes.")] = 20,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the first episode.")] = 10_000,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    video: VideoOption = None,
    record: Annotated[Path | None, typer.Option(
        "--record", help="Also save every evaluation episode (per atomic step: TCP state, "
        "wrench, commanded pose, stiffness and gripper, primitive, call index, reward; per "
        "call: primitive and parameters) as demos to DIR/episodes.h5, for `vistiff data "
        "export|info`; the figures go to DIR/eval.json.")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing DIR/episodes.h5.")] = False,
) -> None:
    """Evaluate a trained run's deterministic policy: success rate, return, primitive
    usage, mean stiffness, contact force and controller energy."""
    _rl_or_exit()
    _check_video_path(video)
    episodes_file = None if record is None else record / "episodes.h5"
    if episodes_file is not None and episodes_file.exists() and not force:
        console.print(f"[red]error:[/red] {escape(str(episodes_file))} exists; pass --force "
                      "to replace it")
        raise typer.Exit(2)
    from vistiff.errors import VistiffError
    from vistiff.rl.evaluate import evaluate
    from vistiff.rl.pamdp import make_env
    from vistiff.rl.train import load_agent

    try:
        config, agent = load_agent(run)
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    env = make_env(**config.env_kwargs())
    policy = lambda o: agent.act(o, deterministic=True)  # noqa: E731
    if video is not None:
        from vistiff.rl.evaluate import run_episode
        from vistiff.video import VideoRecorder

        recorder = VideoRecorder(env.task)
        with recorder:
            run_episode(env, policy, seed)
        _write_video(recorder, video)
    if episodes_file is None:
        res = evaluate(env, policy, episodes, seed=seed)
    else:
        from vistiff.rl.record import record_evaluation

        res = record_evaluation(env, policy, episodes, seed, episodes_file, force=force,
                                device=f"policy:{config.method}", attrs={"run": str(run)})
    res.pop("episodes")
    if episodes_file is not None:
        (record / "eval.json").write_text(json.dumps(_finite(res), indent=2))
    if json_out:
        typer.echo(json.dumps(_finite(res), indent=2))
        return
    if episodes_file is not None:
        console.print(f"episodes: [bold]{escape(str(episodes_file))}[/bold] ({episodes}; "
                      f"`vistiff data export {escape(str(episodes_file))} --format lerobot`)")
    table = Table(title=f"{config.task} ({config.method}), {episodes} episodes from seed {seed}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("success rate", f"{100 * res['success_rate']:.0f} %")
    for key in ("mean_return", "mean_stiffness", "peak_force", "mean_force",
                "controller_energy", "mean_calls"):
        table.add_row(key, f"{res[key]:.4g}")
    for name, share in res["primitive_usage"].items():
        table.add_row(f"usage: {name}", f"{100 * share:.0f} %")
    console.print(table)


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


FORMATS = ("lerobot", "robomimic")


@data_app.command("export")
def data_export(
    demos: Annotated[Path, typer.Argument(help="A vistiff demo file (HDF5).")],
    out: Annotated[Path, typer.Option(help="Dataset folder (lerobot) or HDF5 file (robomimic).")],
    format_: Annotated[str, typer.Option("--format", help="lerobot (v3.0) or robomimic.")]
    = "lerobot",
    force: Annotated[bool, typer.Option(help="Replace an existing OUT.")] = False,
) -> None:
    """Export demonstrations, stiffness as its own feature (action.stiffness; robomimic:
    action_dict/stiffness). Written beside OUT and renamed when complete."""
    import time

    from vistiff.errors import VistiffError

    if format_ not in FORMATS:
        console.print(f"[red]unknown format {format_!r}[/red]; choose one of: "
                      + ", ".join(FORMATS))
        raise typer.Exit(2)
    start = time.perf_counter()
    try:
        with console.status(f"exporting {demos} as {format_}"):
            if format_ == "lerobot":
                from vistiff.data.lerobot import export_lerobot

                res = export_lerobot(demos, out, force=force)
                n, frames = res["total_episodes"], res["total_frames"]
            else:
                from vistiff.data.robomimic import export_robomimic

                res = export_robomimic(demos, out, force=force)
                n, frames = res["demos"], res["frames"]
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    console.print(f"{n} episodes, {frames} frames → [bold]{out}[/bold] ({format_}, "
                  f"{time.perf_counter() - start:.1f} s)")


@data_app.command("import")
def data_import(
    root: Annotated[Path, typer.Argument(help="A LeRobot v3 dataset folder.")],
    out: Annotated[Path, typer.Option(help="vistiff demo file (HDF5) to write.")],
    format_: Annotated[str, typer.Option("--format", help="lerobot.")] = "lerobot",
    stiffness: Annotated[str, typer.Option(help="dataset (its action.stiffness) or "
                                                "variability (estimated across episodes).")]
    = "dataset",
    task: Annotated[str | None, typer.Option(help="Task name stored with each demo.")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing OUT.")] = False,
) -> None:
    """Read a LeRobot dataset back into a vistiff demo file (for `fit` and the skills)."""
    from vistiff.errors import VistiffError

    if format_ != "lerobot":
        console.print(f"[red]unknown format {format_!r}[/red]; import reads: lerobot")
        raise typer.Exit(2)
    from vistiff.data.lerobot import import_lerobot

    try:
        res = import_lerobot(root, out, stiffness=stiffness, task=task, force=force)
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    console.print(f"{res['episodes']} episodes, {res['frames']} frames → [bold]{out}[/bold]; "
                  f"stiffness: {stiffness}; filled: {', '.join(res['filled']) or 'nothing'}")


@data_app.command("info")
def data_info(
    path: Annotated[Path, typer.Argument(help="Demo file, robomimic file or LeRobot folder.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Episodes, duration, rates, features with units, stiffness range, completeness."""
    from vistiff.data.info import info
    from vistiff.errors import VistiffError

    try:
        res = info(path)
    except (VistiffError, ValueError, ImportError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    if json_out:
        typer.echo(json.dumps(res, indent=2))
        return
    console.print(f"[bold]{path}[/bold] ({res['kind']}): {res['episodes']} episodes, "
                  f"{res['frames']} frames at {res['rate_hz']:g} Hz ({res['duration_s']:.1f} s); "
                  f"all complete: {res['all_complete']}")
    for key, units in res["features"].items():
        console.print(f"  {key:<23} {escape(units)}")
    if "calls" in res:  # recorded policy episodes
        usage = ", ".join(f"{n} {c}" for n, c in res["calls_per_primitive"].items() if c)
        console.print(f"  primitive calls: {res['calls']} ({usage}); mean return "
                      f"{res['mean_return']:.4g}")
    r = res["stiffness_range"]
    console.print(f"  stiffness: {r['translational_N_per_m'][0]:.0f}–"
                  f"{r['translational_N_per_m'][1]:.0f} N/m, {r['rotational_Nm_per_rad'][0]:.0f}–"
                  f"{r['rotational_Nm_per_rad'][1]:.0f} Nm/rad")


if __name__ == "__main__":
    app()
