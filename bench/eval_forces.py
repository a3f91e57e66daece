"""What the force metrics of compliance cost an evaluation.

Plays each shipped impedance policy (lift, door, push, wipe) on the same episodes with
``evaluate(..., forces=False)`` (the task's meter alone, as before the metrics) and with
``forces=True`` (the 100 Hz probe of :mod:`vistiff.rl.forces`), alternating, and prints the
seconds per episode of each, the slowdown, and whether the meter's figures are identical.

    python bench/eval_forces.py --episodes 5 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import time

from vistiff.backends.policy import load_policy, policy_env
from vistiff.rl.evaluate import evaluate
from vistiff.rl.pretrained import pretrained_policy

METER_KEYS = ("success_rate", "mean_return", "peak_force", "mean_force", "controller_energy",
              "peak_object_force")


def bench(task: str, episodes: int, repeats: int, seed: int) -> dict:
    """Seconds per episode without and with the probe, for ``task``'s impedance policy."""
    settings, agent = load_policy(pretrained_policy(task, "impedance"))
    env = policy_env(settings)

    def policy(o):
        return agent.act(o, deterministic=True)

    evaluate(env, policy, 1, seed=seed, forces=False)  # warm caches and compiled code
    seconds = {False: 0.0, True: 0.0}
    meters = {}
    for _ in range(repeats):
        for forces in (False, True):
            t0 = time.perf_counter()
            res = evaluate(env, policy, episodes, seed=seed, forces=forces)
            seconds[forces] += time.perf_counter() - t0
            meters[forces] = {k: res[k] for k in METER_KEYS}
    n = episodes * repeats
    return {"off_s_per_episode": seconds[False] / n, "on_s_per_episode": seconds[True] / n,
            "slowdown": seconds[True] / seconds[False] - 1.0,
            "meter_identical": meters[False] == meters[True]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=50_000)
    args = parser.parse_args()
    out = {task: bench(task, args.episodes, args.repeats, args.seed)
           for task in ("lift", "door", "push", "wipe")}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
