"""The primitive oracle's success and return against its stiffness, under reward settings.

    python scripts/oracle_stiffness.py push OUT.png --stiffness 25 50 100 200 300 400 \
        --setting "MAPLE's reward" '{}' \
        --setting "training reward" \
        '{"terminate_on_success": true, "aff_penalty": 3, "potential_shaping": 50}'

For each setting (a label and the JSON of :func:`vistiff.rl.pamdp.make_env` options) and
each stiffness (N/m), the impedance oracle plays ``--episodes`` episodes from ``--seed``
(:func:`vistiff.rl.oracle.evaluate_oracle`). Writes the figure (success at the episode's
end and mean return against stiffness, one line per setting), OUT with ``.json`` for
``.png`` holding every figure, and prints a markdown table. It shows which stiffness
the reward pays best, beside the one that succeeds most.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rich.progress import track  # noqa: E402

from vistiff.rl.oracle import evaluate_oracle  # noqa: E402


def sweep(task: str, stiffness: list[float], settings: list[tuple[str, dict]],
          episodes: int, seed: int) -> list[dict]:
    """One row per (setting, stiffness): its label, options and the oracle's figures."""
    jobs = [(label, opts, k) for label, opts in settings for k in stiffness]
    rows = []
    for label, opts, k in track(jobs, description="oracle episodes"):
        fig = evaluate_oracle(task, "impedance", episodes, seed, k, **opts)
        rows.append({"setting": label, "env_options": opts, "stiffness": k,
                     **{m: fig[m] for m in ("success_rate", "success_rate_any_step",
                                            "mean_return", "mean_force", "peak_force",
                                            "peak_object_force")}})
    return rows


def plot(rows: list[dict], task: str, episodes: int, path: Path) -> None:
    """Success and mean return against stiffness, one line per setting."""
    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8))
    for label in dict.fromkeys(r["setting"] for r in rows):
        mine = [r for r in rows if r["setting"] == label]
        ks = [r["stiffness"] for r in mine]
        ax_s.plot(ks, [100 * r["success_rate"] for r in mine], "o-", label=label)
        ax_r.plot(ks, [r["mean_return"] for r in mine], "o-", label=label)
    ax_s.set(xlabel="oracle stiffness (N/m)", ylabel=f"success, {episodes} episodes (%)",
             title=f"{task}: the oracle's success")
    ax_r.set(xlabel="oracle stiffness (N/m)", ylabel="mean return",
             title="what the reward pays")
    for ax in (ax_s, ax_r):
        ax.grid(alpha=0.3)
    ax_r.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def table(rows: list[dict]) -> str:
    """Markdown: one row per (setting, stiffness)."""
    lines = ["| setting | stiffness (N/m) | success, end / any step | mean return | "
             "mean / peak contact force | peak object force |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['setting']} | {r['stiffness']:g} | "
                     f"{100 * r['success_rate']:.0f} % / {100 * r['success_rate_any_step']:.0f} % "
                     f"| {r['mean_return']:.2f} | {r['mean_force']:.2f} N / "
                     f"{r['peak_force']:.0f} N | {r['peak_object_force']:.0f} N |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task")
    ap.add_argument("out", type=Path, help="the figure (.png); its .json goes beside it")
    ap.add_argument("--stiffness", type=float, nargs="+", required=True)
    ap.add_argument("--setting", nargs=2, action="append", metavar=("LABEL", "JSON"),
                    required=True, help="a label and make_env options as JSON")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=50_000)
    args = ap.parse_args()
    settings = [(label, json.loads(opts)) for label, opts in args.setting]
    rows = sweep(args.task, args.stiffness, settings, args.episodes, args.seed)
    plot(rows, args.task, args.episodes, args.out)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))


if __name__ == "__main__":
    main()
