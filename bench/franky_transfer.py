"""How much of a shipped policy's success survives a plant vistiff did not build?

Each shipped HRL policy (``vistiff.rl.pretrained``) plays the same episode seeds four ways,
every Command through the safety layer:

1. ``vistiff``: in vistiff's own simulation (``vistiff play RUN``), the policy reading the
   simulation's object state;
2. ``mirror``: on vistiff's simulation as a robot (:class:`~vistiff.backends.SimBackend`),
   its objects from the simulated tracker below: what the tracker and the mirror cost
   alone;
3. ``franky-sim``: through franky and libfranka's protocol against franky-sim's FR3, the
   vistiff task's table and objects added to its scene
   (:mod:`vistiff.backends.franky_scene`), the objects' poses sent over UDP by a
   simulated tracker (period 10 ms, latency 20 ms, noise 1 mm and 0.01 rad by default);
4. ``franky-sim x2``: the same with the tracker's latency and noise doubled;
5. ``franky-sim unit``: row 3 with franky's usual Cartesian damping D = 2ζ√K instead of
   the inertia-shaped damping vistiff's HRL tasks train with (``FrankyBackend(damping=)``).

Success is the vistiff task's own test. In rows 3 and 4 it runs on franky-sim's exact
object state at the episode's end (``truth``); the table also gives what the robot
believed (the test on its mirror). Object force is the robot's contact force on the task's
objects in the plant, N, sampled every 10 ms.

    python bench/franky_transfer.py --tasks lift push --episodes 20 --out bench-out/transfer

``--policy lift/impedance-randomised=RUN/policy.npz`` adds a policy of your own (e.g. one
trained with plant randomisation) as a further method of its task.

writes ``metrics.json`` (every episode) and ``report.md`` (the table, computed from it).
franky-sim runs in real time: about 20 s per episode.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from vistiff.backends.franky import FrankyBackend
from vistiff.backends.franky_scene import SceneProcess
from vistiff.backends.mirror import copy_objects
from vistiff.backends.objects import SimObjectSource
from vistiff.backends.policy import play_on_robot, play_run
from vistiff.backends.sim import SimBackend
from vistiff.rl.pretrained import pretrained_policy
from vistiff.rl.spec import make_task
from vistiff.signals.poses import UDPObjectSource

SEED = 50_000
#: The franky gripper's top speed, m/s: vistiff's fingers close in a few atomic steps.
GRIPPER_SPEED = 0.1


#: Policies played beside the shipped ones: (task, name) → policy file (``--policy``).
EXTRA: dict[tuple[str, str], Path] = {}


def policy_of(task: str, method: str) -> Path:
    """The policy file of row ``task``/``method``: an ``--policy`` one, else the shipped."""
    return EXTRA.get((task, method)) or pretrained_policy(task, method)


def extra_policy(spec: str, tasks: list[str], methods: list[str]) -> tuple[tuple[str, str],
                                                                         Path]:
    """``--policy TASK/NAME=FILE`` as ((TASK, NAME), FILE), FILE's task checked."""
    from vistiff.backends.policy import load_policy

    key, _, file = spec.partition("=")
    task, _, name = key.partition("/")
    if not (task and name and file) or "/" in name or not Path(file).is_file():
        raise SystemExit(f"--policy {spec!r}: give TASK/NAME=FILE, NAME without '/', with "
                         "an existing FILE")
    if task not in tasks or name in methods:
        raise SystemExit(f"--policy {spec!r}: TASK must be one of --tasks {tasks} and NAME "
                         f"none of --methods {methods}")
    trained_on = load_policy(Path(file))[0]["task"]
    if trained_on != task:
        raise SystemExit(f"--policy {spec!r}: {file} is a {trained_on} policy")
    return (task, name), Path(file)


def in_vistiff(task: str, method: str, episodes: int) -> dict:
    """Row 1: the policy in vistiff's simulation, through the safety layer."""
    res = play_run(policy_of(task, method), "sim", episodes, SEED)
    return {"success_rate": res["success_rate"], "believed_rate": res["success_rate"],
            "object_force_peak": res["peak_object_force"], "episodes": []}


def through_mirror(task: str, method: str, episodes: int, tracker: dict) -> dict:
    """Row 2: vistiff's simulation as the robot, the policy's objects from a tracker."""
    plant, scratch = make_task(task), make_task(task)
    source = SimObjectSource(plant, plant.tracked, period=tracker["period"],
                             latency=tracker["latency"], position_noise=tracker["noise"],
                             angle_noise=tracker["angle_noise"],
                             rng=np.random.default_rng(0))
    plant.add_step_hook(lambda _task: source.capture())  # the tracker runs all the time

    def place(seed: int) -> None:
        # As franky_scene's reset: the arm at its start joints, the objects for the seed.
        plant.robot.set_joint_positions(plant.home)
        scratch.reset(seed=seed)
        copy_objects(scratch, plant.model, plant.data)
        plant.reset_metrics()

    def judge(_seed: int) -> dict:
        return {"success": bool(plant.success()),
                "object_force_peak": plant.metrics()["peak_object_force"]}

    with SimBackend(plant) as robot:
        res = play_on_robot(policy_of(task, method), robot, source, episodes, SEED,
                            before_episode=place, after_episode=judge)
    return summary(res)


def in_franky_sim(task: str, method: str, episodes: int, tracker: dict, hosts: list[str],
                  damping: str = "inertia", progress: bool = True) -> dict:
    """Rows 3 to 5: through franky against franky-sim's FR3 and the task's scene, the
    tracker's Cartesian damping ``damping`` (:class:`~vistiff.backends.FrankyBackend`)."""
    source = UDPObjectSource(port=0)
    try:
        scene = SceneProcess(task, source.port, hosts, latency=tracker["latency"],
                             noise=tracker["noise"], angle_noise=tracker["angle_noise"],
                             period=tracker["period"])

        def after(seed: int) -> dict:
            truth = scene.truth()
            if progress:
                print(f"  {task}/{method} seed {seed}: success {truth['success']}, "
                      f"{truth['metrics']}", flush=True)
            return truth

        with scene, FrankyBackend(scene.host, gripper_speed=GRIPPER_SPEED,
                                  damping=damping) as robot:
            res = play_on_robot(policy_of(task, method), robot, source, episodes,
                                SEED, before_episode=scene.reset, after_episode=after)
    finally:
        source.close()
    out = summary(res)
    out["rejected_datagrams"] = source.rejected
    return out


def summary(res: dict) -> dict:
    """Success (the plant's test), belief (the mirror's), peak object force, holds."""
    eps = res["episodes"]
    return {"success_rate": float(np.mean([e["scene"]["success"] for e in eps])),
            "believed_rate": res["success_rate"],
            "object_force_peak": float(np.mean([e["scene"]["object_force_peak"] for e in eps])),
            "held_episodes": sum(e["held"] is not None for e in eps),
            "holds": sum(len(e["holds"]) for e in eps),
            "limits": {k: v for k, v in res["limits"].items() if v}, "episodes": eps}


def interval(rate: float, n: int) -> str:
    """Wilson 95 % interval of a success rate over ``n`` episodes, in percent."""
    ci = binomtest(round(rate * n), n).proportion_ci(0.95, method="wilson")
    return f"[{100 * ci.low:.0f}, {100 * ci.high:.0f}]"


def report(metrics: dict) -> str:
    """The table of ``metrics.json``."""
    n = metrics["episodes"]
    t = metrics["tracker"]
    lines = [
        "# Policies in vistiff and in franky-sim",
        "",
        f"{n} episodes per row, seeds {SEED}–{SEED + n - 1}, every Command through the safety "
        f"layer. Tracker: period {1000 * t['period']:.0f} ms, latency "
        f"{1000 * t['latency']:.0f} ms, noise {1000 * t['noise']:.1f} mm and "
        f"{t['angle_noise']:.3f} rad (x2: both doubled). Success: the vistiff task's test on "
        "the plant's exact state (95 % Wilson interval); believed: the same test on the "
        "robot's mirror. Object force: mean over episodes of each episode's peak, N.",
        "",
        "| task | method | where | success % | 95 % interval | believed % | object force N "
        "| episodes held | holds |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    order = ["vistiff", "mirror", "franky-sim", "franky-sim x2", "franky-sim unit"]

    def place(key: str) -> tuple:
        task, method, where = key.split("/")
        return task, method, order.index(where) if where in order else len(order)

    for key in sorted(metrics["rows"], key=place):
        row = metrics["rows"][key]
        task, method, where = key.split("/")
        lines.append(
            f"| {task} | {method} | {where} | {100 * row['success_rate']:.0f} | "
            f"{interval(row['success_rate'], n)} | {100 * row['believed_rate']:.0f} | "
            f"{row['object_force_peak']:.1f} | {row.get('held_episodes', 0)} | "
            f"{row.get('holds', 0)} |")
    load = ", ".join(f"{v:.1f}" for v in metrics["load_average"])
    lines += ["", f"Wall clock: {metrics['wall_s']:.0f} s on this machine, load average "
              f"{load} at the end; commit {metrics['commit']}."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["lift", "push"])
    parser.add_argument("--methods", nargs="+", default=["impedance", "maple"])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--latency", type=float, default=0.02)
    parser.add_argument("--noise", type=float, default=0.001)
    parser.add_argument("--angle-noise", type=float, default=0.01)
    parser.add_argument("--period", type=float, default=0.01)
    parser.add_argument("--where", nargs="+", default=["vistiff", "mirror", "franky-sim",
                                                       "franky-sim x2", "franky-sim unit"])
    parser.add_argument("--out", type=Path, default=Path("bench-out/transfer"))
    parser.add_argument("--policy", action="append", default=[], metavar="TASK/NAME=FILE",
                        help="also play this policy file as method NAME of TASK (e.g. "
                             "lift/impedance-randomised=RUN/policy.npz)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the rows of OUT/metrics.json and run only the others")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    tracker = {"period": args.period, "latency": args.latency, "noise": args.noise,
               "angle_noise": args.angle_noise}
    doubled = {**tracker, "latency": 2 * args.latency, "noise": 2 * args.noise,
               "angle_noise": 2 * args.angle_noise}
    hosts = iter([f"127.0.{i}.{j}" for i in range(50, 60) for j in range(1, 255)])
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, check=False).stdout.strip() or "unknown"
    metrics: dict = {"episodes": args.episodes, "tracker": tracker, "rows": {},
                     "commit": commit}
    if args.resume and (args.out / "metrics.json").exists():
        metrics = json.loads((args.out / "metrics.json").read_text())
        if metrics["episodes"] != args.episodes or metrics["tracker"] != tracker:
            raise SystemExit(f"{args.out}/metrics.json ran {metrics['episodes']} episodes with "
                             f"tracker {metrics['tracker']}: resume it with the same")
        metrics["commit"] = commit
    for spec in args.policy:
        EXTRA.update([extra_policy(spec, args.tasks, args.methods)])
    for task in args.tasks:
        for method in [*args.methods, *(n for t, n in EXTRA if t == task)]:
            for where in args.where:
                done = metrics["rows"].get(f"{task}/{method}/{where}")
                if done is not None:
                    if done.get("policy", str(policy_of(task, method))) != str(
                            policy_of(task, method)):
                        raise SystemExit(f"{task}/{method}/{where} in {args.out} played "
                                         f"{done['policy']}: resume with the same file")
                    continue
                print(f"{task}/{method}/{where} …", flush=True)
                t_row = time.perf_counter()
                if where == "vistiff":
                    row = in_vistiff(task, method, args.episodes)
                elif where == "mirror":
                    row = through_mirror(task, method, args.episodes, tracker)
                else:
                    row = in_franky_sim(task, method, args.episodes,
                                        doubled if where.endswith("x2") else tracker,
                                        [next(hosts) for _ in range(8)],
                                        "unit" if where.endswith("unit") else "inertia")
                row["wall_s"] = time.perf_counter() - t_row
                row["policy"] = str(policy_of(task, method))
                metrics["rows"][f"{task}/{method}/{where}"] = row
                metrics["wall_s"] = sum(r.get("wall_s", 0.0) for r in metrics["rows"].values())
                metrics["load_average"] = os.getloadavg()
                (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2,
                                                                  default=float))
    (args.out / "report.md").write_text(report(metrics))
    print(report(metrics))


if __name__ == "__main__":
    main()
