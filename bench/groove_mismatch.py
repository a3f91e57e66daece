"""Does the learned groove skill survive a plant that is not the model?

For each seed, the quick groove experiment teaches and learns a skill (its own
randomised groove), which is then replayed through ``vistiff.backends.play`` on
``SimBackend("groove", seed, plant=...)`` under each plant mismatch, once as learned and
once with the load calibration (``calibrate=True``: dither at the start pose, measure
the unmodelled static load, shift the targets by K⁻¹f). "Randomised" draws a new plant
per seed: link masses ×U(0.9, 1.1) each, payload U(0, 0.5) kg, friction U(0, 0.3) Nm,
latency 1 or 2 ms, F/T bias U(−1, 1) N per axis and 0.5 N noise.

    python bench/groove_mismatch.py --seeds 5 --out bench-out/groove-mismatch

writes ``metrics.json`` (every replay) and ``report.md`` (the table, computed from it).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from rich.progress import track

from vistiff.backends import SimBackend
from vistiff.backends.play import producer
from vistiff.backends.safety import SafetyLayer
from vistiff.errors import BackendError
from vistiff.experiments import groove
from vistiff.skills import load_skill
from vistiff.tasks.groove import Groove
from vistiff.tasks.mismatch import DEFAULT, PlantMismatch

TOLERANCE = Groove.tolerance
DURATION_S = 13.0  # approach + 3 s calibration + the skill's first pass to the fixation point
FIXED = {
    "none": None,
    "link masses +10 %": PlantMismatch(mass_scale=1.1),
    "payload 0.5 kg": PlantMismatch(payload_kg=0.5),
    "joint friction 0.3 Nm": PlantMismatch(joint_friction_nm=0.3),
    "latency 2 ms": PlantMismatch(latency_steps=2),
    "default set": DEFAULT,
}


def randomised(seed: int) -> PlantMismatch:
    """One random plant (see the module docstring)."""
    rng = np.random.default_rng(10_000 + seed)
    return PlantMismatch(mass_scale=tuple(rng.uniform(0.9, 1.1, 7)),
                         payload_kg=float(rng.uniform(0, 0.5)),
                         joint_friction_nm=float(rng.uniform(0, 0.3)),
                         latency_steps=int(rng.integers(1, 3)), ft_noise_n=0.5,
                         ft_bias_n=tuple(rng.uniform(-1, 1, 3)), seed=seed)


def replay(skill_path: Path, seed: int, plant: PlantMismatch | None, calibrate: bool) -> dict:
    """One replay: reached (task success at any tick), when, peak F/T force, load found."""
    backend = SimBackend("groove", seed=seed, plant=plant)
    task = backend.task
    make = producer(load_skill(skill_path), backend.control_period, calibrate)
    trace = {"reached_at": None, "peak": 0.0, "peak_to_reach": 0.0, "closest": np.inf}

    def watch(state):
        force = float(np.linalg.norm(state.wrench[:3]))
        trace["peak"] = max(trace["peak"], force)
        if trace["reached_at"] is None:
            trace["peak_to_reach"] = max(trace["peak_to_reach"], force)
            if task.success():
                trace["reached_at"] = state.time
        if task.entered:
            trace["closest"] = min(trace["closest"], task.task_metrics()["distance_to_fixation"])
        return make(state)

    refused = None
    with backend:
        try:
            SafetyLayer(backend).run(watch, DURATION_S)
        except BackendError as exc:  # the probe refuses an unsteady reading
            refused = str(exc)
    return {"reached": trace["reached_at"] is not None, "reached_at_s": trace["reached_at"],
            "calibration_refused": refused,
            "peak_force_n": trace["peak"], "peak_force_to_reach_n": trace["peak_to_reach"],
            "closest_to_fixation_mm": 1000 * trace["closest"] if task.entered else None,
            "load_n": None if make.offset is None else make.offset.force.tolist()}


def _table(rows: list[dict]) -> str:
    lines = ["| mismatch | reached, as learned | reached, calibrated (calibration refused) | "
             "closest to the fixation point, as learned / calibrated (mm, median) | peak force "
             "until reached or end, as learned / calibrated (N, median) |",
             "|---|---|---|---|---|"]
    for name in dict.fromkeys(r["mismatch"] for r in rows):
        cells = []
        for cal in (False, True):
            sel = [r for r in rows if r["mismatch"] == name and r["calibrate"] == cal]
            close = [r["closest_to_fixation_mm"] for r in sel
                     if r["closest_to_fixation_mm"] is not None]
            cells.append((sum(r["reached"] for r in sel), len(sel),
                          float(np.median(close)) if close else float("nan"),
                          float(np.median([r["peak_force_to_reach_n"] for r in sel]))))
        (a, n, ca, fa), (b, _, cb, fb) = cells
        refused = sum(r["calibration_refused"] is not None for r in rows
                      if r["mismatch"] == name and r["calibrate"])
        lines.append(f"| {name} | {a}/{n} | {b}/{n} ({refused}) | {ca:.1f} / {cb:.1f} | "
                     f"{fa:.1f} / {fb:.1f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("bench-out/groove-mismatch"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in track(range(args.seeds), description="groove skills under mismatch"):
            groove.run(Path(tmp) / str(seed), quick=True, seed=seed, show_progress=False)
            skill = Path(tmp) / str(seed) / "skill.npz"
            for name, plant in {**FIXED, "randomised": randomised(seed)}.items():
                for cal in (False, True):
                    rows.append({"seed": seed, "mismatch": name, "calibrate": cal,
                                 **replay(skill, seed, plant, cal)})
    (args.out / "metrics.json").write_text(json.dumps({"replays": rows}, indent=2))
    report = (f"# The groove skill under plant mismatch\n\n{args.seeds} seeds (a skill "
              f"learned per seed), {DURATION_S:g} s replays; reached = the task's success "
              f"held at some tick (within {1000 * TOLERANCE:g} mm of the fixation point, "
              f"entered from the open end).\n\n{_table(rows)}\n")
    (args.out / "report.md").write_text(report)
    print(report)


if __name__ == "__main__":
    main()
