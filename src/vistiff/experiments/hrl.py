"""Experiment ``hrl``: impedance primitives vs. MAPLE's static ones (HRL paper, §V).

For every task and seed, hybrid SAC trains on the primitive environment: with the
stiffness in the action, the coupled affordance and adaptive stiffness ("impedance"),
and with static stiffness and the position affordance ("maple") at each stiffness of a
sweep; MAPLE's entry is the best of the sweep (:mod:`._hrl_arms`). On door and wipe the
impedance method also trains without the coupled affordance and without the adaptive
law (the ablations). The
output folder gets learning curves (success vs. atomic steps), a table of final
success, contact force and controller energy, primitive-sequence statistics and the
stiffness over one episode of each task, plus ``metrics.json`` keyed by task and method.
Runs live in ``OUT/runs/<task>-<label>-s<seed>`` (labels: ``impedance``,
``maple-K<N/m>``, ``impedance-uncoupled``, ``impedance-nonadaptive``); a finished run is
reused, an unfinished one resumed.
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np

from vistiff._checks import positive_int
from vistiff.experiments import output
from vistiff.experiments._films import Films
from vistiff.experiments._hrl_arms import Arm, arms, pick_maple
from vistiff.rl.config import SAC_PRESETS
from vistiff.rl.evaluate import EVAL_SEED, evaluate, run_episode
from vistiff.rl.pamdp import METHODS, make_env
from vistiff.rl.recipes import Recipe, load_recipe
from vistiff.rl.spec import TASKS
from vistiff.rl.train import TrainConfig, load_agent, train

#: Old home of :data:`vistiff.rl.sac.SAC_PRESETS` (the experiment uses "cpu", and "quick"
#: with ``--quick``).
PRESET_SAC = SAC_PRESETS
#: Atomic steps per run: full and ``--quick``.
STEPS, QUICK_STEPS = 200_000, 900


def run_name(task: str, label: str, seed: int) -> str:
    """Folder name of one run inside ``OUT/runs`` (``label``: an :class:`Arm`'s)."""
    return f"{task}-{label}-s{seed}"


#: The experiment's names of before recipes were files, and the recipes they name.
RECIPE_ALIASES = {"maple": "maple-reward-cpu", "vistiff": "oracle-bootstrapped-20"}
#: The recipes the experiment was designed around (any other recipe or file works too):
#: MAPLE's reward and exploration with the cpu preset (door: 2 of 3 seeds at 100 %), and
#: the settings that first learned lift (on 1 seed of 3; door unstable).
RECIPES = tuple(RECIPE_ALIASES)


def _recipe(recipe: str | Path) -> Recipe:
    return load_recipe(RECIPE_ALIASES.get(str(recipe), recipe))


def _config(task: str, arm: Arm, seed: int, steps: int | None, quick: bool,
            minutes: float | None = None, workers: int = 0,
            recipe: str | Path = "maple") -> TrainConfig:
    """One run's configuration: the recipe, with the arm's method and environment options
    over it; the experiment's steps and minutes where given (else the recipe's, else
    :data:`STEPS`); ``quick`` shrinks the learner and the schedule."""
    chosen = _recipe(recipe)
    train = chosen.train
    env = {k: v for k, v in train.get("env_options", {}).items()
           if arm.method == "maple" or k != "static_stiffness"}
    demos = train.get("demo_episodes", 0)
    fields: dict = {
        "method": arm.method, "adaptive": arm.adaptive, "workers": workers,
        "env_options": {**env, **arm.env_options},
        "steps": steps or (QUICK_STEPS if quick else train.get("steps", STEPS)),
        "max_wall_s": 60.0 * minutes if minutes is not None else (
            None if quick else train.get("max_wall_s")),
        "eval_every": 450 if quick else 10_000, "eval_episodes": 1 if quick else 10,
        "checkpoint_every": 450 if quick else 20_000}
    if quick:
        fields.update(random_steps=300, demo_episodes=min(demos, 1),
                      sac={**train.get("sac", {}), **SAC_PRESETS["quick"]})
    if arm.method == "maple":  # the oracle's demonstrations play MAPLE's own stiffness
        fields["demo_stiffness"] = None
    return chosen.config(task, seed=seed, **fields)


def _train_or_reuse(path: Path, config: TrainConfig, show_progress: bool) -> None:
    if _finished(path, config):
        return
    if (path / "checkpoint.pt").is_file():
        train(path, resume=True, steps=config.steps, show_progress=show_progress)
    else:
        train(path, config, force=True, show_progress=show_progress)


def _train_on_ray(out: Path, grid: dict[str, TrainConfig], address: str,
                  workers: int) -> None:
    """Train the runs of ``grid`` not yet finished in ``OUT/runs`` as Ray Tune trials."""
    from vistiff.rl import ray_grid

    todo = {n: c for n, c in grid.items() if not _finished(out / "runs" / n, c)}
    if todo:
        ray_grid.connect(address)
        ray_grid.run_grid(todo, out / "runs", out / "ray", workers=workers)


def _finished(path: Path, config: TrainConfig) -> bool:
    """Whether the run in ``path`` has trained as far as ``config`` asks."""
    if not (path / "metrics.json").is_file():
        return False
    done = json.loads((path / "metrics.json").read_text())
    return done.get("atomic_steps", 0) >= config.steps or (
        config.max_wall_s is not None and done.get("wall_s", 0) >= config.max_wall_s)


def _curve(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with open(path / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r["atomic_steps"]) for r in rows]),
            np.array([float(r["success_rate"]) for r in rows]),
            np.array([float(r["wall_s"]) for r in rows]))


def _compress(seq: list[str]) -> str:
    """"reach → grasp → open ×4" style: runs of one primitive counted."""
    parts: list[list] = []
    for name in seq:
        if parts and parts[-1][0] == name:
            parts[-1][1] += 1
        else:
            parts.append([name, 1])
    return " → ".join(n if c == 1 else f"{n} ×{c}" for n, c in parts)


def _sequence_stats(episodes: list[dict]) -> dict:
    seqs = [_compress(e["sequence"]) for e in episodes]
    pairs = Counter((a, b) for e in episodes
                    for a, b in zip(e["sequence"], e["sequence"][1:], strict=False))
    ok = [e for e in episodes if e["success"]]
    return {
        "mean_calls": float(np.mean([len(e["sequence"]) for e in episodes])),
        "distinct_sequences": len(set(seqs)),
        "top_sequences": Counter(seqs).most_common(3),
        "top_transitions": [[f"{a} → {b}", n] for (a, b), n in pairs.most_common(5)],
        "calls_to_success": (float(np.mean([len(e["sequence"]) for e in ok])) if ok
                             else None),
    }


def _stiffness_episode(task: str, run: Path, seed: int) -> dict:
    """One deterministic episode (see :func:`vistiff.rl.evaluate.run_episode`)."""
    config, agent = load_agent(run)
    env = make_env(**config.env_kwargs())
    return run_episode(env, lambda o: agent.act(o, deterministic=True), seed)


def _film_episode(films: Films, task: str, method: str, run: Path) -> None:
    """Film the deterministic policy of ``run`` on the first evaluation episode."""
    config, agent = load_agent(run)
    env = make_env(**config.env_kwargs())
    with films.film(env.task, f"{task}_{method}",
                    f"{task}, {method}: evaluation episode (seed {EVAL_SEED})"):
        run_episode(env, lambda o: agent.act(o, deterministic=True), EVAL_SEED)


def _evaluate_run(path: Path, config: TrainConfig, episodes: int,
                  show_progress: bool) -> dict:
    """Train (or reuse) one run and evaluate its deterministic policy on ``episodes``
    episodes; the evaluation plus the run's own ``wall_s`` and ``atomic_steps``."""
    _train_or_reuse(path, config, show_progress)
    trained, agent = load_agent(path)
    env = make_env(**trained.env_kwargs())
    res = evaluate(env, lambda o: agent.act(o, deterministic=True), episodes)
    done = json.loads((path / "metrics.json").read_text())
    res["wall_s"], res["atomic_steps"] = done["wall_s"], done["atomic_steps"]
    res["atomic_steps_to_90"], res["wall_s_to_90"] = to_90(path)
    return res


def to_90(run: Path) -> tuple[float, float]:
    """Atomic steps and wall-clock (s) at the run's first in-training evaluation scoring
    ≥ 90 % (``eval.csv``); NaN, NaN if none did."""
    steps, success, wall = _curve(run)
    reached = np.flatnonzero(success >= 0.9)
    if not reached.size:
        return float("nan"), float("nan")
    return float(steps[reached[0]]), float(wall[reached[0]])


def _finite_mean(results: list[dict], key: str) -> float:
    """Mean of ``key`` over the results where it is finite (NaN if none is)."""
    vals = [r[key] for r in results if np.isfinite(r[key])]
    return float(np.mean(vals)) if vals else float("nan")


def _method_metrics(per_seed: list[dict]) -> dict:
    """One task and method's entry of ``metrics.json`` from its per-seed evaluations."""
    def mean(key: str) -> float:
        return _finite_mean(per_seed, key)

    return {
        "success_rate": mean("success_rate"),
        "success_rate_per_seed": [r["success_rate"] for r in per_seed],
        "success_rate_any_step": mean("success_rate_any_step"),
        # Over the seeds whose training evaluations reached 90 % (NaN if none did).
        "seeds_reaching_90": int(sum(np.isfinite(r["atomic_steps_to_90"]) for r in per_seed)),
        "atomic_steps_to_90": mean("atomic_steps_to_90"),
        "wall_s_to_90": mean("wall_s_to_90"),
        "mean_force_N": mean("mean_force"), "peak_force_N": mean("peak_force"),
        "peak_object_force_N": mean("peak_object_force"),
        "controller_energy_J": mean("controller_energy"),
        "mean_stiffness_N_per_m": mean("mean_stiffness"),
        "mean_return": mean("mean_return"),
        "primitive_usage": {n: float(np.mean([r["primitive_usage"][n] for r in per_seed]))
                            for n in per_seed[0]["primitive_usage"]},
        "atomic_steps_per_run": mean("atomic_steps"), "wall_s_per_run": mean("wall_s"),
        "sequences": _sequence_stats([e for r in per_seed for e in r["episodes"]]),
    }


def _evaluate_arms(out: Path, task: str, task_arms: list[Arm], grid: dict[str, TrainConfig],
                   seed_range: range, n_eval: int, show_progress: bool,
                   curves: dict) -> dict:
    """Train (or reuse) and evaluate every arm of ``task`` over the seeds; its entry of
    ``metrics.json``, MAPLE's sweep folded into its best (``curves`` gets each run's)."""
    entries = {}
    for arm in task_arms:
        per_seed = []
        for s in seed_range:
            path = out / "runs" / run_name(task, arm.label, s)
            per_seed.append(_evaluate_run(path, grid[path.name], n_eval, show_progress))
            curves[(task, arm.label, s)] = _curve(path)
        entries[arm.label] = _method_metrics(per_seed)
    pick_maple(entries, task_arms)
    return entries


def run(out: Path | str, tasks: tuple[str, ...] = TASKS, seeds: int = 3,
        steps: int | None = None, quick: bool = False, seed: int = 0,
        eval_episodes: int | None = None, minutes: float | None = None,
        show_progress: bool = True, video: bool = False, workers: int = 0,
        ray: str | None = None, recipe: str = "maple") -> dict:
    """Train every arm (:func:`._hrl_arms.arms`) on ``tasks`` × ``seeds`` and write the
    comparison.

    Parameters
    ----------
    out : path
        Output folder.
    tasks : tuple of str
        Subset of lift, door, push, wipe.
    seeds : int
        Seeds per task and method (``seed``, ``seed + 1``, …).
    steps : int, optional
        Atomic steps per run (default 200 000; ``quick``: 900).
    quick : bool
        Tiny networks and short runs: checks the pipeline, learns little.
    eval_episodes : int, optional
        Episodes of the final evaluation (default 20; quick 2).
    minutes : float, optional
        Wall-clock limit per run; a run stops at the first episode end past it.
    video : bool
        Also write an MP4 of one evaluation episode per task and method (the first
        seed's run), linked from ``report.md``.
    workers : int
        Env worker processes per run (0: collect in the learner's process).
    ray : str, optional
        Train the grid as Ray Tune trials (:mod:`vistiff.rl.ray_grid`): "local", "auto"
        or a cluster's HOST:PORT; results and checkpoints under ``OUT/ray``. Without
        it, the runs train one after another in this process.
    recipe : str or path
        How every arm trains: a recipe name (:data:`vistiff.rl.recipes.RECIPES`), a
        recipe file, or one of the experiment's earlier names (:data:`RECIPE_ALIASES`);
        each arm's method and environment options go over it.

    Returns
    -------
    dict
        ``metrics.json``: per task and label ("impedance", "maple": the best of
        "maple_sweep", the ablations on door and wipe), the final success rate (at the
        episode's end, mean and per seed; at any step), mean and peak contact force,
        peak object force, controller energy, mean stiffness, atomic steps and
        wall-clock per run and to 90 % success, and the primitive-sequence statistics.
    """
    bad = [t for t in tasks if t not in TASKS]
    if bad or not tasks:
        raise ValueError(f"tasks must be a non-empty subset of {list(TASKS)}, got {tasks!r}")
    seeds = positive_int("seeds", seeds)
    chosen = _recipe(recipe)  # an unknown recipe is named before any file is written
    task_arms = {t: arms(t, quick) for t in tasks}
    seed_range = range(seed, seed + seeds)
    grid = {run_name(t, a.label, s): _config(t, a, s, steps, quick, minutes, workers, recipe)
            for t in tasks for a in task_arms[t] for s in seed_range}
    out = output.prepare(out)
    n_eval = eval_episodes or (2 if quick else 20)
    first = next(iter(grid.values()))
    metrics: dict = {"config": {"tasks": list(tasks), "seeds": seeds, "steps": first.steps,
                                "minutes": minutes, "quick": quick, "workers": workers,
                                "ray": ray, "recipe": chosen.name,
                                "imitates": chosen.imitates, "sac": asdict(first.sac)}}
    if ray is not None:
        _train_on_ray(out, grid, ray, workers)
    curves: dict = {}
    for task in tasks:
        metrics[task] = _evaluate_arms(out, task, task_arms[task], grid, seed_range, n_eval,
                                       show_progress, curves)
    labels = {(t, m): m if m == "impedance" else metrics[t]["maple"]["run_label"]
              for t in tasks for m in METHODS}
    traces = {t: _stiffness_episode(t, out / "runs" / run_name(t, "impedance", seed),
                                    EVAL_SEED) for t in tasks}
    _figures(out, tasks, seed_range, {(t, m, s): curves[(t, labels[(t, m)], s)]
                                      for t in tasks for m in METHODS for s in seed_range},
             traces)
    films = Films(out, video)
    for task in tasks if video else ():
        for method in METHODS:
            _film_episode(films, task, method,
                          out / "runs" / run_name(task, labels[(task, method)], seed))
    return films.publish(metrics, _report(metrics, tasks), show_progress)


def _figures(out: Path, tasks, seed_range: range, curves: dict, traces: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"impedance": "tab:blue", "maple": "tab:orange"}
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False,
                             layout="constrained")
    for ax, task in zip(axes[0], tasks, strict=True):
        for method in METHODS:
            runs = [curves[(task, method, s)] for s in seed_range]
            n = min(len(r[0]) for r in runs)
            x = runs[0][0][:n]
            y = np.array([r[1][:n] for r in runs])
            ax.plot(x, 100 * y.mean(0), color=colors[method], label=method)
            ax.fill_between(x, 100 * y.min(0), 100 * y.max(0), color=colors[method],
                            alpha=0.2)
        ax.set_title(task)
        ax.set_xlabel("atomic steps")
        ax.set_ylim(-5, 105)
    axes[0][0].set_ylabel("success rate (%)")
    axes[0][0].legend()
    fig.suptitle(f"learning curves (mean and range over {len(seed_range)} seed(s); maple: "
                 "its best static stiffness)")
    fig.savefig(out / "hrl_learning_curves.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(len(tasks), 1, figsize=(9, 2.6 * len(tasks)), squeeze=False,
                             layout="constrained")
    for ax, task in zip(axes[:, 0], tasks, strict=True):
        tr = traces[task]
        k, names = tr["stiffness_steps"], tr["primitive_steps"]
        for i, axis in enumerate("xyz"):
            ax.plot(k[:, i], label=f"K{axis}")
        change = [i for i in range(1, len(names))
                  if names[i] != names[i - 1]]
        for i in change:
            ax.axvline(i, color="grey", lw=0.5)
        for start, end in zip([0, *change], [*change, len(names)], strict=True):
            ax.text((start + end) / 2, ax.get_ylim()[1] * 0.95, names[start],
                    ha="center", va="top", fontsize=7, rotation=90)
        ax.set_ylabel("N/m")
        ax.set_xlim(0, len(names))
        ax.set_title(f"{task}: stiffness over one episode "
                     f"({'success' if tr['success'] else 'no success'})")
    axes[-1][0].set_xlabel("atomic step")
    axes[0][0].legend(loc="upper right")
    fig.savefig(out / "hrl_stiffness_episode.png", dpi=110)
    plt.close(fig)


def _row(task: str, label: str, r: dict) -> str:
    per_seed = r["success_rate_per_seed"]
    # The sample sd over seeds, as docs/results.md reports it.
    sd = np.std(per_seed, ddof=1) if len(per_seed) > 1 else 0.0
    return (f"| {task} | {label} | {100 * r['success_rate']:.0f} ± {100 * sd:.0f} % | "
            f"{r['mean_force_N']:.2f} | {r['peak_force_N']:.1f} | "
            f"{r['peak_object_force_N']:.1f} | {r['controller_energy_J']:.1f} | "
            f"{r['mean_stiffness_N_per_m']:.0f} | {r['sequences']['mean_calls']:.1f} | "
            f"{r['atomic_steps_per_run']:.0f} | {r['wall_s_per_run']:.0f} |")


def _report(m: dict, tasks) -> str:
    cfg = m["config"]
    quick = " (quick: a pipeline check, not a result)" if cfg["quick"] else ""
    head = ("| task | method | success (mean ± sd over seeds) | mean force (N) | peak force (N) "
            "| peak object force (N) | energy (J) | mean K (N/m) | calls/episode | "
            "atomic steps | wall per run (s) |")
    rule = "|---|---|---|---|---|---|---|---|---|---|---|"
    lines = [
        "# HRL over impedance primitives vs. MAPLE",
        "",
        f"{cfg['seeds']} seed(s) per task and method, recipe `{cfg['recipe']}` (every arm "
        f"imitates {cfg['imitates']}){quick}. Success: deterministic policy, success at "
        "the end of the episode; the last two columns give what each run trained for. "
        "MAPLE's rows: the best static stiffness of its sweep (below), and the paper's "
        "baseline, MAPLE at robosuite OSC's default stiffness.",
        "", head, rule,
    ]
    for t in tasks:
        names = {"maple": f"maple ({m[t]['maple']['static_stiffness_N_per_m']:g} N/m, the "
                          "sweep's best)",
                 "maple_paper": f"maple ({m[t]['maple_paper']['static_stiffness_N_per_m']:g} "
                                "N/m, the paper's baseline)"}
        for label, r in m[t].items():
            if label != "maple_sweep":
                lines.append(_row(t, names.get(label, label), r))
    lines += ["", "MAPLE's static stiffness sweep:", "", head, rule]
    for t in tasks:
        for r in m[t]["maple_sweep"]:
            lines.append(_row(t, f"maple {r['static_stiffness_N_per_m']:g} N/m", r))
    lines += ["", "Most common primitive sequences (impedance):", ""]
    for t in tasks:
        top = m[t]["impedance"]["sequences"]["top_sequences"]
        if top:
            lines.append(f"- {t}: `{top[0][0]}` ({top[0][1]}×)")
    lines += ["", "Figures: `hrl_learning_curves.png`, `hrl_stiffness_episode.png`."]
    return "\n".join(lines)
