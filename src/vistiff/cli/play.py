"""`vistiff play`: a skill or policy through a backend."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.markup import escape

import vistiff
from vistiff.cli._app import (
    RerunOption,
    VideoOption,
    _check_video_path,
    _finite,
    _rl_or_exit,
    _write_video,
    app,
    console,
)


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
    objects: Annotated[str | None, typer.Option(
        help="Policies on a robot: where the objects' poses come from, udp:PORT (a "
        "tracker's stream, docs/robot.md) or file:POSES.jsonl.")] = None,
    max_pose_age: Annotated[float, typer.Option(
        min=0.001, help="Policies on a robot: s; an older object pose holds the robot.")]
    = 0.1,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    video: VideoOption = None,
    rerun: RerunOption = None,
) -> None:
    """Replay a saved skill on a backend, every Command through the safety layer.

    The robot is first brought to the skill's start pose, paced by the safety limits
    (docs/robot.md), then the skill runs at the backend's control rate. A trained HRL
    policy (a run folder or its policy.npz) plays --episodes episodes; on a robot its
    objects come from a tracker (--objects), and a stale pose holds the robot.
    """
    _check_video_path(video)
    if _is_policy(skill):
        if video is not None:
            console.print("[red]--video films a skill; for a policy use vistiff eval RUN "
                          "--video[/red]")
            raise typer.Exit(2)
        if backend == "sim":
            _play_policy(skill, backend, episodes, seed, dry_run, json_out, rerun)
        else:
            _play_policy_on_robot(skill, backend, host, objects, max_pose_age, episodes, seed,
                                  dry_run, json_out)
        return
    if video is not None and (backend != "sim" or dry_run):
        console.print("[red]--video films the simulation: use it with --backend sim and "
                      "without --dry-run[/red]")
        raise typer.Exit(2)
    result = _play_skill(skill, backend, host, duration, dry_run, task, calibrate, json_out,
                         video, rerun)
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
                video: Path | None, rerun: str | None = None) -> dict | None:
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
            live = _live_for(robot, rerun) if rerun is not None else None
            try:
                result = run(skill, robot, duration, calibrate=calibrate,
                             observe=None if live is None else live.log_state)
            finally:
                if live is not None:
                    live.close()
    except (VistiffError, ValueError, ImportError, OSError) as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(2) from None
    if recorder is not None:
        recorder.detach()
        _write_video(recorder, video)
    return result


def _live_for(robot, target: str):
    """A live Rerun recording of any backend: the simulation's own scene, else the Panda
    alone (drawn from the measured joints)."""
    from vistiff.viz.live import LiveRerun

    scene = getattr(robot, "task", None) or vistiff.make("empty")
    return LiveRerun(scene, target)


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
                 json_out: bool, rerun: str | None = None) -> None:
    _rl_or_exit()
    from vistiff.backends.policy import dry_run_policy, play_run
    from vistiff.errors import VistiffError

    try:
        if dry_run:
            _print_first(dry_run_policy(source, backend, seed), json_out)
            return
        result = play_run(source, backend, episodes, seed, rerun=rerun)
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


def _play_policy_on_robot(source: Path, backend: str, host: str | None, objects: str | None,
                          max_pose_age: float, episodes: int, seed: int, dry_run: bool,
                          json_out: bool) -> None:
    """A policy on franky (or panda-py, which refuses gripper tasks), objects tracked."""
    _rl_or_exit()
    import sys

    from vistiff.backends.factory import make_backend
    from vistiff.backends.objects import object_source
    from vistiff.backends.policy import (
        dry_run_on_robot,
        play_on_robot,
        refuse_on_hardware,
    )
    from vistiff.errors import VistiffError

    def place(episode_seed: int) -> None:
        if sys.stdin.isatty():
            input(f"episode of seed {episode_seed}: set the scene up, then press Enter ")

    try:
        if objects is None:
            refuse_on_hardware(backend, "an HRL policy")
        tracker = object_source(objects)
        with make_backend(backend, host) as robot:
            if dry_run:
                first = dry_run_on_robot(source, robot, tracker, seed,
                                         max_pose_age=max_pose_age)
                _print_first(first, json_out)
                return
            result = play_on_robot(source, robot, tracker, episodes, seed,
                                   max_pose_age=max_pose_age, before_episode=place)
    except (VistiffError, ValueError, OSError, ImportError) as exc:
        console.print(f"[red]{escape(str(exc))}[/red]")
        raise typer.Exit(2) from None
    if json_out:
        typer.echo(json.dumps(_finite(result), indent=2))
        return
    held = sum(e["held"] is not None for e in result["episodes"])
    acted = {k: v for k, v in result["limits"].items() if v}
    console.print(f"played {result['task']} ({result['method']}) on {backend} for {episodes} "
                  f"episode(s): success {100 * result['success_rate']:.0f} % (the task's test "
                  f"on the tracked state), {held} ended on stale poses; limits that acted: "
                  f"{acted or 'none'}")


def _print_first(first: dict, json_out: bool) -> None:
    if json_out:
        typer.echo(json.dumps({"primitive": first["primitive"], "params": first["params"],
                               "requested": _command_dict(first["requested"]),
                               "sent": _command_dict(first["sent"])}, indent=2))
        return
    console.print(f"first call: {first['primitive']} {np.round(first['params'], 3)}")
    _print_preview([(first["requested"], first["sent"])], json_out)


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
