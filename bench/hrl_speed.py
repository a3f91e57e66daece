"""HRL speed: primitive-environment throughput against the bare controlled task, and the
cost of one hybrid-SAC update at each shipped recipe's settings against its floor.

Both are ratios measured in the same run: atomic steps of the PAMDP environment under
random primitive calls, against replaying the Commands and physics steps those calls
sent straight into ``task.step`` (the same states and contacts: what the primitives add
on top of the controller is their Python stage logic, power sampling and affordances),
and a MAPLE update against a CPU-preset update.

Per shipped recipe (one thread, a synthetic batch of the recipe's sizes, median of
``--repeats`` timings after a warm-up, all contestants timed in turn so that the load
of the machine hits them alike): the hybrid-SAC update; its floor, the matrix products
that very update runs (forward and backward, recorded from one update and replayed
alone); all of that update's operators replayed alone in the same way, which is the
update less autograd's bookkeeping and the modules' and optimiser's Python; a plain
two-critic SAC update of the same sizes, with its own floor; and, with ``--reference``,
the update of another ``HybridSAC`` implementation (e.g. ``tests/sac_reference.py``,
the unfused one) with its own floor.

Usage::

    python bench/hrl_speed.py [--task lift] [--json out.json] [--runs RUN...]
        [--recipes NAME...] [--repeats 100] [--reference tests/sac_reference.py] [--no-env]

``--runs`` also splits finished one-process training runs' wall-clock into updates
(their count times one update at the run's own settings, timed here) and the rest.
``--profile`` adds, per recipe, where the update's own CPU time goes under
``torch.profiler`` (self time of the matrix products, the layer norms, the ReLUs, Adam
and everything else; the profiler's own cost per call falls in the last), which bounds
what removing everything but the products could gain.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vistiff.rl.pamdp import make_env
from vistiff.rl.primitives import TaskDrive


class _Recorder(TaskDrive):
    """The task's own drive, logging every Command and physics step it passes on."""

    def __init__(self, task) -> None:
        super().__init__(task)
        self.log: list[tuple[str, object]] = []

    def command(self, cmd) -> None:
        self.log.append(("command", cmd))
        super().command(cmd)

    def step(self, n: int) -> None:
        self.log.append(("step", n))
        super().step(n)


def _episode(env, seed: int) -> int:
    """One episode of uniformly random primitive calls; its atomic steps."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    done = False
    while not done:
        action = (int(rng.integers(len(env.names))), rng.uniform(-1, 1, env.max_params))
        *_, term, trunc, _ = env.step(action)
        done = term or trunc
    return env.steps


def _replay(env, seed: int, log: list) -> float:
    """Reset to ``seed`` and send ``log`` straight to the task; the seconds it took."""
    t = env.task
    env.reset(seed=seed)
    start = time.perf_counter()
    for kind, arg in log:
        if kind == "command":
            t.controller.command(arg)
        else:
            t.step(arg)
    return time.perf_counter() - start


def env_throughput(task: str, episodes: int) -> dict:
    """Atomic steps per second of random primitive calls, against replaying the very
    Commands and physics steps they sent straight into ``task.step`` (same states, same
    contacts: the difference is what the primitives add). Each episode is timed and then
    replayed at once, so that drifts of the machine's speed hit both sides alike; the
    primitive side also pays for the logging."""
    env = make_env(task, seed=0)
    _episode(env, 2**31 - 1)  # compile and warm up before timing
    lib, t = env.library, env.task
    steps, prim_s, bare_s = 0, 0.0, 0.0
    for ep in range(episodes):
        lib.drive = _Recorder(t)
        start = time.perf_counter()
        steps += _episode(env, ep)
        prim_s += time.perf_counter() - start
        final = t.data.qpos.copy()
        bare_s += _replay(env, ep, lib.drive.log)
        # The replay went through the same states: like is compared with like.
        np.testing.assert_allclose(t.data.qpos, final, atol=1e-9)
    prim, bare = steps / prim_s, steps / bare_s
    return {"task": task, "primitive_atomic_steps_per_s": prim,
            "bare_atomic_steps_per_s": bare, "ratio": prim / bare}


def update_ms(obs_dim: int, n: int, p: int, preset: dict, repeats: int = 10,
              labels: int = 0) -> float:
    """Milliseconds per hybrid-SAC update with ``preset`` (one thread, a synthetic batch,
    with ``labels`` oracle labels to clone besides, as ``--oracle-labels`` adds)."""
    import torch

    from vistiff.rl.sac import HybridSAC, SACConfig

    torch.set_num_threads(1)
    cfg = SACConfig.from_dict(preset)
    agent, b = HybridSAC(obs_dim, n, p, cfg), cfg.batch_size
    batch = {"obs": torch.randn(b, obs_dim), "k": torch.randint(0, n, (b,)),
             "params": torch.rand(b, p) * 2 - 1, "reward": torch.randn(b),
             "next_obs": torch.randn(b, obs_dim), "done": torch.zeros(b),
             "kept": torch.arange(b) < b // 4}  # a quarter demonstrations (bc_weight)
    if labels:
        batch.update({"label_obs": torch.randn(labels, obs_dim),
                      "label_k": torch.randint(0, n, (labels,)),
                      "label_params": torch.rand(labels, p) * 2 - 1})
    agent.update(batch)
    start = time.perf_counter()
    for _ in range(repeats):
        agent.update(batch)
    return 1000 * (time.perf_counter() - start) / repeats


def update_cost(obs_dim: int, n: int, p: int, repeats: int = 10) -> dict:
    """Milliseconds per hybrid-SAC update for the MAPLE and CPU presets (one thread)."""
    from vistiff.rl.sac import SAC_PRESETS

    out = {f"{preset}_ms_per_update": update_ms(obs_dim, n, p, SAC_PRESETS[preset], repeats)
           for preset in ("maple", "cpu")}
    out["maple_over_cpu"] = out["maple_ms_per_update"] / out["cpu_ms_per_update"]
    return out


def synthetic_batch(obs_dim: int, n: int, p: int, b: int, labels: int = 0,
                    horizon: bool = False) -> dict:
    """A batch of ``b`` random transitions (see ``HybridSAC.update``), a quarter of them
    demonstrations, with ``labels`` oracle labels and n-step ``horizon`` (1–3) if asked."""
    import torch

    batch = {"obs": torch.randn(b, obs_dim), "k": torch.randint(0, n, (b,)),
             "params": torch.rand(b, p) * 2 - 1, "reward": torch.randn(b),
             "next_obs": torch.randn(b, obs_dim), "done": torch.zeros(b),
             "kept": torch.arange(b) < b // 4}
    if labels:
        batch.update({"label_obs": torch.randn(labels, obs_dim),
                      "label_k": torch.randint(0, n, (labels,)),
                      "label_params": torch.rand(labels, p) * 2 - 1})
    if horizon:
        batch["horizon"] = torch.randint(1, 4, (b,)).float()
    return batch


_MATMULS = {"mm", "addmm", "bmm", "baddbmm", "addbmm", "mv", "addmv", "dot",
            "_addmm_activation"}


def op_tape(fn: Callable[[], object], ops: set[str] | None = None) -> list[tuple]:
    """The aten operators that ``fn()`` dispatches below autograd (backward included), in
    order, each as (op, args, kwargs) with every tensor replaced by its (size, stride,
    dtype): those named in ``ops``, or all but the profiler's annotations."""
    import torch
    from torch.utils._python_dispatch import TorchDispatchMode

    def spec(x):
        if isinstance(x, list | tuple):
            return [spec(y) for y in x]
        if not isinstance(x, torch.Tensor):
            return x
        if not x.dtype.is_floating_point:  # indices and masks: shapes depend on the values
            return ("value", x.clone())
        return ("tensor", tuple(x.shape), x.stride(), x.dtype)

    class Tape(TorchDispatchMode):
        def __init__(self) -> None:
            super().__init__()
            self.ops: list[tuple] = []

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            kwargs = kwargs or {}
            name = func.overloadpacket.__name__
            keep = name in ops if ops is not None else not name.startswith("_record_function")
            if keep:
                self.ops.append((func, tuple(map(spec, args)),
                                 {k: spec(v) for k, v in kwargs.items()}))
            return func(*args, **kwargs)

    with Tape() as tape:
        fn()
    return tape.ops


def matmul_tape(fn: Callable[[], object]) -> list[tuple]:
    """The matrix products (aten ``mm``, ``addmm``, ``bmm`` …, backward included) that
    ``fn()`` runs: :func:`op_tape` of :data:`_MATMULS`."""
    return op_tape(fn, _MATMULS)


def replay(tape: list[tuple]) -> Callable[[], None]:
    """A function that runs the operators of :func:`op_tape` alone, on operands of the
    recorded sizes and strides (allocated once): floats uniform in [0.5, 1.5), so that
    no logarithm or root meets a negative; integers and booleans (indices, masks) as
    recorded."""
    import torch

    def make(x):
        if isinstance(x, list):
            return [make(y) for y in x]
        if isinstance(x, tuple) and x[:1] == ("value",):
            return x[1]
        if isinstance(x, tuple) and x[:1] == ("tensor",):
            span = 1 + sum((n - 1) * st for n, st in zip(x[1], x[2], strict=True))
            return (torch.rand(span, dtype=x[3]) + 0.5).as_strided(x[1], x[2])  # broadcasts
        return x

    ops = [(f, [make(a) for a in args], {k: make(v) for k, v in kw.items()})
           for f, args, kw in tape]

    def run() -> None:
        for f, args, kw in ops:
            f(*args, **kw)
    return run


def tape_gflop(tape: list[tuple]) -> float:
    """Floating-point operations (GFLOP, 2 per multiply-add) of the recorded products."""
    total = 0
    for _op, args, _ in tape:
        shapes = [a[1] for a in args if isinstance(a, tuple) and a[:1] == ("tensor",)]
        a, b = shapes[-2], shapes[-1]  # the two factors come last (addmm: bias first)
        total += 2 * int(np.prod(a)) * b[-1]
    return total / 1e9


def race(fns: dict[str, Callable[[], object]], repeats: int, warmup: int = 5
         ) -> dict[str, float]:
    """Median milliseconds of each function, timed in turn ``repeats`` times after
    ``warmup`` calls each, so that a drift of the machine's speed hits all alike."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: 1000 * float(np.median(t)) for name, t in times.items()}


class PlainSAC:
    """A plain two-critic SAC learner (tanh-Gaussian actor, twin LayerNorm critics with
    Polyak targets, learned temperature), one module per network as usually written:
    the reference for what an update of given sizes costs without primitives.

    Parameters
    ----------
    obs_dim, act_dim, hidden : int
        Sizes; ``act_dim`` K + P gives critics as wide as the hybrid ones (the batch's
        one-hot primitive and params are its action).
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: int) -> None:
        import torch
        from torch import nn

        def mlp(n_in: int, n_out: int, ln: bool) -> nn.Sequential:
            def block(n: int) -> list[nn.Module]:
                return [nn.Linear(n, hidden), *([nn.LayerNorm(hidden)] if ln else []),
                        nn.ReLU()]
            return nn.Sequential(*block(n_in), *block(hidden), nn.Linear(hidden, n_out))

        self.a = act_dim
        self.actor = mlp(obs_dim, 2 * act_dim, False)
        self.qs = [mlp(obs_dim + act_dim, 1, True) for _ in range(2)]
        self.targets = [mlp(obs_dim + act_dim, 1, True) for _ in range(2)]
        for q, t in zip(self.qs, self.targets, strict=True):
            t.load_state_dict(q.state_dict())
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=1e-4)
        self.opt_q = torch.optim.Adam([p for q in self.qs for p in q.parameters()], lr=1e-4)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=1e-4)

    def _sample(self, obs):
        """Reparameterised tanh-squashed actions (B, A) and their log-probabilities (B,)
        (up to a constant)."""
        import torch
        from torch.nn import functional as F

        mean, log_std = self.actor(obs).chunk(2, -1)
        log_std = log_std.clamp(-20, 2)
        u = mean + log_std.exp() * torch.randn_like(mean)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std).sum(-1)
        return torch.tanh(u), logp - (2 * (math.log(2.0) - u - F.softplus(-2 * u))).sum(-1)

    def update(self, batch: dict) -> None:
        """One step of the critics, the actor, the temperature and the targets."""
        import torch

        obs, nxt = batch["obs"], batch["next_obs"]
        alpha = self.log_alpha.exp().detach()
        act = torch.cat((torch.eye(self.a - batch["params"].shape[1])[batch["k"]],
                         batch["params"]), -1)
        with torch.no_grad():
            a2, logp2 = self._sample(nxt)
            x2 = torch.cat((nxt, a2), -1)
            q2 = torch.min(*(t(x2) for t in self.targets)).squeeze(-1) - alpha * logp2
            y = batch["reward"] + 0.99 * (1 - batch["done"]) * q2
        x = torch.cat((obs, act), -1)
        q_loss = sum(((q(x).squeeze(-1) - y) ** 2).mean() for q in self.qs)
        self.opt_q.zero_grad()
        q_loss.backward()
        self.opt_q.step()
        a, logp = self._sample(obs)
        xa = torch.cat((obs, a), -1)
        pi_loss = (alpha * logp - torch.min(*(q(xa) for q in self.qs)).squeeze(-1)).mean()
        self.opt_actor.zero_grad()
        pi_loss.backward()
        self.opt_actor.step()
        alpha_loss = -(self.log_alpha * (logp.detach() - self.a)).mean()
        self.opt_alpha.zero_grad()
        alpha_loss.backward()
        self.opt_alpha.step()
        with torch.no_grad():
            for q, t in zip(self.qs, self.targets, strict=True):
                for p, pt in zip(q.parameters(), t.parameters(), strict=True):
                    pt.lerp_(p, 0.005)


def shipped_recipes() -> list[str]:
    """The recipes that made the pretrained policies."""
    from vistiff.rl.recipes import RECIPES, load_recipe

    return [name for name in RECIPES if load_recipe(name).shipped]


def _load_reference(path: Path):
    """The ``HybridSAC`` class of the Python file at ``path``."""
    spec = importlib.util.spec_from_file_location("hybrid_sac_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.HybridSAC


def recipe_batch(name: str) -> tuple:
    """Recipe ``name``'s training configuration, the learner's sizes (obs_dim, K, P) on
    its task's environment, and a synthetic batch of its batch size (with its oracle
    labels and n-step horizons where the recipe has them)."""
    from vistiff.rl.recipes import load_recipe

    recipe = load_recipe(name)
    cfg = recipe.config(recipe.task)
    env = make_env(**cfg.env_kwargs())
    dims = (env.observation_space.shape[0], len(env.names), env.max_params)
    batch = synthetic_batch(*dims, cfg.sac.batch_size,
                            cfg.labels_per_batch(cfg.sac.batch_size), cfg.n_step > 1)
    return cfg, dims, batch


def recipe_update(name: str, repeats: int, reference: Path | None = None) -> dict:
    """One hybrid-SAC update at recipe ``name``'s settings (one thread): its median
    milliseconds, its floor (its matrix products alone), all its operators replayed alone
    (``update_kernels``: the update without autograd's bookkeeping, the modules' and the
    optimiser's Python), a plain SAC update of the same sizes with its own floor, and with
    ``reference`` that implementation's update and floor; each one's ratio to its floor
    and its floor's GFLOP."""
    import torch

    from vistiff.rl.sac import HybridSAC

    torch.set_num_threads(1)
    cfg, dims, batch = recipe_batch(name)
    agents = {"update": HybridSAC(*dims, cfg.sac),
              "plain_sac": PlainSAC(dims[0], dims[1] + dims[2], cfg.sac.hidden)}
    if reference is not None:
        agents["reference"] = _load_reference(reference)(*dims, cfg.sac)
    fns, tapes = {}, {}
    for key, agent in agents.items():
        fns[key] = lambda agent=agent: agent.update(batch)
        agent.update(batch)  # a first update (lazy optimiser state) before recording
        tapes[key] = matmul_tape(fns[key])
        fns[f"{key}_floor"] = replay(tapes[key])
    kernels = op_tape(fns["update"])
    fns["update_kernels"] = replay(kernels)
    ms = race(fns, repeats)
    out = {"recipe": name, "task": cfg.task, "dims": list(dims),
           "hidden": cfg.sac.hidden, "batch_size": cfg.sac.batch_size,
           **{f"{k}_ms": v for k, v in ms.items()}}
    out["update_ops"] = len(kernels)
    out["update_over_kernels"] = ms["update"] / ms["update_kernels"]
    for key, tape in tapes.items():
        out[f"{key}_over_floor"] = ms[key] / ms[f"{key}_floor"]
        out[f"{key}_floor_gflop"] = tape_gflop(tape)
        out[f"{key}_matmuls"] = len(tape)
    return out


#: The profile's groups of ATen operators (self CPU time), the rest being "other".
PROFILE_GROUPS = {
    "matrix_products": tuple(f"aten::{op}" for op in sorted(_MATMULS)),
    "layer_norm": ("aten::native_layer_norm", "aten::native_layer_norm_backward"),
    "relu": ("aten::relu", "aten::relu_", "aten::threshold_backward", "aten::clamp_min",
             "aten::clamp_min_"),
    "adam": ("Optimizer.step#Adam.step", "aten::_fused_adam_",
             "Optimizer.zero_grad#Adam.zero_grad"),
}


def recipe_profile(name: str, updates: int = 20) -> dict:
    """Shares of one update's self CPU time (one thread, recipe ``name``'s sizes) by
    :data:`PROFILE_GROUPS`, plus "other", over ``updates`` profiled updates, and the
    ATen calls per update (nested ones included)."""
    import torch
    from torch.profiler import ProfilerActivity, profile

    from vistiff.rl.sac import HybridSAC

    torch.set_num_threads(1)
    cfg, dims, batch = recipe_batch(name)
    agent = HybridSAC(*dims, cfg.sac)
    for _ in range(5):
        agent.update(batch)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(updates):
            agent.update(batch)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    shares = {g: sum(e.self_cpu_time_total for e in events if e.key in names) / total
              for g, names in PROFILE_GROUPS.items()}
    return {**shares, "other": 1.0 - sum(shares.values()),
            "profiled_ms_per_update": total / updates / 1000,
            "aten_calls_per_update": sum(e.count for e in events
                                         if e.key.startswith("aten::")) / updates}


def _print_recipe(r: dict) -> None:
    ref = (f"; reference {r['reference_ms']:.1f} ms (floor {r['reference_floor_ms']:.1f}, "
           f"{r['reference_over_floor']:.2f}x)" if "reference_ms" in r else "")
    print(f"{r['recipe']}: update {r['update_ms']:.2f} ms, floor {r['update_floor_ms']:.2f} "
          f"ms ({r['update_over_floor']:.2f}x, {r['update_floor_gflop']:.2f} GFLOP in "
          f"{r['update_matmuls']} products), its {r['update_ops']} operators alone "
          f"{r['update_kernels_ms']:.2f} ms, plain SAC {r['plain_sac_ms']:.2f} ms (floor "
          f"{r['plain_sac_floor_ms']:.2f}, {r['plain_sac_over_floor']:.2f}x){ref}")


def run_share(run: Path, repeats: int = 30) -> dict:
    """Where a finished one-process training run spent its wall-clock: its update count
    from its first update to its end times one update of its own SAC configuration,
    timed here, against the wall-clock of that stretch (the rest is simulation, primitives, buffer
    and evaluations). Meaningful for ``workers: 0`` runs, timed under the same load."""
    from vistiff.rl.sac import SACConfig
    from vistiff.rl.train import TrainConfig

    cfg = json.loads((run / "config.json").read_text())
    if cfg.get("workers", 0) != 0:
        raise SystemExit(f"{run}: the share is for one-process runs, it used workers")
    with open(run / "train.csv") as f:
        rows = [r for r in csv.DictReader(f) if float(r["updates"]) > 0]
    first, last = rows[0], rows[-1]
    e = make_env(cfg["task"])
    labels = TrainConfig.from_dict(cfg).labels_per_batch(
        SACConfig.from_dict(cfg["sac"]).batch_size)
    ms = update_ms(e.observation_space.shape[0], len(e.names), e.max_params, cfg["sac"],
                   repeats, labels)
    updates = float(last["updates"]) - float(first["updates"])
    wall = float(last["wall_s"]) - float(first["wall_s"])
    steps = float(last["atomic_steps"]) - float(first["atomic_steps"])
    return {"run": str(run), "task": cfg["task"], "ms_per_update": ms,
            "updates": int(updates), "wall_s": wall, "atomic_steps": int(steps),
            "updates_per_100k_atomic": 1e5 * updates / steps,
            "update_share": updates * ms / 1000 / wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="lift")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--runs", type=Path, nargs="+", default=[],
                    help="one-process run folders: also the share of their wall-clock "
                         "spent in updates, at their own SAC settings")
    ap.add_argument("--recipes", nargs="*", default=None,
                    help="recipes whose update to profile (default: the shipped ones)")
    ap.add_argument("--repeats", type=int, default=100,
                    help="timings per contestant of each recipe's update")
    ap.add_argument("--reference", type=Path,
                    help="a Python file whose HybridSAC is timed beside vistiff's "
                         "(e.g. tests/sac_reference.py, the unfused update)")
    ap.add_argument("--profile", action="store_true",
                    help="also split each recipe's update by operator under torch.profiler")
    ap.add_argument("--no-env", action="store_true",
                    help="skip the environment throughput and the MAPLE/CPU presets")
    args = ap.parse_args()
    res: dict = {}
    if not args.no_env:
        res.update(_env_and_presets(args.task, args.episodes))
    recipes = shipped_recipes() if args.recipes is None else args.recipes
    res["updates"] = {}
    for name in recipes:
        res["updates"][name] = r = recipe_update(name, args.repeats, args.reference)
        _print_recipe(r)
        if args.profile:
            r["profile"] = prof = recipe_profile(name)
            print("  profile: " + ", ".join(
                f"{k} {100 * prof[k]:.0f} %" for k in (*PROFILE_GROUPS, "other"))
                + f"; {prof['aten_calls_per_update']:.0f} ATen calls per update")
    res["runs"] = [run_share(r) for r in args.runs]
    for r in res["runs"]:
        print(f"{r['run']}: {r['ms_per_update']:.1f} ms per update, "
              f"{r['updates_per_100k_atomic']:.0f} updates per 100k atomic steps, updates "
              f"{100 * r['update_share']:.0f} % of {r['wall_s']:.0f} s, the rest "
              f"{100 * (1 - r['update_share']):.0f} %")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


def _env_and_presets(task: str, episodes: int) -> dict:
    """The environment throughput and the MAPLE/CPU preset updates, printed."""
    env = env_throughput(task, episodes)
    e = make_env(task)
    res = {"env": env, "sac": update_cost(e.observation_space.shape[0], len(e.names),
                                          e.max_params)}
    print(f"{task}: primitives {env['primitive_atomic_steps_per_s']:.0f} atomic steps/s, "
          f"bare controlled task {env['bare_atomic_steps_per_s']:.0f}/s, "
          f"ratio {env['ratio']:.2f}")
    s = res["sac"]
    print(f"hybrid SAC update: MAPLE {s['maple_ms_per_update']:.1f} ms, CPU preset "
          f"{s['cpu_ms_per_update']:.1f} ms ({s['maple_over_cpu']:.1f}x)")
    return res


if __name__ == "__main__":
    main()
