"""The reward-only HRL runs (issue 37 item 3): their record, table and curves.

The protocol (``docs/journal/2026-12-24-reward-only-protocol.md``) fixed, before any run:
recipes ``paper-impedance`` and ``paper-maple``, tasks lift and door, seeds 0–2, 2 h of
one core per seed, and the readout: the in-training curves and the end success on 50
fresh seeds. :func:`collect` reads each run folder (``config.json``, ``eval.csv``,
``metrics.json`` once finished) and its 50-seed evaluation (``RUN-eval50.json`` beside
the folder, as ``vistiff eval RUN --episodes 50 --seed 50000 --json`` writes it, or
made by :func:`evaluate_final`), and checks each run's configuration against its
recipe's. The record keeps the curves, so :func:`render` and :func:`plot` need no run
folder: ``docs/data/reward_only.json`` is what ``docs/results.md`` is built from.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vistiff.analysis._markers import between, replace_between
from vistiff.analysis.runs import (  # noqa: F401 (FINAL_*, evaluate_final: their old home)
    FINAL_EPISODES,
    FINAL_SEED,
    eval50_path,
    evaluate_final,
    final_evaluation,
    last_row,
    read_eval_csv,
)
from vistiff.analysis.success_table import interval, resampled_success
from vistiff.errors import InvalidArgumentError

START = "<!-- reward-only:start -->"
END = "<!-- reward-only:end -->"
#: The recipe of each method's runs (the protocol's).
RECIPE_OF = {"impedance": "paper-impedance", "maple": "paper-maple"}
PROTOCOL = "docs/journal/2026-12-24-reward-only-protocol.md"
COMMAND = "vistiff runs reward-only runs/reward-only/*/ --write docs/results.md"
#: What a record that kept earlier checkouts' runs was made with.
KEEP_COMMAND = "vistiff runs reward-only runs/reward-only/*/ --keep --write docs/results.md"
FIGURE = "docs/figures/reward_only.png"


def _recipe_matches(config: dict) -> bool:
    """Whether ``config`` (a run's ``config.json``) is its method's protocol recipe's."""
    from vistiff.rl.recipes import load_recipe

    return load_recipe(RECIPE_OF[config["method"]]).made(config)


def read_run(run: Path, evaluate: bool = False) -> dict:
    """One run's entry of the record: its task, method, seed, whether its configuration
    is its recipe's, its curve, whether it finished and (finished) its 50-seed result."""
    config_file = run / "config.json"
    if not config_file.is_file():
        raise InvalidArgumentError(f"{run} is not a run folder (no config.json)")
    config = json.loads(config_file.read_text())
    if config.get("method") not in RECIPE_OF:
        raise InvalidArgumentError(f"{run}: method {config.get('method')!r} is not one of "
                                   f"{sorted(RECIPE_OF)}")
    log = read_eval_csv(run)
    finished = (run / "metrics.json").is_file()
    final = final_evaluation(run, evaluate) if finished else None
    train = last_row(run / "train.csv")
    return {"run": run.name, "task": config["task"], "method": config["method"],
            "seed": int(config["seed"]), "recipe": RECIPE_OF[config["method"]],
            "config_is_recipe": _recipe_matches(config), "finished": finished,
            "atomic_steps": train.get("atomic_steps", 0.0), "wall_s": train.get("wall_s", 0.0),
            "curve": {k: [float(v) for v in log[k]]
                      for k in ("atomic_steps", "wall_s", "success_rate")},
            "final": None if final is None else {
                "success_rate": final["success_rate"], "mean_return": final["mean_return"],
                "primitive_usage": final["primitive_usage"]}}


def collect(runs: Sequence[Path], evaluate: bool = False) -> dict:
    """The record of ``runs`` (run folders), sorted by task, method and seed."""
    if not runs:
        raise InvalidArgumentError("give at least one run folder")
    entries = sorted((read_run(Path(r), evaluate) for r in runs),
                     key=lambda e: (e["task"], e["method"], e["seed"]))
    return {"protocol": PROTOCOL, "command": COMMAND, "episodes": FINAL_EPISODES,
            "seed": FINAL_SEED, "runs": entries}


def merge(kept: dict, new: dict) -> dict:
    """``kept`` (a record) with the runs of ``new`` added, each replacing ``kept``'s run
    of the same task, method and seed: so a seed trained in a later checkout joins the
    record without the earlier run folders."""
    def key(e: dict) -> tuple:
        return e["task"], e["method"], e["seed"]

    fresh = {key(e) for e in new["runs"]}
    runs = [e for e in kept["runs"] if key(e) not in fresh] + list(new["runs"])
    return {**new, "command": KEEP_COMMAND, "runs": sorted(runs, key=key)}


def _resampled(rates: list[float], episodes: int) -> np.ndarray:
    """The success table's resampled means over seeds × episodes (fraction), from a
    generator seeded alike for every group, so that a group's interval does not move
    when another group's runs are added."""
    return resampled_success(np.asarray(rates, dtype=float), np.random.default_rng(0),
                             episodes)


def summarise(record: dict) -> list[dict]:
    """Per task and method over the finished runs: seeds, each seed's end success
    (fraction), the success mean and sd over seeds (%), its 95 % interval over seeds ×
    episodes (%; seeds resampled, then each seed's episodes, as in the success table),
    and the atomic steps."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for e in record["runs"]:
        groups.setdefault((e["task"], e["method"]), []).append(e)
    out = []
    for (task, method), entries in groups.items():
        done = [e for e in entries if e["final"] is not None]
        rates = [float(e["final"]["success_rate"]) for e in done]
        low, high = (interval(_resampled(rates, record["episodes"])) if done
                     else (np.nan, np.nan))
        out.append({"task": task, "method": method, "recipe": RECIPE_OF[method],
                    "seeds": len(done), "runs": len(entries), "rates": rates,
                    "mean": 100 * float(np.mean(rates)) if done else np.nan,
                    "sd": 100 * float(np.std(rates, ddof=1)) if len(done) > 1 else np.nan,
                    "low": 100 * low, "high": 100 * high,
                    "steps": [int(e["atomic_steps"]) for e in done]})
    return out


def claims(rows: list[dict], episodes: int = FINAL_EPISODES) -> list[str]:
    """Impedance against MAPLE per task, one Markdown bullet each, from
    :func:`summarise`'s rows: the success difference (impedance − MAPLE) with its 95 %
    interval over seeds × episodes; "holds" or "does not hold" only where that interval
    excludes 0, as in the success table."""
    by = {(r["task"], r["method"]): r for r in rows}
    lines = []
    for task in sorted({r["task"] for r in rows}):
        imp, mpl = by.get((task, "impedance")), by.get((task, "maple"))
        if not (imp and mpl and imp["seeds"] and mpl["seeds"]):
            continue
        rng = np.random.default_rng(0)  # one stream for both, so their draws are apart
        a, b = (resampled_success(np.asarray(r["rates"], dtype=float), rng, episodes)
                for r in (imp, mpl))
        low, high = interval(a - b)
        if low > 0:
            verdict = "impedance better: holds (the interval lies above 0)"
        elif high < 0:
            verdict = "impedance better: does not hold (the interval lies below 0)"
        else:
            verdict = "impedance better: within noise (the interval includes 0)"
        lines.append(f"- {task}: {imp['mean']:.0f} % against {mpl['mean']:.0f} % over "
                     f"{imp['seeds']} and {mpl['seeds']} seeds ({imp['mean'] - mpl['mean']:+.0f} "
                     f"[{100 * low:+.0f}, {100 * high:+.0f}] points); {verdict}.")
    return lines


def _thousands(n: float) -> str:
    return f"{int(n):,}".replace(",", " ")


def render(record: dict) -> str:
    """The section of ``docs/results.md`` (between :data:`START` and :data:`END`)."""
    rows = summarise(record)
    lines = [
        f"Generated by `{record['command']}` from `docs/data/reward_only.json` (protocol "
        f"fixed before the runs: `{record['protocol']}`). Recipes `paper-impedance` and "
        "`paper-maple` (MAPLE at robosuite OSC's fixed 150 N/m, the paper's baseline): no "
        "oracle demonstrations, labels or cloning, MAPLE's learner settings, 2 h of one "
        f"core per seed. End success: {record['episodes']} fresh episodes from seed "
        f"{record['seed']} per finished run; intervals: 95 % percentile bootstrap over seeds × "
        "episodes (seeds resampled, then each seed's episodes), as in the success table. "
        f"Curves: `{FIGURE}`.",
        "",
        "| task | method (recipe) | finished seeds / runs | success % (mean ± sd over "
        "seeds) | 95 % interval | atomic steps per run |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        sd = "" if np.isnan(r["sd"]) else f" ± {r['sd']:.0f}"
        mean = "–" if np.isnan(r["mean"]) else f"{r['mean']:.0f}{sd}"
        ci = "–" if np.isnan(r["low"]) else f"[{r['low']:.0f}, {r['high']:.0f}]"
        lines.append(f"| {r['task']} | {r['method']} ({r['recipe']}) | {r['seeds']} / "
                     f"{r['runs']} | {mean} | {ci} | "
                     f"{', '.join(map(_thousands, r['steps'])) or '–'} |")
    lines += ["", "| run | finished | atomic steps | wall s | best in-training success % "
              "| final success % | calls that were `atomic` | configuration is the recipe's |",
              "|---|---|---|---|---|---|---|---|"]
    for e in record["runs"]:
        final = e["final"]
        usage = ("–" if final is None
                 else f"{100 * final['primitive_usage'].get('atomic', 0):.0f} %")
        end = "–" if final is None else f"{100 * final['success_rate']:.0f}"
        best = 100 * max(e["curve"]["success_rate"], default=0)
        lines.append(f"| {e['run']} | {'yes' if e['finished'] else 'not yet'} | "
                     f"{_thousands(e['atomic_steps'])} | {e['wall_s']:.0f} | {best:.0f} | "
                     f"{end} | {usage} | {'yes' if e['config_is_recipe'] else 'NO'} |")
    missing = [f"{t}-{m}-s{s}" for t in ("lift", "door") for m in RECIPE_OF for s in range(3)
               if not any(e["task"] == t and e["method"] == m and e["seed"] == s and
                          e["finished"] for e in record["runs"])]
    lines += ["", *claims(rows, record["episodes"])]
    if missing:
        lines.append(f"- Not finished yet: {', '.join(missing)} ({len(missing)} of 12).")
    return "\n".join(lines)


def plot(record: dict, out: Path) -> Path:
    """The curves: each run's in-training success against wall-clock, one panel per
    task, one colour per method (PNG, 90 dpi)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({e["task"] for e in record["runs"]})
    fig, axes = plt.subplots(1, len(tasks), figsize=(6 * len(tasks), 3.6), squeeze=False)
    colors = {"impedance": "tab:blue", "maple": "tab:orange"}
    for ax, task in zip(axes[0], tasks, strict=True):
        for e in (e for e in record["runs"] if e["task"] == task):
            c = e["curve"]
            ax.plot(np.array(c["wall_s"]) / 60, 100 * np.array(c["success_rate"]),
                    color=colors[e["method"]], lw=1.2, marker=".", ms=3,
                    label=f"{e['method']} s{e['seed']}")
        ax.set(xlabel="wall-clock (min, one core)", ylabel="in-training success, %",
               title=f"{task}: reward only", ylim=(-5, 105))
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def write_record(record: dict, path: Path) -> Path:
    """Write ``record`` as JSON to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1) + "\n")
    return path


def read_record(path: Path) -> dict:
    """A record written by :func:`write_record`."""
    record = json.loads(Path(path).read_text())
    if not isinstance(record, dict) or "runs" not in record:
        raise InvalidArgumentError(f"{path} is not a reward-only record (no 'runs'): "
                                   f"rebuild it with `{COMMAND}`")
    return record


def replace_section(text: str, body: str) -> str:
    """``text`` with what lies between :data:`START` and :data:`END` replaced by ``body``."""
    return replace_between(text, body, START, END)


def section(text: str) -> str:
    """The body between the markers in ``text``."""
    return between(text, START, END)
