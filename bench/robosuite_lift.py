"""Reference benchmark: robosuite ``Lift`` against vistiff ``Lift``, env step for env step.

Measures how fast robosuite 1.5.2 simulates its ``Lift`` task with a Panda arm
driven by the OSC_POSE controller in ``variable_kp`` impedance mode, and how fast
vistiff's ``vistiff/Lift-v0`` environment runs with random actions at the same
20 Hz policy rate, so that the two variable-impedance loops are compared on the
same work: one env step of each is a policy step of the same task with the
controller in the loop, observations and reward included.

Why a separate virtual environment?  robosuite 1.5.2 requires MuJoCo 3.3.x,
whereas vistiff targets MuJoCo 4.0.x.  The two cannot share one interpreter,
so this script creates (or reuses) its own venv -- by default
``~/.cache/vistiff/robosuite-venv`` -- installs ``robosuite==1.5.2``,
``mujoco>=3.3,<3.4`` and numpy into it, and runs the measurement there in a
subprocess.  The project's own venv is never touched.  PyTorch is not needed
by robosuite 1.5.2; should any dependency try to pull it in, robosuite is
installed with ``--no-deps`` and its requirements are installed explicitly.

Setup measured (robosuite defaults unless stated):

* physics timestep 0.002 s (``robosuite.macros.SIMULATION_TIMESTEP``,
  verified against ``model.opt.timestep`` at run time);
* ``control_freq=20`` -> 25 physics steps per env step; robosuite
  recomputes the controller torques at every physics step (500 Hz);
* no renderer, no offscreen renderer, no camera observations;
* uniform random actions: a draw in ``[-1, 1]`` per action dimension, mapped
  linearly onto robosuite's action spec.  For the pose deltas and the gripper
  that spec *is* ``[-1, 1]``; the six ``variable_kp`` gains are raw values
  with spec ``kp_limits = [0, 300]`` (robosuite only clips them), so they are
  drawn in ``[0, 300]`` -- feeding them ``[-1, 1]`` would leave the arm limp;
* the env is reset whenever it reports ``done`` (horizon 1000); reset time is
  excluded from ``wall_s`` and reported apart;
* robosuite's default ``lite_physics=True`` (``mj_step1``/``mj_step2`` split).

Real-time factor = simulated seconds / wall seconds, where simulated seconds
= env steps / control_freq.  A raw ``mujoco.mj_step`` rate on the same
model/data is measured for reference (physics only, no controller, no
observation processing).

The vistiff side runs in this interpreter: ``gymnasium.make("vistiff/Lift-v0")``
at each ``--timesteps`` physics step (default 2 ms, robosuite's, and 1 ms,
vistiff's own; the impedance controller runs at every physics step), uniform
random actions in ``[-1, 1]`` (the env maps the stiffness part into the task's
range), reset on ``terminated`` or ``truncated`` with the reset time excluded,
as on the robosuite side.  ``--vistiff-only`` skips robosuite (no venv is made).

Usage::

    python bench/robosuite_lift.py --steps 500 --json /tmp/robosuite_lift.json
    python bench/robosuite_lift.py --vistiff-only --steps 200
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROBOSUITE_REQ = "robosuite==1.5.2"
MUJOCO_REQ = "mujoco>=3.3,<3.4"
NUMPY_REQ = "numpy"
DEFAULT_VENV = Path.home() / ".cache" / "vistiff" / "robosuite-venv"

# robosuite 1.5.2's install_requires, minus anything torch-related; used only
# when a plain install would drag PyTorch in.
ROBOSUITE_DEPS_NO_TORCH = [
    "numba>=0.49.1",
    "scipy>=1.2.3",
    "mink==0.0.5",
    "qpsolvers[quadprog]>=4.3.1",
    "Pillow",
    "opencv-python",
    "pynput",
    "termcolor",
    "pytest",
    "tqdm",
]

# Runs inside the robosuite venv.  Reads a JSON config from argv[1] and prints
# one JSON result line prefixed with cfg["tag"] (RESULT_TAG).
RESULT_TAG = "ROBOSUITE_LIFT_RESULT "
MEASURE_PROGRAM = r"""
import json
import sys
import time

import mujoco
import numpy as np
import robosuite
from robosuite import load_composite_controller_config, macros

cfg = json.loads(sys.argv[1])
rng = np.random.default_rng(cfg["seed"])

ctrl_cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
arm = ctrl_cfg["body_parts"]["right"]
assert arm["type"] == "OSC_POSE", arm["type"]
arm["impedance_mode"] = "variable_kp"

env = robosuite.make(
    "Lift",
    robots="Panda",
    controller_configs=ctrl_cfg,
    has_renderer=False,
    has_offscreen_renderer=False,
    use_camera_obs=False,
    control_freq=cfg["control_freq"],
)
osc = env.robots[0].part_controllers["right"]
assert type(osc).__name__ == "OperationalSpaceController", type(osc)
assert osc.impedance_mode == "variable_kp", osc.impedance_mode
timestep = float(env.sim.model.opt.timestep)
assert abs(timestep - 0.002) < 1e-12, timestep
assert abs(macros.SIMULATION_TIMESTEP - timestep) < 1e-12
physics_per_env_step = int(env.control_timestep / env.model_timestep)
# variable_kp action = [6 raw kp values, 6 pose deltas, 1 gripper].  The kp
# part is NOT normalised (spec is kp_limits = [0, 300]) and is only clipped,
# so a normalised draw u in [-1, 1] is mapped linearly onto the action spec.
low, high = (np.asarray(a, dtype=float) for a in env.action_spec)
action_dim = int(env.action_dim)
assert action_dim == 13 and low.shape == (13,), (action_dim, low)
assert np.all(low[6:] == -1.0) and np.all(high[6:] == 1.0), (low, high)

env.reset()
resets = 0
reset_wall = 0.0


def run(n, timed):
    global resets, reset_wall
    step_wall = 0.0
    for _ in range(n):
        u = rng.uniform(-1.0, 1.0, size=action_dim)
        action = low + (u + 1.0) * 0.5 * (high - low)
        t0 = time.perf_counter()
        _, _, done, _ = env.step(action)
        step_wall += time.perf_counter() - t0
        if done:
            t0 = time.perf_counter()
            env.reset()
            if timed:
                reset_wall += time.perf_counter() - t0
                resets += 1
    return step_wall


run(cfg["warmup"], timed=False)
wall = run(cfg["steps"], timed=True)

model = env.sim.model._model
data = env.sim.data._data
n_raw = cfg["raw_steps"]
for _ in range(min(500, n_raw)):
    mujoco.mj_step(model, data)
t0 = time.perf_counter()
for _ in range(n_raw):
    mujoco.mj_step(model, data)
raw_wall = time.perf_counter() - t0

sim_s = cfg["steps"] / cfg["control_freq"]
physics_steps = cfg["steps"] * physics_per_env_step
out = {
    "robosuite_version": robosuite.__version__,
    "mujoco_version": mujoco.__version__,
    "python_version": sys.version.split()[0],
    "env": "Lift",
    "robot": "Panda",
    "controller": arm["type"],
    "impedance_mode": osc.impedance_mode,
    "lite_physics": bool(env.lite_physics),
    "horizon": int(env.horizon),
    "action_dim": action_dim,
    "kp_limits": [float(low[0]), float(high[0])],
    "timestep_s": timestep,
    "control_freq_hz": cfg["control_freq"],
    "physics_steps_per_env_step": physics_per_env_step,
    "controller_rate_hz": 1.0 / timestep,
    "warmup_env_steps": cfg["warmup"],
    "env_steps": cfg["steps"],
    "resets": resets,
    "reset_wall_s": reset_wall,
    "wall_s": wall,
    "sim_s": sim_s,
    "real_time_factor": sim_s / wall,
    "env_steps_per_s": cfg["steps"] / wall,
    "physics_steps_per_s": physics_steps / wall,
    "raw_mj_steps": n_raw,
    "raw_mj_step_per_s": n_raw / raw_wall,
    "raw_real_time_factor": n_raw * timestep / raw_wall,
}
env.close()
print(cfg["tag"] + json.dumps(out), flush=True)
"""


def venv_python(venv_dir: Path) -> Path:
    """Return the interpreter path inside ``venv_dir``."""
    return venv_dir / "bin" / "python"


def robosuite_importable(py: Path) -> bool:
    """True if ``py`` exists and can import robosuite 1.5.2 with MuJoCo 3.3."""
    if not py.exists():
        return False
    check = (
        "import mujoco, robosuite, numpy; "
        "assert robosuite.__version__ == '1.5.2', robosuite.__version__; "
        "assert mujoco.__version__.startswith('3.3.'), mujoco.__version__"
    )
    res = subprocess.run([str(py), "-c", check], check=False, capture_output=True, text=True)
    return res.returncode == 0


def pip(py: Path, *args: str) -> None:
    """Run ``pip`` of the venv interpreter ``py``, failing loudly."""
    cmd = [str(py), "-m", "pip", "--disable-pip-version-check", *args]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def plan_pulls_torch(py: Path, reqs: list[str]) -> bool:
    """Dry-run the install and report whether PyTorch would be installed."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        pip(py, "install", "--quiet", "--dry-run", "--report", str(report), *reqs)
        data = json.loads(report.read_text())
    names = {item["metadata"]["name"].lower() for item in data.get("install", [])}
    return any(n == "torch" or n.startswith("torch") for n in names)


def ensure_venv(venv_dir: Path) -> Path:
    """Create/reuse the robosuite venv and return its interpreter."""
    py = venv_python(venv_dir)
    if robosuite_importable(py):
        print(f"reusing venv {venv_dir}", flush=True)
        return py
    print(f"creating venv {venv_dir}", flush=True)
    venv_dir.parent.mkdir(parents=True, exist_ok=True)
    cmd = ["python3", "-m", "venv", "--clear", str(venv_dir)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    reqs = [ROBOSUITE_REQ, MUJOCO_REQ, NUMPY_REQ]
    if plan_pulls_torch(py, reqs):
        print("dependency resolution pulls torch; installing with --no-deps", flush=True)
        pip(py, "install", MUJOCO_REQ, NUMPY_REQ, *ROBOSUITE_DEPS_NO_TORCH)
        pip(py, "install", "--no-deps", ROBOSUITE_REQ)
    else:
        pip(py, "install", *reqs)
    if not robosuite_importable(py):
        raise SystemExit(f"robosuite not importable in {venv_dir} after install")
    torch_check = (
        "import importlib.util, sys; sys.exit(importlib.util.find_spec('torch') is not None)"
    )
    if subprocess.run([str(py), "-c", torch_check], check=False).returncode != 0:
        raise SystemExit(f"torch ended up in {venv_dir}; refusing to benchmark")
    return py


def measure(py: Path, steps: int, warmup: int, raw_steps: int, seed: int) -> dict[str, Any]:
    """Run the inline measurement program in the robosuite venv."""
    cfg = {
        "steps": steps,
        "warmup": warmup,
        "raw_steps": raw_steps,
        "seed": seed,
        "control_freq": 20,
        "tag": RESULT_TAG,
    }
    res = subprocess.run(
        [str(py), "-c", MEASURE_PROGRAM, json.dumps(cfg)],
        check=False,
        capture_output=True,
        text=True,
    )
    for line in res.stdout.splitlines():
        if line.startswith(RESULT_TAG):
            return json.loads(line[len(RESULT_TAG) :])
    sys.stderr.write(res.stdout)
    sys.stderr.write(res.stderr)
    raise SystemExit(f"measurement failed (exit code {res.returncode})")


def measure_vistiff(steps: int, warmup: int, raw_steps: int, seed: int, timestep: float,
                    control_freq: int = 20) -> dict[str, Any]:
    """Time ``vistiff/Lift-v0`` with uniform random actions, as the robosuite side is timed.

    Parameters
    ----------
    steps, warmup : int
        Timed and untimed env (policy) steps.
    raw_steps : int
        Bare ``mujoco.mj_step`` calls on the env's model and data afterwards, for reference.
    seed : int
        Seed of the env's first reset and of the actions.
    timestep : float
        Physics step, s; the impedance controller runs at every one.
    control_freq : int
        Policy rate, Hz.

    Returns
    -------
    dict
        The keys :func:`print_table` reads, as the robosuite side reports them.
    """
    import gymnasium as gym
    import mujoco
    import numpy as np

    import vistiff

    env = gym.make("vistiff/Lift-v0", control_hz=float(control_freq),
                   task_options={"timestep": timestep})
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    resets, reset_wall = 0, 0.0

    def run(n: int, timed: bool) -> float:
        nonlocal resets, reset_wall
        step_wall = 0.0
        for _ in range(n):
            action = rng.uniform(-1.0, 1.0, size=env.action_space.shape)
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            step_wall += time.perf_counter() - t0
            if terminated or truncated:
                t0 = time.perf_counter()
                env.reset()
                if timed:
                    reset_wall += time.perf_counter() - t0
                    resets += 1
        return step_wall

    run(warmup, timed=False)  # compiles the controller loop outside the timing
    wall = run(steps, timed=True)
    physics_per_env_step = int(env.unwrapped.steps_per_action)
    raw_wall = _raw_wall(env.unwrapped.task.model, env.unwrapped.task.data, raw_steps)
    env.close()
    sim_s = steps / control_freq
    return {
        "vistiff_version": vistiff.__version__,
        "mujoco_version": mujoco.__version__,
        "env": "vistiff/Lift-v0",
        "robot": "Panda",
        "controller": "CartesianImpedance",
        "impedance_mode": "per-axis stiffness action",
        "timestep_s": timestep,
        "control_freq_hz": control_freq,
        "physics_steps_per_env_step": physics_per_env_step,
        "controller_rate_hz": 1.0 / timestep,
        "warmup_env_steps": warmup,
        "env_steps": steps,
        "resets": resets,
        "reset_wall_s": reset_wall,
        "wall_s": wall,
        "sim_s": sim_s,
        "real_time_factor": sim_s / wall,
        "env_steps_per_s": steps / wall,
        "physics_steps_per_s": steps * physics_per_env_step / wall,
        "raw_mj_steps": raw_steps,
        "raw_mj_step_per_s": raw_steps / raw_wall,
        "raw_real_time_factor": raw_steps * timestep / raw_wall,
    }


def _raw_wall(model: Any, data: Any, steps: int) -> float:
    """Wall-clock of ``steps`` bare ``mj_step`` calls from where the env left the state,
    torques held, after a short warm-up, as the robosuite side measures its model."""
    import mujoco

    for _ in range(min(500, steps)):
        mujoco.mj_step(model, data)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def print_table(r: dict[str, Any]) -> None:
    """Print the results as a small two-column table."""
    version = ("robosuite", r["robosuite_version"]) if "robosuite_version" in r else (
        "vistiff", r["vistiff_version"])
    rows = [
        version,
        ("mujoco", r["mujoco_version"]),
        (
            "task",
            f"{r['env']} / {r['robot']} / {r['controller']} ({r['impedance_mode']})",
        ),
        (
            "timestep",
            f"{r['timestep_s']} s ({r['controller_rate_hz']:.0f} Hz controller)",
        ),
        (
            "control_freq",
            f"{r['control_freq_hz']} Hz ({r['physics_steps_per_env_step']} physics steps/env step)",
        ),
        (
            "env steps",
            f"{r['env_steps']} (+{r['warmup_env_steps']} warm-up, {r['resets']} resets)",
        ),
        ("wall", f"{r['wall_s']:.3f} s (+{r['reset_wall_s']:.3f} s in resets)"),
        ("simulated", f"{r['sim_s']:.3f} s"),
        ("real-time factor", f"{r['real_time_factor']:.2f}x"),
        ("env steps/s", f"{r['env_steps_per_s']:.1f}"),
        ("physics steps/s", f"{r['physics_steps_per_s']:.0f}"),
        (
            "raw mj_step/s",
            f"{r['raw_mj_step_per_s']:.0f} (RTF {r['raw_real_time_factor']:.1f}x)",
        ),
    ]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The bench's command line (``--help`` lists it)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--venv", type=Path, default=DEFAULT_VENV, help="robosuite venv path")
    parser.add_argument("--steps", type=int, default=500, help="timed env steps")
    parser.add_argument("--warmup", type=int, default=50, help="untimed warm-up env steps")
    parser.add_argument("--raw-steps", type=int, default=20000, help="raw mj_step calls")
    parser.add_argument("--seed", type=int, default=0, help="random action seed")
    parser.add_argument("--timesteps", type=float, nargs="+", default=[0.002, 0.001],
                        help="vistiff physics steps, s (default: robosuite's 2 ms and 1 ms)")
    parser.add_argument("--vistiff-only", action="store_true",
                        help="measure vistiff Lift only (no robosuite venv)")
    parser.add_argument("--json", type=Path, default=None, help="write results to this JSON file")
    return parser.parse_args(argv)


def compare(robosuite: dict[str, Any] | None,
            vistiff: list[dict[str, Any]]) -> dict[str, Any]:
    """Both sides, with each vistiff real-time factor over robosuite's (same run)."""
    out: dict[str, Any] = {"robosuite": robosuite, "vistiff": vistiff}
    if robosuite is not None:
        out["real_time_factor_vs_robosuite"] = {
            f"{1000 * v['timestep_s']:g} ms": v["real_time_factor"] / robosuite["real_time_factor"]
            for v in vistiff}
    return out


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    robosuite = None
    if not args.vistiff_only:
        py = ensure_venv(args.venv.expanduser())
        robosuite = measure(py, args.steps, args.warmup, args.raw_steps, args.seed)
        print_table(robosuite)
    vistiff = [measure_vistiff(args.steps, args.warmup, args.raw_steps, args.seed, dt)
               for dt in args.timesteps]
    for v in vistiff:
        print()
        print_table(v)
    result = compare(robosuite, vistiff)
    for rate, ratio in result.get("real_time_factor_vs_robosuite", {}).items():
        print(f"vistiff Lift at {rate} / robosuite Lift at 2 ms: {ratio:.1f}x real-time factor")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
