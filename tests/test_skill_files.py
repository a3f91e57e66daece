"""Skills as files: exact round trips for every kind, the groove skill, and bad files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vistiff.errors import InvalidArgumentError, SkillFileError, VistiffError
from vistiff.experiments import groove
from vistiff.frames import TOOL_DOWN
from vistiff.skills import (
    DiscreteDMP,
    DualStageSkill,
    PeriodicDMP,
    PeriodicSkillPlayer,
    load_skill,
    read_header,
    save_skill,
)
from vistiff.skills.files import SKILL_FORMAT, SKILL_VERSION

PERIOD = 4.0


def _cycle(n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Two periods of a 6-channel demonstration: a loop in x-y-z and three stiffnesses."""
    t = np.linspace(0.0, 2 * PERIOD, n)
    w = 2 * np.pi * t / PERIOD
    y = np.column_stack([0.5 + 0.05 * np.sin(w), 0.1 * np.cos(w), 0.3 + 0.02 * np.sin(2 * w),
                         900 + 800 * np.sin(w), 600 + 0 * w, 1200 + 900 * np.cos(2 * w)])
    return t, y


def _dmp() -> PeriodicDMP:
    t, y = _cycle()
    return PeriodicDMP(6, n_kernels=20).fit(t, y, omega=2 * np.pi / PERIOD)


def _same_commands(a: PeriodicSkillPlayer, b: PeriodicSkillPlayer, steps: int = 300) -> None:
    assert np.array_equal(a.reset(), b.reset())
    for i in range(steps):
        omega = 0.0 if 100 <= i < 150 else (2.5 if i < 100 else None)  # fast, stop, learned
        ca, cb = a.step(0.002, omega), b.step(0.002, omega)
        for field in ("position", "orientation", "stiffness"):
            assert np.array_equal(getattr(ca, field), getattr(cb, field)), (i, field)
    assert a.phase == b.phase


# ---------------------------------------------------------------- round trips
def test_periodic_player_round_trip_gives_the_same_commands(tmp_path: Path) -> None:
    player = PeriodicSkillPlayer(_dmp(), TOOL_DOWN, (100.0, 1500.0), k_rot=150.0)
    path = save_skill(tmp_path / "skill.npz", player, task="test",
                      stiffness_range=(100.0, 1500.0))  # agrees with the player's own
    loaded = load_skill(path)
    assert type(loaded) is PeriodicSkillPlayer
    assert loaded.k_range == (100.0, 1500.0) and loaded.k_rot == 150.0
    _same_commands(player, loaded)
    header = read_header(path)
    assert (header["format"], header["version"], header["kind"]) == (
        SKILL_FORMAT, SKILL_VERSION, "periodic-skill")
    meta = header["metadata"]
    assert meta["stiffness_channels"] == [3, 4, 5] and meta["units"][3] == "N/m"
    assert meta["stiffness_range"] == [100.0, 1500.0] and meta["task"] == "test"
    assert meta["omega_rad_per_s"] == 2 * np.pi / PERIOD
    assert header["entries"]["weights"] == {"shape": [20, 6], "dtype": "float64",
                                            "sha256": _sha256(_entries(path)[1]["weights"])}
    assert header["vistiff_version"] and header["created"]


def test_periodic_dmp_round_trip_keeps_recursive_learning_and_leaves_the_state(
        tmp_path: Path) -> None:
    t, y = _cycle()
    omega = 2 * np.pi / PERIOD
    dmp = PeriodicDMP(6, n_kernels=20, width=30.0, integration_step=0.01)
    yd, ydd = np.gradient(y, t, axis=0), np.gradient(np.gradient(y, t, axis=0), t, axis=0)
    for i in range(50, len(t)):  # recursive learning from mid-cycle: the start phase ≠ 0
        dmp.update(omega * t[i], y[i], yd[i], ydd[i], omega)
    dmp.rollout(t[:57])  # mid-run: saving must not move the state
    state = (dmp.a.copy(), dmp.b.copy(), dmp.phase)
    save_skill(tmp_path / "dmp.npz", dmp)
    assert np.array_equal(dmp.a, state[0]) and np.array_equal(dmp.b, state[1])
    assert dmp.phase == state[2]
    loaded = load_skill(tmp_path / "dmp.npz")
    assert np.array_equal(loaded.P, dmp.P) and loaded.h == dmp.h
    assert np.array_equal(loaded.rollout(t), dmp.rollout(t))
    assert np.array_equal(loaded.rollout(t, omega=1.7), dmp.rollout(t, omega=1.7))
    row = y[3]  # both go on learning identically
    dmp.update(0.3, row, yd[3], ydd[3], omega)
    loaded.update(0.3, row, yd[3], ydd[3], omega)
    assert np.array_equal(loaded.weights, dmp.weights)


def test_discrete_dmp_round_trip(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.5, 300)
    y = np.column_stack([np.sin(t), t**2, 0 * t + 0.2])  # the last channel does not move
    dmp = DiscreteDMP(3, n_kernels=15).fit(t, y)
    loaded = load_skill(save_skill(tmp_path / "d.npz", dmp))
    assert type(loaded) is DiscreteDMP and loaded.duration == dmp.duration
    t2 = np.linspace(0.0, 2.0, 200)
    assert np.array_equal(loaded.rollout(t2), dmp.rollout(t2))
    goal = np.array([1.0, 1.0, 0.5])
    assert np.array_equal(loaded.rollout(t2, goal=goal), dmp.rollout(t2, goal=goal))


def _cut_demos(n: int = 3) -> list[dict]:
    """Synthetic demonstrations: descend to a goal, pressing harder near it."""
    rng = np.random.default_rng(0)
    demos = []
    for _ in range(n):
        t = np.linspace(0.0, 4.0, 200)
        z = 0.2 - 0.19 * np.clip(t / 3.5, 0, 1) + 0.001 * rng.standard_normal(t.size)
        pos = np.column_stack([0.5 + 0 * t, 0 * t, z])
        wrench = np.zeros((t.size, 6))
        wrench[:, 2] = np.where(z < 0.05, 20.0, 0.0)
        act = np.clip((0.06 - z) / 0.05, 0, 1) + 0.01 * rng.standard_normal(t.size)
        demos.append({"time": t, "cmd_pos": pos, "tcp_pos": pos, "wrench": wrench,
                      "activation": act})
    return demos


def test_dual_stage_round_trip_gives_the_same_predictions_and_commands(tmp_path: Path) -> None:
    skill = DualStageSkill(np.array([0.5, 0.0, 0.01]), 4.0, n_motion=3, n_activation=4)
    skill.fit(_cut_demos())
    loaded = load_skill(save_skill(tmp_path / "cut.npz", skill, task="cut"))
    assert type(loaded) is DualStageSkill
    s = np.linspace(0, 1, 50)[:, None]
    for stage in ("motion", "activation"):
        for a, b in zip(getattr(skill, stage).predict(s), getattr(loaded, stage).predict(s),
                        strict=True):
            assert np.array_equal(a, b)
    skill.reset()
    for i in range(200):  # free motion, then contact by the distance to the goal
        t, pos = 0.02 * i, np.array([0.5, 0.0, 0.2 - 0.001 * i])
        force = np.array([0.0, 0.0, 8.0 if i > 180 else 0.0])
        a, b = skill.command(t, pos, force), loaded.command(t, pos, force)
        assert np.array_equal(a.position, b.position) and np.array_equal(a.stiffness, b.stiffness)
    assert loaded.in_contact


def test_hrl_policy_round_trip_gives_the_same_actions(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from vistiff.rl.sac import HybridSAC, SACConfig

    agent = HybridSAC(5, 3, 4, SACConfig(hidden=16, batch_size=4), seed=3)
    agent.updates = 7
    path = save_skill(tmp_path / "policy.npz", agent, task="lift")
    header = read_header(path)
    assert header["kind"] == "hrl-policy" and header["params"]["dims"] == [5, 3, 4]
    spec = header["entries"]["actor.task.0.weight"]
    assert (spec["shape"], spec["dtype"]) == ([16, 5], "float32")
    assert spec["sha256"] == _sha256(_entries(path)[1]["actor.task.0.weight"])
    rng_state = torch.get_rng_state()
    loaded = load_skill(path)
    assert torch.equal(torch.get_rng_state(), rng_state)  # loading leaves torch's RNG alone
    assert loaded.updates == 7 and loaded.config == agent.config
    for obs in np.random.default_rng(0).standard_normal((20, 5)):
        (ka, pa), (kb, pb) = agent.act(obs, deterministic=True), loaded.act(obs, True)
        assert ka == kb and np.array_equal(pa, pb)


def test_numpy_kinds_never_import_torch(tmp_path: Path) -> None:
    code = ("import sys, numpy as np\n"
            "from vistiff.skills import PeriodicDMP, load_skill, save_skill\n"
            "t = np.linspace(0, 1, 50)\n"
            "d = PeriodicDMP(1, 5).fit(t, np.sin(2 * np.pi * t), omega=2 * np.pi)\n"
            f"load_skill(save_skill({str(tmp_path / 'd.npz')!r}, d))\n"
            "assert 'torch' not in sys.modules, 'torch was imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------- the groove experiment
def test_groove_skill_file_rebuilds_the_experiments_player(tmp_path: Path) -> None:
    dmp = _dmp()
    path = groove._save_skill(tmp_path, dmp, seed=4)
    assert path == tmp_path / "skill.npz"
    header = read_header(path)
    assert header["metadata"]["task"] == "groove" and header["metadata"]["seed"] == 4
    assert header["metadata"]["stiffness_range"] == list(groove.K_RANGE)
    _same_commands(groove._player(dmp), load_skill(path), steps=400)


# ---------------------------------------------------------------- refused saves
@pytest.mark.parametrize(("make", "metadata", "match"), [
    (lambda: PeriodicDMP(2), {}, "learned nothing"),
    (lambda: PeriodicSkillPlayer(_dmp(), TOOL_DOWN, stiffness=lambda p: np.ones(3)), {},
     "callable"),
    (lambda: DualStageSkill(np.zeros(3), 1.0), {}, "not fitted"),
    (lambda: object(), {}, "cannot save a object"),
    (_dmp, {"note": object()}, "plain JSON"),
    (_dmp, {"note": float("nan")}, "plain JSON"),
    (_dmp, {"channels": ["x", "y"]}, "6 channels"),
    (_dmp, {"stiffness_channels": [6]}, "stiffness_channels"),
    (lambda: PeriodicSkillPlayer(_dmp(), TOOL_DOWN), {"stiffness_range": [0, 1]}, "contradicts"),
])
def test_what_cannot_be_saved_is_refused(tmp_path: Path, make, metadata, match) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        save_skill(tmp_path / "x.npz", make(), **metadata)
    assert not list(tmp_path.iterdir())  # nothing written, not even a temporary file


# ---------------------------------------------------------------- bad files
def _entries(path: Path) -> tuple[dict, dict]:
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    return json.loads(str(arrays.pop("header"))), arrays


def _rewrite(path: Path, header: dict, arrays: dict) -> None:
    np.savez(path, header=np.array(json.dumps(header)), **arrays)


def _sha256(a: np.ndarray) -> str:
    """The digest a skill file stores per entry, computed here from its definition: SHA-256
    of the dtype string and shape, then the C-ordered bytes."""
    import hashlib

    return hashlib.sha256(f"{a.dtype.str}{a.shape}".encode() + a.tobytes(order="C")).hexdigest()


def _version(h: dict, a: dict) -> None:
    h["version"] = 2


def _kind(h: dict, a: dict) -> None:
    h["kind"] = "neural-ode"


def _format(h: dict, a: dict) -> None:
    h["format"] = "someone-else"


def _missing_entry(h: dict, a: dict) -> None:
    del a["weights"], h["entries"]["weights"]


def _unlisted_entry(h: dict, a: dict) -> None:
    del a["weights"]


def _pickled(h: dict, a: dict) -> None:
    a["weights"] = np.array([{"evil": 1}, None], dtype=object)


def _missing_param(h: dict, a: dict) -> None:
    del h["params"]["alpha"]


def _bad_param(h: dict, a: dict) -> None:
    h["params"]["omega"] = -1.0


def _bad_shape(h: dict, a: dict) -> None:
    a["weights"] = a["weights"][:5]
    h["entries"]["weights"].update(shape=[5, 6], sha256=_sha256(a["weights"]))


def _edited_values(h: dict, a: dict) -> None:
    a["weights"] = a["weights"] + 1e-9  # a consistent header, but not these numbers


def _no_digests(path: Path) -> None:
    header, arrays = _entries(path)
    for spec in header["entries"].values():
        spec.pop("sha256")
    _rewrite(path, header, arrays)


@pytest.mark.parametrize(("edit", "match"), [
    (_version, "version 2"),
    (_kind, "unknown skill kind 'neural-ode'"),
    (_format, "not a vistiff skill file"),
    (_missing_entry, "lacks the entry 'weights'"),
    (_unlisted_entry, "do not match the header"),
    (_pickled, "pickled object array"),
    (_missing_param, "lacks the parameter 'alpha'"),
    (_bad_param, "omega"),
    (_bad_shape, "'weights' must be float64 of shape"),
    (_edited_values, "'weights' does not match its SHA-256 digest"),
])
def test_edited_files_are_refused_clearly(tmp_path: Path, edit, match) -> None:
    path = save_skill(tmp_path / "skill.npz", PeriodicSkillPlayer(_dmp(), TOOL_DOWN))
    header, arrays = _entries(path)
    edit(header, arrays)
    _rewrite(path, header, arrays)
    with pytest.raises(SkillFileError, match=match) as info:
        load_skill(path)
    assert str(path) in str(info.value)


def _truncated(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:-200])


def _flipped(path: Path) -> None:
    data = bytearray(path.read_bytes())
    for i in range(200, 600, 7):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def _npy(path: Path) -> None:
    with path.open("wb") as f:
        np.save(f, np.arange(3))


@pytest.mark.parametrize(("spoil", "match"), [
    (_truncated, "truncated"),
    (_flipped, "not a readable .npz|corrupted|unreadable"),
    (lambda p: p.write_text("hello"), "not a readable .npz"),
    (_npy, "single .npy array"),
    (lambda p: np.savez(p, x=np.arange(3)), "foreign .npz"),
    (lambda p: p.unlink(), "no such skill file"),
])
def test_damaged_and_foreign_files_are_refused_clearly(tmp_path: Path, spoil, match) -> None:
    path = save_skill(tmp_path / "skill.npz", _dmp())
    spoil(path)
    with pytest.raises(SkillFileError, match=match) as info:
        load_skill(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ValueError) and isinstance(info.value, VistiffError)


def test_a_file_without_digests_loads_with_a_warning(tmp_path: Path) -> None:
    """Skill files written before the digests still load, with the same commands."""
    from vistiff.errors import UncheckedDataWarning

    player = PeriodicSkillPlayer(_dmp(), TOOL_DOWN)
    path = save_skill(tmp_path / "old.npz", player)
    _no_digests(path)
    with pytest.warns(UncheckedDataWarning, match="without digests"):
        loaded = load_skill(path)
    _same_commands(player, loaded)
