"""Hybrid SAC: learns a toy PAMDP; training runs resume exactly; checkpoints are safe."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from helpers import TINY

torch = pytest.importorskip("torch")

from vistiff.rl.evaluate import evaluate, random_policy  # noqa: E402
from vistiff.rl.pamdp import make_env  # noqa: E402
from vistiff.rl.replay import ReplayBuffer  # noqa: E402
from vistiff.rl.sac import HybridSAC, SACConfig  # noqa: E402
from vistiff.rl.train import (  # noqa: E402
    CheckpointError,
    Counters,
    RunExistsError,
    TrainConfig,
    load_agent,
    load_checkpoint,
    train,
)


def _toy_reward(c: float, k: int, a: np.ndarray) -> float:
    """Primitive 1 is right for c > 0, primitive 2 for c < 0; its parameter should be c/2."""
    good = 1 if c > 0 else 2
    return float(k == good) * (1.0 - (a[0] - c / 2.0) ** 2)


@pytest.mark.slow
@pytest.mark.parametrize("independent_heads", [False, True])
def test_hybrid_sac_finds_the_right_primitive_and_parameter(independent_heads) -> None:
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    agent = HybridSAC(1, 3, 2, SACConfig(hidden=64, batch_size=64, lr=3e-3, tau=0.01,
                                         reward_scale=1.0,
                                         independent_heads=independent_heads), seed=0)
    buf = ReplayBuffer(2000, 1, 2)
    for i in range(900):
        c = rng.uniform(-1.0, 1.0, 1)
        k, a = (int(rng.integers(3)), rng.uniform(-1, 1, 2)) if i < 200 else agent.act(c)
        buf.add(c, k, a, _toy_reward(c[0], k, a), c, True)
        if len(buf) >= 64:
            agent.update(buf.sample(64, rng))
    for c in (-0.8, -0.4, 0.4, 0.8):
        k, a = agent.act(np.array([c]), deterministic=True)
        assert k == (1 if c > 0 else 2)
        assert a[0] == pytest.approx(c / 2.0, abs=0.12)


def test_learner_state_round_trips() -> None:
    a = HybridSAC(5, 3, 4, SACConfig(**TINY), seed=1)
    b = HybridSAC(5, 3, 4, SACConfig(**TINY), seed=2)
    assert not np.array_equal(a.parameters_vector(), b.parameters_vector())
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.parameters_vector(), b.parameters_vector())
    with pytest.raises(ValueError, match="dims"):
        HybridSAC(6, 3, 4, SACConfig(**TINY)).load_state_dict(a.state_dict())


def _config(**kw) -> TrainConfig:
    base = dict(task="lift", steps=600, seed=3, random_steps=300, eval_every=10_000,
                eval_episodes=1, checkpoint_every=300, sac=TINY)
    return TrainConfig(**{**base, **kw})


def test_env_options_shape_the_training_environment(tmp_path) -> None:
    train(tmp_path / "run", _config(steps=400, env_options={"budget": 200}),
          show_progress=False)
    with open(tmp_path / "run" / "train.csv") as f:
        steps = [float(r["atomic_steps"]) for r in csv.DictReader(f)]
    assert steps == [200.0, 400.0]  # episodes of the 200-step budget, not lift's 150
    with pytest.raises(ValueError, match="aff_penalti"):
        _config(env_options={"aff_penalti": 1.0})


@pytest.mark.slow
def test_short_lift_run_beats_the_random_policy(tmp_path) -> None:
    """Successes take far longer (see docs/results.md); 1500 atomic steps already learn to
    stop paying the affordance penalty that a random policy pays on most calls."""
    env = make_env("lift")
    rand = evaluate(env, random_policy(env, seed=0), episodes=3, seed=10_000)
    res = train(tmp_path / "run", _config(steps=1500, eval_episodes=3, sac={**TINY,
                                                                         "lr": 3e-3}),
                show_progress=False)
    assert res["mean_return"] > rand["mean_return"] + 20.0


def test_checkpoint_counters_must_be_complete() -> None:
    c = Counters.from_dict({"atomic": 450, "calls": 20, "episodes": 3, "wall": 1.5,
                            "next_eval": 10_000, "next_ckpt": 600})
    assert (c.atomic, c.calls, c.episodes, c.wall, c.next_eval, c.next_ckpt) == \
        (450, 20, 3, 1.5, 10_000, 600)
    with pytest.raises(CheckpointError, match="next_ckpt"):
        Counters.from_dict({"atomic": 450, "calls": 20, "episodes": 3, "wall": 1.5,
                            "next_eval": 10_000})


def test_wall_clock_limit_stops_at_an_episode_end(tmp_path) -> None:
    res = train(tmp_path / "run", _config(steps=100_000, max_wall_s=0.5), show_progress=False)
    assert 150 <= res["atomic_steps"] < 100_000 and res["atomic_steps"] % 150 == 0


def test_run_folder_is_never_overwritten_without_force(tmp_path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(RunExistsError, match="--force"):
        train(out, _config(), show_progress=False)
    assert (out / "notes.txt").read_text() == "keep me"
    with pytest.raises(CheckpointError, match="no checkpoint"):
        train(out, resume=True, show_progress=False)


def test_corrupted_and_foreign_checkpoints_are_rejected(tmp_path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage, not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable"):
        load_checkpoint(bad)
    foreign = tmp_path / "foreign.pt"
    torch.save({"model": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not a vistiff"):
        load_checkpoint(foreign)

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    evil = tmp_path / "evil.pt"
    torch.save({"format": "vistiff-hrl-checkpoint", "x": Evil()}, evil)
    with pytest.raises(CheckpointError):
        load_checkpoint(evil)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing.pt")


@pytest.mark.parametrize("kwargs, match", [
    ({"task": "groove"}, "task"), ({"method": "ppo"}, "method"), ({"steps": 0}, "steps"),
    ({"steps": -5}, "steps"), ({"seed": -1}, "seed"), ({"sac": {"lr": float("nan")}}, "lr"),
    ({"sac": {"batchsize": 3}}, "batchsize"), ({"max_wall_s": 0.0}, "max_wall_s"),
    ({"method": "maple", "adaptive": True}, "adaptive"),
    ({"demo_fraction": 0.3}, "demo_episodes > 0"),
    ({"demo_fraction": 1.0, "demo_episodes": 2}, "below 1"),
    ({"demo_fraction": float("nan"), "demo_episodes": 2}, "demo_fraction"),
    ({"demo_fraction": -0.1, "demo_episodes": 2}, "demo_fraction"),
    ({"sac": {"critic_layer_norm": 1}}, "critic_layer_norm"),
    ({"sac": {"bc_weight": 1.0}}, "nothing to clone"),
    ({"bc_stiffness": False}, "bc_weight > 0"),
    ({"bc_stiffness": "no", "demo_episodes": 1, "sac": {"bc_weight": 1.0}}, "bc_stiffness"),
    ({"n_step": 0}, "n_step"), ({"n_step": 2.5}, "n_step"),
    ({"demo_noise": 0.1}, "demo_noise=0.1 needs demo_episodes > 0"),
    ({"demo_noise": float("nan"), "demo_episodes": 2}, "demo_noise"),
    ({"demo_noise": -0.1, "demo_episodes": 2}, "demo_noise"),
    ({"demo_stiffness": 200.0}, "demo_episodes 0"),
    ({"demo_stiffness": 200.0, "demo_episodes": 2, "method": "maple"}, "method 'maple'"),
    ({"demo_stiffness": 500.0, "demo_episodes": 2}, "demo_stiffness"),
    ({"demo_stiffness": float("nan"), "demo_episodes": 2}, "demo_stiffness"),
])
def test_bad_training_options_are_rejected(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        _config(**kwargs)


@pytest.mark.slow
def test_demonstrations_are_the_oracle_episodes_and_count_as_experience(tmp_path) -> None:
    """The first rows are oracle episodes: their returns equal the oracle's own, replayed
    independently at the documented seeds and stiffness draws."""
    from vistiff.rl.oracle import PrimitiveOracle
    from vistiff.rl.train import DEMO_SEED

    train(tmp_path / "run", _config(steps=450, demo_episodes=2), show_progress=False)
    with open(tmp_path / "run" / "train.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["demo"]) for r in rows] == [1.0, 1.0, 0.0]
    env = make_env("lift")
    ks = np.random.default_rng([3, DEMO_SEED]).uniform(0.0, 400.0, 2)
    for i, (row, k) in enumerate(zip(rows[:2], ks, strict=True)):
        ep = evaluate(env, PrimitiveOracle(env, float(k)), 1, seed=DEMO_SEED + i)
        assert float(row["return"]) == pytest.approx(ep["mean_return"], rel=1e-9)
    assert float(rows[1]["atomic_steps"]) == 300.0  # they count towards the steps
    with pytest.raises(ValueError, match="demo_episodes"):
        _config(demo_episodes=-1)


@pytest.mark.slow
def test_observations_are_standardised_by_the_data_before_the_first_update(tmp_path) -> None:
    run = tmp_path / "run"
    train(run, _config(sac={**TINY, "normalize_obs": True}), show_progress=False)
    _, agent = load_agent(run)
    first = load_checkpoint(run / "checkpoint.pt")["buffer"]["obs"][:TINY["batch_size"]]
    first = first.numpy().astype(np.float64)
    std = np.maximum(first.std(axis=0, ddof=1), 1e-2)
    norm = agent.policy.norm
    np.testing.assert_allclose(norm.shift.numpy(), first.mean(axis=0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(norm.scale.numpy(), 1.0 / std, rtol=1e-4)
    obs = first[:3].astype(np.float32)
    np.testing.assert_allclose(norm(torch.from_numpy(obs)).numpy(),
                               (first[:3] - first.mean(axis=0)) / std, rtol=1e-3, atol=1e-4)
    # A learner without the option keeps the identity.
    plain = HybridSAC(agent.obs_dim, agent.n, agent.p, SACConfig(**TINY))
    assert torch.equal(plain.policy.norm(torch.from_numpy(obs)), torch.from_numpy(obs))


def test_a_policy_saved_before_normalisation_loads_with_the_identity(tmp_path) -> None:
    from vistiff.skills import load_skill, save_skill

    agent = HybridSAC(8, 3, 4, SACConfig(**TINY), seed=1)
    save_skill(tmp_path / "new.npz", agent)
    data = dict(np.load(tmp_path / "new.npz", allow_pickle=False))
    old = {k: v for k, v in data.items() if not k.startswith("actor.norm.")}
    assert len(old) == len(data) - 2
    header = json.loads(str(old["header"]))
    header["entries"] = {k: v for k, v in header["entries"].items()
                         if not k.startswith("actor.norm.")}
    old["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "old.npz", **old)
    loaded = load_skill(tmp_path / "old.npz")
    obs = np.linspace(-1, 1, 8)
    assert loaded.act(obs, deterministic=True)[0] == agent.act(obs, deterministic=True)[0]
    np.testing.assert_allclose(loaded.act(obs, deterministic=True)[1],
                               agent.act(obs, deterministic=True)[1], rtol=1e-6)


def test_temperatures_stay_under_their_bound() -> None:
    """Both temperatures start at 1; bounded at 0.5, they are at most 0.5 after the first
    update, whichever way their losses pull."""
    agent = HybridSAC(4, 3, 2, SACConfig(**TINY, max_alpha=0.5), seed=0)
    batch = {"obs": torch.randn(16, 4), "k": torch.randint(0, 3, (16,)),
             "params": torch.rand(16, 2) * 2 - 1, "reward": torch.randn(16),
             "next_obs": torch.randn(16, 4), "done": torch.zeros(16)}
    first = agent.update(batch)
    second = agent.update(batch)
    assert first["alpha_s"] == first["alpha_p"] == 1.0  # the ones the first update used
    assert second["alpha_s"] <= 0.5 + 1e-7 and second["alpha_p"] <= 0.5 + 1e-7
    free = HybridSAC(4, 3, 2, SACConfig(**TINY), seed=0)
    free.update(batch)
    assert float(free.log_alpha_s.detach().exp()) > 0.5  # unbounded: one small step from 1
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="max_alpha"):
            SACConfig(max_alpha=bad)


@pytest.mark.slow
def test_demonstrations_stay_in_the_buffer_and_fill_their_share_of_batches(tmp_path) -> None:
    run = tmp_path / "run"
    train(run, _config(steps=450, demo_episodes=2, demo_fraction=0.5), show_progress=False)
    with open(run / "train.csv") as f:
        rows = list(csv.DictReader(f))
    buffer = load_checkpoint(run / "checkpoint.pt")["buffer"]
    assert buffer["kept"] == int(float(rows[1]["calls"]))  # the two oracle episodes' calls
    assert float(rows[0]["demo"]) == 1.0 and float(rows[2]["demo"]) == 0.0


def test_layer_normalised_critics_stay_bounded_far_from_the_data() -> None:
    """After layer normalisation and ReLU each hidden vector has norm ≤ √H·max|γ| + ‖β‖,
    so |Q| ≤ ‖w_out‖·that + |b_out| for any input; a plain critic grows with the input."""
    torch.manual_seed(0)
    ln = HybridSAC(6, 3, 2, SACConfig(**TINY, critic_layer_norm=True), seed=0).q1
    plain = HybridSAC(6, 3, 2, SACConfig(**TINY), seed=0).q1
    norm2, out = ln[4], ln[6]
    h = TINY["hidden"]
    bound = (out.weight.norm() * (h ** 0.5 * norm2.weight.abs().max() + norm2.bias.norm())
             + out.bias.abs()).item()
    x = torch.randn(256, 11)
    with torch.no_grad():
        for scale in (1.0, 1e3, 1e6):
            assert ln(scale * x).abs().max().item() <= bound + 1e-5
        assert plain(1e6 * x).abs().max().item() > 1e3 * plain(x).abs().max().item()


def _bc_batch(demo_reward: float) -> dict[str, torch.Tensor]:
    """64 transitions from one state: 16 demonstrations of primitive 2 at params 0.5,
    the rest random actions paid 1; demonstrations paid ``demo_reward``."""
    g = torch.Generator().manual_seed(0)
    n, d = 64, 16
    k = torch.randint(0, 3, (n,), generator=g)
    params = torch.rand(n, 2, generator=g) * 2 - 1
    kept = torch.arange(n) < d
    k[kept], params[kept] = 2, 0.5
    reward = torch.where(kept, torch.tensor(demo_reward), torch.tensor(1.0))
    obs = torch.zeros(n, 3)
    return {"obs": obs, "k": k, "params": params, "reward": reward, "next_obs": obs,
            "done": torch.ones(n), "kept": kept}


def _demo_share(demo_reward: float, bc_weight: float, bc_filter: bool = True
                ) -> tuple[float, np.ndarray]:
    """π(demonstrated primitive | s) and its head's mean parameters after 300 updates."""
    agent = HybridSAC(3, 3, 2, SACConfig(hidden=32, batch_size=64, lr=3e-3, tau=0.05,
                                         reward_scale=1.0, bc_weight=bc_weight,
                                         bc_filter=bc_filter), seed=0)
    batch = _bc_batch(demo_reward)
    for _ in range(300):
        agent.update(batch)
    with torch.no_grad():
        logits, mean, _ = agent.policy(torch.zeros(1, 3))
    return float(torch.softmax(logits, -1)[0, 2]), torch.tanh(mean[0, 2]).numpy()


@pytest.mark.slow
def test_behaviour_cloning_follows_demonstrations_the_critic_does_not_rate_lower() -> None:
    """Paid like any action, the demonstrated primitive and parameters are learnt (a
    flat critic alone leaves them at chance); paid less, the Q-filter drops them and the
    policy is the one learnt without cloning."""
    torch.manual_seed(0)
    share_bc, params_bc = _demo_share(1.0, 5.0)
    share_plain, params_plain = _demo_share(1.0, 0.0)
    assert share_bc > share_plain + 0.2
    assert np.all(np.abs(params_bc - 0.5) < np.abs(params_plain - 0.5))
    assert np.all(params_bc > 0.2)  # towards 0.5, held back by the entropy bonus
    worse_bc, _ = _demo_share(-1.0, 5.0)
    worse_plain, _ = _demo_share(-1.0, 0.0)
    assert worse_bc == pytest.approx(worse_plain, abs=0.05)
    for bad in (-1.0, float("inf")):
        with pytest.raises(ValueError, match="bc_weight"):
            SACConfig(bc_weight=bad)


@pytest.mark.slow
def test_behaviour_cloning_without_the_q_filter_clones_demonstrations_paid_less() -> None:
    """Without the filter the demonstrations are cloned whatever the critic says: paid
    less than the other actions, the demonstrated primitive still gains over no cloning."""
    torch.manual_seed(0)
    worse_unfiltered, params = _demo_share(-1.0, 5.0, bc_filter=False)
    worse_plain, params_plain = _demo_share(-1.0, 0.0)
    assert worse_unfiltered > worse_plain + 0.2
    assert np.all(np.abs(params - 0.5) < np.abs(params_plain - 0.5))
    with pytest.raises(ValueError, match="bc_filter"):
        SACConfig(bc_filter="no", bc_weight=1.0)
    with pytest.raises(ValueError, match="bc_weight > 0"):
        SACConfig(bc_filter=False)


def test_the_best_policy_is_the_latest_one_that_scored_the_best_evaluation(tmp_path) -> None:
    from vistiff.rl.train import EVAL_COLUMNS, _keep_best
    from vistiff.skills import load_skill

    config = _config()
    col = EVAL_COLUMNS.index("success_rate")
    evals: list[list[float]] = []
    obs = np.linspace(-1.0, 1.0, 25)
    kept = []
    for i, score in enumerate((0.2, 0.6, 0.4, 0.6, 0.1)):
        agent = HybridSAC(25, 6, 9, SACConfig(**TINY), seed=i)
        evals.append([0.0] * len(EVAL_COLUMNS))
        evals[-1][col] = score
        _keep_best(tmp_path, agent, config, evals)
        kept.append(load_skill(tmp_path / "best_policy.npz").act(obs, deterministic=True))
        if i == 3:
            expected = agent.act(obs, deterministic=True)
    # Rewritten at 0.2, 0.6 and the second 0.6; kept through 0.4 and 0.1.
    assert kept[2][0] == kept[1][0] and np.allclose(kept[2][1], kept[1][1])
    assert not np.allclose(kept[3][1], kept[1][1])
    assert kept[4][0] == expected[0] and np.allclose(kept[4][1], expected[1])


def test_cloning_leaves_the_parameters_outside_its_mask_to_the_critic() -> None:
    """The cloning loss's gradient on the policy's means is, per demonstration row,
    2 (tanh μ − a) (1 − tanh² μ) q / B on the masked-in parameters of the demonstrated
    primitive and 0 on the others (here parameter 1: the stiffness a run leaves out)."""
    from torch.nn import functional as F

    mask = np.array([[True, False]] * 3)
    agent = HybridSAC(3, 3, 2, SACConfig(hidden=32, bc_weight=1.0, bc_filter=False),
                      clone_mask=mask)
    batch = _bc_batch(1.0)
    n = batch["k"].shape[0]
    logits = torch.zeros(n, 3, requires_grad=True)
    mean = torch.full((n, 3, 2), 0.3, requires_grad=True)
    x = torch.cat((batch["obs"], F.one_hot(batch["k"], 3).float(), batch["params"]), -1)
    q = torch.full((n, 3), 2.0)  # |V| = 2, the loss's scale
    agent._bc_loss(batch, x, torch.softmax(logits, -1).detach(), q, logits, mean).backward()
    t = np.tanh(0.3)
    want = np.zeros((n, 3, 2))
    demo = batch["kept"].numpy()
    want[demo, 2, 0] = 2 * (t - 0.5) * (1 - t ** 2) * 2.0 / n
    np.testing.assert_allclose(mean.grad.numpy(), want, rtol=1e-5, atol=1e-9)
    for bad in (np.ones((3, 3), bool), np.ones((3, 2))):
        with pytest.raises(ValueError, match="clone_mask"):
            HybridSAC(3, 3, 2, clone_mask=bad)


def test_a_run_without_stiffness_cloning_masks_each_primitives_stiffness() -> None:
    """The parameters its learner leaves out are exactly those in which two oracle calls
    that differ only in stiffness differ: none for open and close."""
    from vistiff.rl.oracle import Call, PrimitiveOracle
    from vistiff.rl.train import _learner

    env = make_env("push")
    config = _config(task="push", demo_episodes=1, bc_stiffness=False,
                     sac={**TINY, "bc_weight": 1.0})
    agent, _, _ = _learner(env, config, None)
    oracle = PrimitiveOracle(env)
    for name in env.names:
        call = {"target": np.array([0.5, 0.0, 0.1]), "push": np.array([0.0, 0.05, 0.0])}
        call = call if name in ("reach", "grasp", "push") else {}
        i, soft = oracle.encode(Call(name, stiffness=100.0, **call))
        _, stiff = oracle.encode(Call(name, stiffness=300.0, **call))
        used = np.arange(env.max_params) < env.param_dims[i]
        left_out = used & (agent._clone[i].numpy() == 0)
        np.testing.assert_array_equal(left_out, soft != stiff, err_msg=name)


def test_a_damaged_checkpoint_is_refused_by_its_digest(tmp_path) -> None:
    """torch.load reads a checkpoint with zeroed tensor bytes without complaint; the
    digest refuses it, and an intact one round-trips its tensors."""
    from vistiff.rl.train import save_checkpoint

    agent = HybridSAC(5, 3, 4, SACConfig(**TINY), seed=1)
    buffer = ReplayBuffer(2000, 5, 4)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        buffer.add(rng.random(5), 1, rng.random(4), 0.5, rng.random(5), False)
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, agent, buffer, np.random.default_rng(0), Counters(),
                    {"train": [], "eval": []})
    state = load_checkpoint(path)
    assert np.array_equal(state["buffer"]["obs"], buffer.obs)
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4000] = bytes(4000)
    path.write_bytes(bytes(data))
    assert isinstance(torch.load(path, weights_only=True), dict)  # torch itself sees nothing
    with pytest.raises(CheckpointError, match="does not match its SHA-256 digest"):
        load_checkpoint(path)
