"""`vistiff train` and `vistiff eval`: the HRL learner."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from vistiff.cli._app import (
    VideoOption,
    WorkersOption,
    _check_video_path,
    _check_workers,
    _finite,
    _rl_or_exit,
    _write_video,
    app,
    console,
)

PRESETS = ("maple", "cpu", "small", "vistiff")


def _env_options(static_stiffness: float | None, coupled: bool,
                 aff_penalty: float | None, terminate: bool = False,
                 potential_shaping: float | None = None, success_bonus: float = 0.0
                 ) -> dict:
    """The run's ``env_options`` from the options given (defaults left out)."""
    options: dict = {} if coupled else {"coupled_affordance": False}
    if terminate:
        options["terminate_on_success"] = True
    if potential_shaping is not None:
        options["potential_shaping"] = potential_shaping
    if success_bonus:
        options["success_bonus"] = success_bonus
    if static_stiffness is not None:
        options["static_stiffness"] = static_stiffness
    if aff_penalty is not None:
        options["aff_penalty"] = aff_penalty
    return options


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
                                             "3e-5), cpu (batch 256, lr 3e-4), small "
                                             "(cpu with hidden 128) or vistiff (small at lr "
                                             "1e-4, standardised observations, independent "
                                             "heads, temperatures at most 1).")]
    = "maple",
    eval_every: Annotated[int, typer.Option(help="Atomic steps between evaluations.")]
    = 10_000,
    eval_episodes: Annotated[int, typer.Option(help="Episodes per evaluation.")] = 10,
    checkpoint_every: Annotated[int, typer.Option(help="Atomic steps between checkpoints.")]
    = 10_000,
    minutes: Annotated[float | None, typer.Option(
        help="Also stop after this much wall-clock time, minutes (with --resume: a new "
             "total over the whole run).")] = None,
    workers: WorkersOption = None,
    static_stiffness: Annotated[float | None, typer.Option(
        help="maple: its fixed stiffness, N/m (default: the top of the task's range).")]
    = None,
    coupled: Annotated[bool, typer.Option(
        "--coupled/--uncoupled", help="impedance: couple the stiffness affordance to the "
                                      "position one (--uncoupled: the ablation).")] = True,
    aff_penalty: Annotated[float | None, typer.Option(
        help="Affordance penalty weight per call (default 15).")] = None,
    terminate_on_success: Annotated[bool, typer.Option(
        help="End an episode once the task succeeds, paying what holding the success to "
             "the end would earn (nothing with --potential-shaping); MAPLE runs the whole "
             "budget.")] = False,
    potential_shaping: Annotated[float | None, typer.Option(
        help="Pay progress by its change over a call, times this weight (default: MAPLE's "
             "per-step sum).")] = None,
    success_bonus: Annotated[float, typer.Option(
        min=0.0, help="Reward paid once, on the call that ends an episode on success "
                      "(needs --terminate-on-success; 0: none).")] = 0.0,
    random_steps: Annotated[int, typer.Option(
        min=0, help="Atomic steps of uniformly random actions before the policy acts.")]
    = 3_000,
    demos: Annotated[int, typer.Option(
        min=0, help="Episodes of the primitive oracle to learn from first (0: none, as "
                    "in MAPLE); they count towards --steps.")] = 0,
    demo_fraction: Annotated[float, typer.Option(
        min=0.0, max=0.99, help="Share of every batch drawn from the demonstrations "
                                "(needs --demos; 0: uniform over the buffer).")] = 0.0,
    demo_noise: Annotated[float, typer.Option(
        min=0.0, help="Std of the noise on the demonstrations' motion parameters, in the "
                      "[-1, 1] action units; the oracle corrects its perturbed calls "
                      "(DART; needs --demos; 0: exact).")] = 0.0,
    demo_stiffness: Annotated[float | None, typer.Option(
        help="N/m: play every demonstration at this stiffness instead of a uniform draw "
             "in the task's range (impedance method; needs --demos).")] = None,
    critic_layer_norm: Annotated[bool, typer.Option(
        help="Layer normalisation in the critics' hidden layers (RLPD).")] = False,
    bc_weight: Annotated[float, typer.Option(
        min=0.0, help="Weight of behaviour cloning of the demonstrations in the policy "
                      "loss (Q-filtered unless --no-bc-filter; needs --demos; 0: none).")
    ] = 0.0,
    bc_filter: Annotated[bool, typer.Option(
        help="Clone only the demonstrations the critic rates above the policy (Q-filter); "
             "--no-bc-filter clones them all (TD3+BC).")] = True,
    bc_stiffness: Annotated[bool, typer.Option(
        help="Clone the demonstrations' stiffness too; --no-bc-stiffness clones their "
             "primitives and motions only (the oracle's stiffness is a random draw) and "
             "leaves stiffness to the critic.")] = True,
    oracle_labels: Annotated[float, typer.Option(
        min=0.0, max=0.99, help="DAgger: the oracle labels every training call from the "
                                "scene, and each update clones this share of the batch "
                                "size of its labels (needs --bc-weight; 0: none).")] = 0.0,
    actor_ema: Annotated[float | None, typer.Option(
        help="Rate in (0, 1] of a moving average of the actor's weights that acts "
             "deterministically (evaluation and the saved policies; about 1/rate "
             "updates); exploration keeps the current actor. Default: none, as in "
             "MAPLE.")] = None,
    updates_per_call: Annotated[int, typer.Option(
        min=1, help="Gradient updates per primitive call.")] = 1,
    n_step: Annotated[int, typer.Option(
        min=1, help="Calls per critic target: n-step returns over primitive calls (1: "
                    "one-step, MAPLE's).")] = 1,
    resume: Annotated[bool, typer.Option(help="Continue the run in OUT from its checkpoint "
                                              "(--steps and --minutes set new totals).")] = False,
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
        if resume:
            method = _resumed_method(out, task)
        config = None if resume else TrainConfig(
            task=task, method=method, adaptive=adaptive,
            steps=100_000 if steps is None else steps, seed=seed,
            eval_every=eval_every, eval_episodes=eval_episodes,
            checkpoint_every=checkpoint_every,
            sac={**SAC_PRESETS[preset],
                 **({"critic_layer_norm": True} if critic_layer_norm else {}),
                 **({"bc_weight": bc_weight} if bc_weight else {}),
                 **({} if bc_filter else {"bc_filter": False}),
                 **({} if actor_ema is None else {"actor_ema": actor_ema})},
            workers=workers or 0, max_wall_s=None if minutes is None else 60.0 * minutes,
            demo_episodes=demos, demo_fraction=demo_fraction, bc_stiffness=bc_stiffness,
            demo_noise=demo_noise, demo_stiffness=demo_stiffness,
            oracle_labels=oracle_labels,
            updates_per_call=updates_per_call,
            n_step=n_step,
            random_steps=random_steps,
            env_options=_env_options(static_stiffness, coupled, aff_penalty,
                                     terminate_on_success, potential_shaping,
                                     success_bonus))
        res = run_training(out, config, resume=resume, force=force,
                           steps=steps if resume else None,  # None keeps the run's total
                           max_wall_s=60.0 * minutes if resume and minutes is not None else None)
    except (ValueError, VistiffError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        console.print(f"interrupted; continue with: vistiff train {task} --out {out} --resume")
        raise typer.Exit(130) from None
    console.print(f"{task} ({method}): success {100 * res['success_rate']:.0f} % after "
                  f"{res['atomic_steps']} atomic steps, {res['wall_s']:.0f} s; run in "
                  f"[bold]{out}[/bold]")


def _resumed_method(out: Path, task: str) -> str:
    """The method of the run in ``out``, after checking that it is a ``task`` run."""
    from vistiff.errors import InvalidArgumentError
    from vistiff.rl.train import read_run_config

    run = read_run_config(out)
    if run.task != task:
        raise InvalidArgumentError(f"TASK is {task!r}, but {out} holds a {run.task!r} run; "
                                   f"resume it with: vistiff train {run.task} --out {out} "
                                   "--resume")
    return run.method


@app.command("eval")
def eval_run(
    run: Annotated[Path | None, typer.Argument(
        help="A run folder written by `vistiff train`, or its policy.npz.")] = None,
    pretrained: Annotated[str | None, typer.Option(
        "--pretrained", metavar="TASK",
        help="Evaluate the policy shipped with vistiff for TASK instead of a run.")] = None,
    method: Annotated[str, typer.Option(help="With --pretrained: impedance or maple.")]
    = "impedance",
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
    """Evaluate a trained policy's deterministic actions (a run, or --pretrained TASK):
    success rate, return, primitive usage, mean stiffness, contact force and controller
    energy."""
    _rl_or_exit()
    _check_video_path(video)
    if (run is None) == (pretrained is None):
        console.print("[red]error:[/red] give either RUN or --pretrained TASK")
        raise typer.Exit(2)
    episodes_file = None if record is None else record / "episodes.h5"
    if episodes_file is not None and episodes_file.exists() and not force:
        console.print(f"[red]error:[/red] {escape(str(episodes_file))} exists; pass --force "
                      "to replace it")
        raise typer.Exit(2)
    from vistiff.backends.policy import load_policy, policy_env
    from vistiff.errors import VistiffError
    from vistiff.rl.evaluate import evaluate
    from vistiff.rl.pretrained import pretrained_policy

    try:
        if pretrained is not None:
            run = pretrained_policy(pretrained, method)
        settings, agent = load_policy(run)
    except (ValueError, VistiffError, OSError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None
    env = policy_env(settings)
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
                                device=f"policy:{settings['method']}",
                                attrs={"run": str(run)})
    res.pop("episodes")
    if episodes_file is not None:
        (record / "eval.json").write_text(json.dumps(_finite(res), indent=2))
    if json_out:
        typer.echo(json.dumps(_finite(res), indent=2))
        return
    if episodes_file is not None:
        console.print(f"episodes: [bold]{escape(str(episodes_file))}[/bold] ({episodes}; "
                      f"`vistiff data export {escape(str(episodes_file))} --format lerobot`)")
    table = Table(title=f"{settings['task']} ({settings['method']}), {episodes} episodes "
                        f"from seed {seed}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("success rate", f"{100 * res['success_rate']:.0f} %")
    for key in ("mean_return", "mean_stiffness", "peak_force", "mean_force",
                "controller_energy", "mean_calls"):
        table.add_row(key, f"{res[key]:.4g}")
    for name, share in res["primitive_usage"].items():
        table.add_row(f"usage: {name}", f"{100 * share:.0f} %")
    console.print(table)
