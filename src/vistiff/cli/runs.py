"""The `vistiff runs` commands: tables, curves and verdicts of runs and records
(:mod:`vistiff.analysis`)."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from vistiff.cli._app import _rl_or_exit, console, runs_app
from vistiff.errors import InvalidArgumentError
from vistiff.rl.evaluate import FRESH_SEED

RunsArgument = Annotated[list[Path] | None, typer.Argument(
    help="Run folders outside any group (listed first, as the group \"runs\").",
    show_default=False)]
GroupOption = Annotated[list[str] | None, typer.Option(
    "--group", metavar="LABEL=RUN,RUN", show_default=False,
    help="A label and its run folders, comma-separated; repeat for each group.")]
PolicyArgument = Annotated[Path, typer.Argument(
    help="A run folder written by `vistiff train`, or an hrl-policy file.")]
EpisodesOption = Annotated[int, typer.Option(min=1, help="Episodes, one per seed.")]
SeedOption = Annotated[int, typer.Option(
    min=0, help="Seed of the first episode (default: the fresh seeds).")]


@contextmanager
def _errors_exit() -> Iterator[None]:
    """Print a bad argument or an unreadable file as one error line and exit 2."""
    from vistiff.errors import VistiffError

    try:
        yield
    except (VistiffError, ValueError, KeyError, OSError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(2) from None


def _echo_or_write(body: str, write: Path | None, replace: Callable[[str, str], str],
                   name: str) -> None:
    """Print a generated section, or rewrite it between its markers in ``write``."""
    if write is None:
        typer.echo(body)
        return
    write.write_text(replace(write.read_text(), body))
    typer.echo(f"wrote the {name} section of {write}")


@runs_app.command("table")
def runs_table(
    runs: RunsArgument = None,
    group: GroupOption = None,
    eval_suffix: Annotated[str, typer.Option(
        help="A run's fresh-seed figures are in RUN + this (`vistiff eval RUN --episodes 50 "
             "--seed 50000 --json > RUN-eval50.json`).")] = "-eval50.json",
) -> None:
    """Markdown tables of training runs: one row per run, then one per group.

    Training figures come from each run folder (metrics.json or, for a run stopped
    early, its checkpoint; eval.csv); fresh-seed figures from the evaluation JSON beside
    it. A group's row is over its evaluated runs: success as mean ± sd (ddof 1), the
    other figures' means, and steps and seconds to the first evaluation ≥ 90 %.
    """
    from vistiff.analysis.run_table import render
    from vistiff.analysis.runs import collect_groups

    with _errors_exit():
        typer.echo(render(collect_groups(runs or [], group or []), eval_suffix))


@runs_app.command("curves")
def runs_curves(
    out: Annotated[Path, typer.Argument(help="The figure to write (PNG).")],
    runs: RunsArgument = None,
    group: GroupOption = None,
    title: Annotated[str, typer.Option(help="Title of the left panel.")] = "",
) -> None:
    """Learning curves of groups of runs, with a min–max band over each group.

    Left against atomic steps, right against wall-clock: each group's mean in-training
    evaluation (eval.csv) with its band, cut at the group's shortest run, and each run's
    training success (30-episode mean of train.csv, demonstrations left out).
    """
    from vistiff.analysis.curves import plot
    from vistiff.analysis.runs import collect_groups

    with _errors_exit():
        typer.echo(f"wrote {plot(collect_groups(runs or [], group or []), out, title)}")


@runs_app.command("success-table")
def runs_success_table(
    records: Annotated[Path, typer.Argument(
        help="The per-seed records, e.g. docs/data/success_table.json.")],
    write: Annotated[Path | None, typer.Option(
        metavar="FILE", help="Rewrite the section between the success-table markers of "
                             "FILE (docs/results.md) instead of printing it.")] = None,
    add: Annotated[list[Path] | None, typer.Option(
        metavar="RUN", help="Build a row from finished run folders of one recipe (one "
        "--add per seed; each evaluated on the 50 fresh seeds) and write it into RECORDS, "
        "replacing the row of its task and arm. Needs --recipe, --arm, --pass.")] = None,
    recipe: Annotated[str | None, typer.Option(help="With --add: the runs' recipe.")] = None,
    arm: Annotated[str | None, typer.Option(help="With --add: the row's arm label.")] = None,
    role: Annotated[str | None, typer.Option(
        help="With --add: main, variant, ablation, maple (the sweep's best) or paper "
             "(MAPLE at the paper's 150 N/m; the default).")] = None,
    pass_: Annotated[str | None, typer.Option(
        "--pass", help="With --add: where the runs come from (a journal's name).")] = None,
    learner: Annotated[str | None, typer.Option(
        help="With --add: what the runs add to the task's recipe (the claim pairs the row "
             "with the MAPLE row of the same, else marks it not like for like).")] = None,
    extend: Annotated[bool, typer.Option(
        "--extend", help="With --add: add the runs' seeds to the existing row of their task "
        "and arm (same recipe, new seeds only) instead of replacing it.")] = False,
) -> None:
    """The HRL success table and the paper's claim tested on it, as Markdown.

    One row per task and arm, from per-seed records of the evaluations on 50 fresh
    seeds; then, per impedance arm, whether it matches MAPLE's success with a lower mean
    contact force (the sweep's best, then the paper's 150 N/m), and on how many tasks
    that holds like for like.
    """
    from vistiff.analysis import success_rows
    from vistiff.analysis.success_table import read_records, render, replace_section

    with _errors_exit():
        rows = read_records(records)
        if not add and (extend or any(v is not None
                                      for v in (recipe, arm, role, pass_, learner))):
            raise InvalidArgumentError("--recipe, --arm, --role, --pass, --learner and "
                                       "--extend describe the row of --add RUN: give the "
                                       "runs too")
        if add:
            if not (recipe and arm and pass_):
                raise InvalidArgumentError("--add needs --recipe, --arm and --pass")
            _rl_or_exit()
            if extend:
                success_rows.precheck_extend(rows, add, recipe, arm)
            with console.status(f"evaluating {len(add)} runs on the 50 fresh seeds"):
                row = success_rows.build_row(add, recipe, arm, role or "paper", pass_,
                                             learner or "")
            if extend:
                row = success_rows.extend_row(rows, row)
            rows = success_rows.put_row(rows, row)
            records.write_text(json.dumps(rows, indent=1, ensure_ascii=False) + "\n")
        _echo_or_write(render(rows), write, replace_section, "success-table")


def _policy(run: Path):
    """The environment and actor of ``run`` (exits 2 when it is not one)."""
    from vistiff.backends.policy import load_policy, policy_env

    with _errors_exit():
        settings, agent = load_policy(run)
        return policy_env(settings), agent


@runs_app.command("failures")
def runs_failures(
    run: PolicyArgument,
    episodes: EpisodesOption = 50,
    seed: SeedOption = FRESH_SEED,
) -> None:
    """What a policy's failed episodes did: their calls and the task's measures.

    Plays the deterministic policy; for each episode that fails at its end prints the
    seed, the task's measures at the start and the end (push: the block's distance to
    its target, m) and its calls; then the episodes by outcome and number of calls.
    """
    _rl_or_exit()
    from vistiff.analysis.failures import play, report

    env, agent = _policy(run)
    with _errors_exit(), console.status(f"playing {episodes} episodes"):
        played = play(env, lambda o: agent.act(o, deterministic=True), episodes, seed)
    typer.echo("\n".join(report(played)))


@runs_app.command("calls")
def runs_calls(
    run: PolicyArgument,
    episodes: EpisodesOption = 10,
    seed: SeedOption = FRESH_SEED,
    calls: Annotated[int, typer.Option(min=0, help="Calls printed per episode.")] = 4,
) -> None:
    """A policy's primitive calls, episode by episode, beside the oracle's choice.

    For each episode: the object's start, the first calls of the deterministic policy,
    each with the primitive oracle's call in the same state (parameters in [-1, 1]),
    then its success and calls per primitive. The oracle only looks.
    """
    _rl_or_exit()
    from vistiff.analysis.calls import episode
    from vistiff.rl.oracle import PrimitiveOracle

    env, agent = _policy(run)
    wins = 0
    with _errors_exit():
        oracle = PrimitiveOracle(env)
        for s in range(seed, seed + episodes):
            success, lines = episode(env, agent, oracle, s, calls)
            wins += success
            typer.echo("\n".join(lines))
    typer.echo(f"{wins} of {episodes} episodes successful")


@runs_app.command("ship")
def runs_ship(
    run: Annotated[Path, typer.Argument(help="A finished run folder of `vistiff train`.")],
    command: Annotated[str, typer.Option(help="The command that trained the run.")],
    commit: Annotated[str | None, typer.Option(
        help="The commit it was trained at (default: the checked-out one).")] = None,
    episodes: EpisodesOption = 50,
    seed: SeedOption = FRESH_SEED,
) -> None:
    """Ship a run's actor as vistiff's pretrained policy for its task and method.

    Evaluates RUN/policy.npz on the fresh seeds, copies it into vistiff.rl.pretrained as
    <task>-<method>.npz and records the command, commit, seed, configuration, training
    figures and evaluation in its provenance.json (replacing an older entry).
    """
    _rl_or_exit()
    from vistiff.analysis.ship import evaluate_run, head_commit, record, ship
    from vistiff.rl.pretrained import FOLDER

    with _errors_exit(), console.status(f"evaluating {run} on {episodes} episodes"):
        settings, res = evaluate_run(run, episodes, seed)
        entry = record(run, settings, res, command, commit or head_commit(), episodes, seed)
        target = ship(run, entry, FOLDER)
    typer.echo(f"{entry['file']}: success {100 * res['success_rate']:.0f} % at the end "
               f"({100 * res['success_rate_any_step']:.0f} % at any step) on {episodes} "
               f"episodes from seed {seed}; wrote {target}")


@runs_app.command("findings")
def runs_findings(
    data: Annotated[Path, typer.Option(
        help="The results records: success_table.json, experiments/<name>.json and, "
             "where they exist, reward_only.json and hrl_disturbances.json.")]
    = Path("docs/data"),
    write: Annotated[Path | None, typer.Option(
        metavar="FILE", help="Rewrite the section between the findings markers of FILE "
                             "(README.md) instead of printing it.")] = None,
) -> None:
    """The README's "What we found": one row per paper, from the results records.

    For each paper: its claim, the verdict measured against the paper's own baselines
    (from each experiment's record; for HRL, the success table's like-for-like count, the
    reward-only runs' verdicts and the disturbance axis's counts) and the commands that
    rebuild it. A missing experiment record is named in its row.
    """
    from vistiff.analysis.findings import render, replace_section

    with _errors_exit():
        _echo_or_write(render(data), write, replace_section, "findings")


@runs_app.command("disturbances")
def runs_disturbances(
    out: Annotated[Path, typer.Option(help="The record to write (or read with --render).")]
    = Path("docs/data/hrl_disturbances.json"),
    write: Annotated[Path | None, typer.Option(
        metavar="FILE", help="Also rewrite the section between the disturbances markers of "
                             "FILE (docs/results.md).")] = None,
    render_only: Annotated[bool, typer.Option(
        "--render", help="Play nothing: recompute the comparisons from the record's "
                         "per-episode outcomes, rewrite it, and render the section.")]
    = False,
    episodes: EpisodesOption = 30,
    seed: SeedOption = FRESH_SEED,
    disturb_seed: Annotated[int, typer.Option(
        min=0, help="Seed of the disturbances' stream.")] = 0,
    arm: Annotated[list[str] | None, typer.Option(
        metavar="RECIPE=RUN", help="Also play an arm that ships no policy: the finished run "
        "folder RUN trained with RECIPE (the paper's baseline, a recipe named "
        "TASK-maple150-*, or an ablation, *-nonadaptive or *-uncoupled); repeat for "
        "more.")] = None,
    add: Annotated[bool, typer.Option(
        "--add", help="Keep OUT's record (its shipped rows and arms) and play only the "
        "--arm arms, on its episodes.")] = False,
) -> None:
    """The shipped HRL policies with and without each disturbance, impedance against MAPLE.

    Plays every shipped policy (lift, door, push, wipe; impedance and MAPLE) undisturbed and
    under object-shift, arm-push and obstacle on the same evaluation seeds (one process,
    about 13 minutes at 30 episodes on this machine), writes the per-episode outcomes and
    the paired comparisons with margins to OUT, and prints (or, with --write, rewrites)
    the section of docs/results.md. Each --arm plays the same episodes and is compared
    with the shipped impedance policy.
    """
    from vistiff.analysis import disturbance_arms as da
    from vistiff.analysis import disturbances as ds

    with _errors_exit():
        specs = [_arm_spec(a) for a in arm or []]
        if (add and not specs) or (render_only and (add or specs)):
            raise InvalidArgumentError("--add keeps OUT's record to play the --arm arms (give "
                                       "at least one); --render plays nothing (no --arm)")
        for recipe, run in specs:  # every arm checked before anything plays
            da.read_arm(recipe, run)
        if render_only or add:
            record = ds.read_record(out)
        else:
            _rl_or_exit()
            with console.status("playing the shipped policies") as status:
                record = ds.evaluate_all(episodes, seed, disturb_seed,
                                         on_done=lambda what: status.update(f"done: {what}"))
            record = ds.read_record(ds.write_record(record, out))
        if specs:
            _rl_or_exit()
            with console.status("playing the arms") as status:
                da.add_arms(record, specs, on_done=lambda what: status.update(f"done: {what}"))
        # The comparisons derive from the stored outcomes: recompute, then render.
        record["comparisons"] = ds.compare(record)
        record["arm_comparisons"] = da.compare_arms(record)
        record = ds.read_record(ds.write_record(record, out))
        _echo_or_write(ds.render(record), write, ds.replace_section, "disturbances")


def _arm_spec(spec: str) -> tuple[str, Path]:
    """``--arm RECIPE=RUN`` as (RECIPE, RUN)."""
    recipe, sep, run = spec.partition("=")
    if not (sep and recipe and run):
        raise InvalidArgumentError(f"--arm {spec!r}: give RECIPE=RUN, e.g. "
                                   "door-maple150-oracle-bootstrapped-bc=runs/door-maple150-s0")
    return recipe, Path(run)


@runs_app.command("reward-only")
def runs_reward_only(
    runs: Annotated[list[Path] | None, typer.Argument(
        help="The reward-only run folders (runs/reward-only/*/).", show_default=False)] = None,
    out: Annotated[Path, typer.Option(help="The record to write (or read with --render).")]
    = Path("docs/data/reward_only.json"),
    figure: Annotated[Path, typer.Option(help="The curves' figure (PNG).")]
    = Path("docs/figures/reward_only.png"),
    write: Annotated[Path | None, typer.Option(
        metavar="FILE", help="Also rewrite the section between the reward-only markers of "
                             "FILE (docs/results.md).")] = None,
    evaluate: Annotated[bool, typer.Option(
        help="Evaluate finished runs that lack RUN-eval50.json on the 50 fresh seeds "
             "(about a minute each).")] = True,
    render_only: Annotated[bool, typer.Option(
        "--render", help="Read no run: render the section and figure from the record.")]
    = False,
    keep: Annotated[bool, typer.Option(
        "--keep", help="Keep OUT's runs and add the given ones (each replacing OUT's run of "
                       "the same task, method and seed).")] = False,
) -> None:
    """The reward-only HRL runs of issue 37: curves, end success on 50 fresh seeds, and
    whether each run's configuration is its recipe's (paper-impedance, paper-maple).

    Reads each run folder and its RUN-eval50.json (made here for finished runs that lack
    one), writes the record to OUT and the curves to FIGURE, and prints (or, with --write,
    rewrites) the section of docs/results.md.
    """
    from vistiff.analysis import reward_only as ro

    with _errors_exit():
        if render_only:
            record = ro.read_record(out)
        else:
            if keep and not out.is_file():
                raise InvalidArgumentError(f"--keep: --out {out} does not exist; there are "
                                           "no runs to keep (leave --keep out)")
            if evaluate:
                _rl_or_exit()
            record = ro.collect(runs or [], evaluate=evaluate)
            if keep:
                record = ro.merge(ro.read_record(out), record)
            ro.write_record(record, out)
        ro.plot(record, figure)
        _echo_or_write(ro.render(record), write, ro.replace_section, "reward-only")
    typer.echo(f"wrote {figure}")
