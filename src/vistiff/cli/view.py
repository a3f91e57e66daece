"""`vistiff view`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

import vistiff
from vistiff.cli._app import _check_task, _rl_or_exit, app, console
from vistiff.cli._viewer import FPS, _open_viewer, _paced, _require_display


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
        "--pretrained", help="Let the policy shipped with vistiff for TASK act (see "
                             "`vistiff eval --pretrained`; needs PyTorch).")] = False,
    method: Annotated[str, typer.Option(help="With --pretrained: impedance or maple.")]
    = "impedance",
) -> None:
    """Open TASK in MuJoCo's interactive viewer: the controller holds the pose, or the
    scripted expert (--expert) or a trained policy (--policy RUN) acts."""
    _check_task(task)
    if with_expert + (policy is not None) + pretrained > 1:
        console.print("[red]choose one of --expert, --policy and --pretrained[/red]")
        raise typer.Exit(2)
    if pretrained:
        from vistiff.rl.pretrained import UnknownPretrainedError, pretrained_policy

        try:
            policy = pretrained_policy(task, method)
        except UnknownPretrainedError as exc:
            console.print(f"[red]error:[/red] {escape(str(exc))}")
            raise typer.Exit(2) from None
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
