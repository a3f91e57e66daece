"""Demo files you can trust: bounded-time reads of damaged files, checksums that catch
damaged data, salvage of the rest, and a fuzzed matrix of damaged files (a fixed sample in
the default run, 240 cases in the slow set)."""

from __future__ import annotations

import faulthandler
import os
import struct
import subprocess
import sys
import time
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from vistiff.data import DemoRecorder, load_demos
from vistiff.data._hdf5 import lookup3
from vistiff.errors import (
    DamagedDataWarning,
    DamagedFileError,
    InvalidArgumentError,
    UncheckedDataWarning,
    VistiffError,
)

DEMOS, SAMPLES = 3, 3000


def _sample(i: int, rng: np.random.Generator) -> dict:
    return {"time": i * 0.01, "cmd_pos": rng.random(3), "cmd_quat": np.array([1.0, 0, 0, 0]),
            "cmd_stiffness": np.full(6, 300.0), "tcp_pos": rng.random(3),
            "tcp_quat": np.array([1.0, 0, 0, 0]), "tcp_twist": rng.random(6),
            "wrench": rng.random(6), "gripper": 0.04}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """Three demonstrations of 3000 samples, recorded as the teaching loop records them."""
    path = tmp_path_factory.mktemp("files") / "demos.h5"
    rng = np.random.default_rng(0)
    rec = DemoRecorder(path, chunk=500)
    for _ in range(DEMOS):
        rec.start("cut", 0, "virtual", 1000.0, 100.0)
        for i in range(SAMPLES):
            rec.append(**_sample(i, rng))
        rec.stop()
    return path


def _same(a, b) -> bool:
    return [d.name for d in a] == [d.name for d in b] and all(
        all(np.array_equal(x[k], y[k]) for k in x.fields) for x, y in zip(a, b, strict=True))


def test_lookup3_reproduces_the_checksums_hdf5_stores_in_its_superblocks(recorded,
                                                                         tmp_path) -> None:
    other = tmp_path / "other.h5"
    with h5py.File(other, "w", libver="latest") as f:
        f.create_dataset("x", data=np.arange(10))
    for path in (recorded, other):
        head = path.read_bytes()[:48]
        assert lookup3(head[:44]) == struct.unpack_from("<I", head, 44)[0]
    # Bob Jenkins' published test value: hashlittle("Four score and seven years ago", 30, 0).
    assert lookup3(b"Four score and seven years ago") == 0x17770551


def test_a_truncated_file_is_refused_at_once_and_export_does_not_hang(recorded,
                                                                      tmp_path) -> None:
    data = recorded.read_bytes()
    for cut in (len(data) // 4, len(data) // 2, len(data) - 1000):
        trunc = tmp_path / f"trunc_{cut}.h5"
        trunc.write_bytes(data[:cut])
        with pytest.raises(VistiffError, match=f"truncated: {cut} of the {len(data)} bytes"):
            load_demos(trunc)
    # What hung before (h5py's SWMR reader waiting on the missing metadata): the CLI.
    start = time.perf_counter()
    cli = "from vistiff.cli import app; app()"
    res = subprocess.run([sys.executable, "-c", cli, "data", "export", str(trunc),
                          "--format", "robomimic", "--out", str(tmp_path / "x.hdf5")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "truncated" in res.stdout, res.stdout + res.stderr
    assert not (tmp_path / "x.hdf5").exists()
    print(f"CLI on a truncated file: {time.perf_counter() - start:.1f} s")


def test_zeroed_data_is_refused_naming_its_demo_and_field_and_salvage_keeps_the_rest(
        recorded, tmp_path) -> None:
    """50 kB zeroed in the middle of the file, as in the report: refused by checksum; with
    salvage, the other demonstrations read back equal to the original."""
    data = bytearray(recorded.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 50_000] = bytes(50_000)
    bad = tmp_path / "zeroed.h5"
    bad.write_bytes(bytes(data))
    with pytest.raises(DamagedFileError) as err:
        load_demos(bad)
    assert err.value.path == str(bad) and err.value.episode.startswith("demo_")
    assert err.value.field in err.value.args[0] and "checksum" in err.value.args[0]
    with pytest.warns(DamagedDataWarning, match=err.value.episode):
        kept = load_demos(bad, salvage=True)
    original = {d.name: d for d in load_demos(recorded)}
    assert 0 < len(kept) < DEMOS and err.value.episode not in {d.name for d in kept}
    assert _same(kept, [original[d.name] for d in kept])


def test_a_file_written_without_checksums_loads_with_a_warning(recorded, tmp_path) -> None:
    old = tmp_path / "old.h5"
    with h5py.File(recorded, "r") as src, h5py.File(old, "w", libver="latest") as dst:
        dst.create_group("data").attrs.update(src["data"].attrs)
        for name, g in src["data"].items():
            out = dst["data"].create_group(name)
            out.attrs.update(g.attrs)
            for key, ds in g.items():
                out.create_dataset(key, data=ds[()])  # no fletcher32: an older vistiff
    with pytest.warns(UncheckedDataWarning, match="without checksums"):
        assert _same(load_demos(old), load_demos(recorded))


def _damage(data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """One damaged variant of ``data`` (``kind``: see :data:`KINDS`)."""
    b, n = bytearray(data), len(data)
    if kind == "truncate":
        return bytes(b[:int(rng.integers(0, n))])
    if kind in ("zero", "random"):
        start, size = int(rng.integers(0, n)), int(rng.integers(1, 60_000))
        end = min(n, start + size)
        b[start:end] = bytes(end - start) if kind == "zero" else rng.bytes(end - start)
        return bytes(b)
    if kind == "bitflip":
        for pos in rng.integers(0, n, size=int(rng.integers(1, 9))):
            b[int(pos)] ^= 1 << int(rng.integers(0, 8))
        return bytes(b)
    if kind == "huge":  # the superblock's end of file, or any 8 bytes, set enormous
        pos = 28 if rng.random() < 0.5 else int(rng.integers(0, n - 8))
        struct.pack_into("<Q", b, pos, 2 ** 62)
        return bytes(b)
    raise ValueError(kind)


KINDS = ("truncate", "zero", "random", "bitflip", "huge")


def _salvaged(path: Path, original: list) -> str:
    """A refused file read again with salvage: refused, or the demos it keeps are equal to
    the original's of the same name."""
    by_name = {d.name: d for d in original}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            kept = load_demos(path, salvage=True)
    except VistiffError as exc:
        assert str(path) in str(exc), exc
        return "refused"
    assert _same(kept, [by_name[d.name] for d in kept]), "salvaged data differs"
    return f"salvaged {len(kept)} of {len(original)}"


def _outcomes(recorded: Path, tmp: Path, n_per_kind: int, seed: int) -> dict:
    """The matrix for demo files: a refused variant is read again with salvage."""
    original = load_demos(recorded)
    return _matrix(recorded, load_demos, _same, tmp, n_per_kind, seed,
                   on_refused=lambda path: _salvaged(path, original))


def test_odd_files_are_refused_by_name(recorded, tmp_path) -> None:
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    npz = tmp_path / "skill.h5"
    np.savez(tmp_path / "skill.npz", x=np.zeros(3))
    npz.write_bytes((tmp_path / "skill.npz").read_bytes())
    loop = tmp_path / "loop.h5"
    os.symlink(loop, loop)
    for path in (empty, npz, tmp_path, loop):
        with pytest.raises(VistiffError, match=str(path.name)):
            load_demos(path)


def test_a_sample_of_damaged_files_is_refused_or_read_whole(recorded, tmp_path) -> None:
    res = _outcomes(recorded, tmp_path, n_per_kind=6, seed=1)
    assert sum(res["counts"].values()) == 6 * len(KINDS)
    print(res)


@pytest.mark.slow
def test_the_damaged_file_matrix(recorded, tmp_path) -> None:
    """48 variants per damage kind, 240 in all."""
    res = _outcomes(recorded, tmp_path, n_per_kind=48, seed=2)
    assert sum(res["counts"].values()) == 48 * len(KINDS)
    print(res)


_CHILD = """
import sys, time, numpy as np
from vistiff.data import DemoRecorder, FIELDS, write_demo
path, writer, n = sys.argv[1], sys.argv[2], 300
q = np.array([1.0, 0.0, 0.0, 0.0])

def sample(d, i):
    s = {k: np.full(sh, d * 1e6 + i) for k, sh in FIELDS.items()}
    s["time"], s["cmd_quat"], s["tcp_quat"] = d * 1e3 + i * 0.001, q, q
    return s

rec = DemoRecorder(path, flush_every=0.02) if writer == "recorder" else None
for d in range(10 ** 6):
    if rec is not None:
        rec.start("cut", 0, "virtual", 1000, 1000)
        for i in range(n):
            rec.append(**sample(d, i))
            if i % 50 == 0:
                time.sleep(0.002)
        rec.stop()
    else:
        s = [sample(d, i) for i in range(n)]
        write_demo(path, {"task": "cut", "seed": 0, "device": "policy", "control_hz": 20.0,
                          "record_hz": 20.0}, {k: np.array([x[k] for x in s]) for k in FIELDS})
    if d == 1:
        print("recording", flush=True)
"""


def _kill_and_read(paths: list[Path], writer: str, rng: np.random.Generator) -> list[dict]:
    """Start one writer per path (together: their start-up is most of the cost), SIGKILL
    each at a random moment once it is writing, read every file back: each complete
    demonstration whole, the interrupted one (if any) a prefix marked incomplete."""
    import signal

    children = [subprocess.Popen([sys.executable, "-c", _CHILD, str(path), writer],
                                 stdout=subprocess.PIPE, text=True) for path in paths]
    try:
        for child in children:
            assert child.stdout.readline().strip() == "recording"
            time.sleep(float(rng.uniform(0.0, 0.5)))
            os.kill(child.pid, signal.SIGKILL)
    finally:
        for child in children:
            if child.poll() is None:
                child.kill()
            child.wait()
    return [_read_killed(path) for path in paths]


def _read_killed(path: Path) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        demos = load_demos(path)
    for d in demos:
        k = int(d.name[5:])
        n = len(d)
        assert n == 300 or not d.attrs["complete"], (d.name, n)
        np.testing.assert_array_equal(d["cmd_pos"][:, 0], k * 1e6 + np.arange(n))
    assert [int(d.name[5:]) for d in demos][:2] == [0, 1]
    return {"demos": len(demos), "partial": sum(not d.attrs["complete"] for d in demos)}


@pytest.mark.slow
@pytest.mark.parametrize("writer", ["recorder", "write_demo"])
def test_recordings_killed_at_random_moments_read_back(tmp_path, writer) -> None:
    """12 writers killed with SIGKILL at random moments (the teaching recorder in SWMR
    mode; write_demo, which eval --record and the experiments' episodes use): each file
    reads back, complete demonstrations whole, an interrupted one marked partial."""
    rng = np.random.default_rng(3)
    results = [r for batch in range(3) for r in _kill_and_read(
        [tmp_path / f"{writer}_{batch}_{i}.h5" for i in range(4)], writer, rng)]
    print(writer, f"{len(results)} of 12 readable;",
          f"{sum(r['partial'] for r in results)} with a partial demonstration;",
          f"demonstrations per file {min(r['demos'] for r in results)}-"
          f"{max(r['demos'] for r in results)}")



def test_recording_again_after_a_killed_recorder_is_refused_with_the_remedy(tmp_path):
    """A recorder killed mid-demonstration leaves the file flagged as being written: a new
    recorder on it says so, with the remedy, and the file still reads back."""
    import signal

    path = tmp_path / "killed.h5"
    # Killed while a demonstration is open (SWMR writing), after two whole ones.
    mid_demo = _CHILD.replace('print("recording", flush=True)',
                              'rec.start("cut", 0, "virtual", 1000, 1000); '
                              'rec.append(**sample(2, 0)); rec.flush(); '
                              'print("recording", flush=True); time.sleep(60)')
    child = subprocess.Popen([sys.executable, "-c", mid_demo, str(path), "recorder"],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "recording"
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait()
    with pytest.raises(InvalidArgumentError, match=r"h5clear -s .*killed\.h5"):
        DemoRecorder(path).start("cut", 0, "virtual", 1000, 1000)
    assert not list(tmp_path.glob(".killed.h5.*.part"))  # the refused copy is gone
    assert _read_killed(path)["demos"] >= 2

def _matrix(source: Path, load, same, tmp: Path, n_per_kind: int, seed: int,
            errors=(VistiffError,), checked: bool = True, on_refused=None) -> dict:
    """The damaged-file matrix for any single-file format: each variant of ``source`` is
    refused by ``load`` with an error naming the file (then ``on_refused(path)`` gives the
    outcome, if given), or loads ``same`` as the original. A format without a checksum
    (``checked`` False) may also read damage as data: counted as "read, different", not
    failed. A hang dumps the stacks and ends the run (faulthandler) instead of waiting."""
    original = load(source)
    data = source.read_bytes()
    rng = np.random.default_rng(seed)
    counts, longest = {}, 0.0
    for kind in KINDS:
        for i in range(n_per_kind):
            path = tmp / f"{kind}_{i}{source.suffix}"
            path.write_bytes(_damage(data, kind, rng))
            start = time.perf_counter()
            faulthandler.dump_traceback_later(60, exit=True)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    got = load(path)
                if same(got, original):
                    outcome = "equal"
                else:
                    assert not checked, f"{kind} #{i}: loaded data differs"
                    outcome = "read, different"
            except errors as exc:
                assert str(path) in str(exc), exc
                outcome = "refused" if on_refused is None else on_refused(path)
            finally:
                faulthandler.cancel_dump_traceback_later()
            longest = max(longest, time.perf_counter() - start)
            counts[kind, outcome] = counts.get((kind, outcome), 0) + 1
            path.unlink()
    return {"counts": counts, "longest_s": longest}


def _skill_file(tmp: Path) -> Path:
    from vistiff.frames import TOOL_DOWN
    from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer, save_skill

    t = np.linspace(0.0, 8.0, 400)
    w = 2 * np.pi * t / 4.0
    y = np.column_stack([0.5 + 0.05 * np.sin(w), 0.1 * np.cos(w), 0.3 + 0 * w,
                         900 + 800 * np.sin(w), 600 + 0 * w, 1200 + 900 * np.cos(2 * w)])
    dmp = PeriodicDMP(6, n_kernels=20).fit(t, y, omega=2 * np.pi / 4.0)
    return save_skill(tmp / "skill.npz", PeriodicSkillPlayer(dmp, TOOL_DOWN))


def _same_skill(a, b) -> bool:
    return all(np.array_equal(getattr(a.dmp, k), getattr(b.dmp, k))
               for k in ("weights", "centers", "a", "b")) and a.dmp.omega == b.dmp.omega


def _checkpoint_file(tmp: Path) -> Path:
    pytest.importorskip("torch")
    from helpers import TINY

    from vistiff.rl.replay import ReplayBuffer
    from vistiff.rl.sac import HybridSAC, SACConfig
    from vistiff.rl.train import Counters, save_checkpoint

    rng = np.random.default_rng(0)
    buffer = ReplayBuffer(500, 5, 4)
    for _ in range(500):
        buffer.add(rng.random(5), 1, rng.random(4), 0.5, rng.random(5), False)
    path = tmp / "checkpoint.pt"
    save_checkpoint(path, HybridSAC(5, 3, 4, SACConfig(**TINY), seed=1), buffer, rng,
                    Counters(), {"train": [], "eval": []})
    return path


def _load_checkpoint(path: Path) -> dict:
    from vistiff.rl.train import load_checkpoint

    return load_checkpoint(path)


def _same_state(a: dict, b: dict) -> bool:
    from vistiff.rl._digest import state_digest

    return state_digest(a) == state_digest(b)


def _csv_file(tmp: Path) -> Path:
    rng = np.random.default_rng(0)
    path = tmp / "emg.csv"
    rows = ["time,flexor,extensor"] + [f"{i / 2000:.6f},{a:.6f},{b:.6f}"
                                       for i, (a, b) in enumerate(rng.normal(size=(4000, 2)))]
    path.write_text("\n".join(rows) + "\n")
    return path


def _edf_file(tmp: Path) -> Path:
    pyedflib = pytest.importorskip("pyedflib", reason="pyedflib is not installed (the EDF "
                                   "reader's optional package)")
    path = tmp / "emg.edf"
    signals = np.random.default_rng(0).normal(size=(2, 4000)) * 100
    with pyedflib.EdfWriter(str(path), 2, file_type=pyedflib.FILETYPE_EDFPLUS) as w:
        w.setSignalHeaders([{"label": n, "dimension": "uV", "sample_frequency": 2000,
                             "physical_max": 1000, "physical_min": -1000,
                             "digital_max": 32767, "digital_min": -32768, "transducer": "",
                             "prefilter": ""} for n in ("flexor", "extensor")])
        w.writeSamples(list(signals))
    return path


def _c3d_file(tmp: Path) -> Path:
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d is not installed (the C3D reader's "
                                "optional package)")
    c = ezc3d.c3d()
    c["parameters"]["ANALOG"]["RATE"]["value"] = [2000.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("flexor", "extensor")
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("marker",)
    points = np.zeros((4, 1, 200))
    points[3] = 1.0
    c["data"]["points"] = points
    c["data"]["analogs"] = np.random.default_rng(0).normal(size=(1, 2, 4000))
    path = tmp / "emg.c3d"
    c.write(str(path))
    return path


def _read_emg(path: Path):
    from vistiff.signals.readers import read_csv

    return read_csv(path, {"flexor": "flexor", "extensor": "extensor"}, time_column="time")


# c3d's sample (12 s: each file is parsed in a forked process) runs with the slow set.
@pytest.mark.parametrize("fmt", ["skill", "checkpoint", "csv", "edf",
                                 pytest.param("c3d", marks=pytest.mark.slow)])
def test_a_sample_of_damaged_skill_checkpoint_and_semg_files(tmp_path, fmt) -> None:
    res = _formats(fmt, tmp_path, 4, seed=5)
    assert sum(res["counts"].values()) == 4 * len(KINDS)


def _formats(fmt: str, tmp: Path, n: int, seed: int) -> dict:
    from vistiff.skills import load_skill

    if fmt == "skill":
        return _matrix(_skill_file(tmp), load_skill, _same_skill, tmp, n, seed)
    if fmt == "checkpoint":
        return _matrix(_checkpoint_file(tmp), _load_checkpoint, _same_state, tmp, n, seed)
    if fmt in ("edf", "c3d"):
        # Neither format has a checksum either: counted as for the CSV.
        from vistiff.signals.readers import read_c3d, read_edf

        source = _edf_file(tmp) if fmt == "edf" else _c3d_file(tmp)
        return _matrix(source, read_edf if fmt == "edf" else read_c3d,
                       lambda a, b: a[1] == b[1] and np.array_equal(a[0], b[0]), tmp, n, seed,
                       checked=False)
    if fmt == "csv":
        # A CSV has no checksum: a cut at a line end, or a digit flipped into another digit,
        # still reads as numbers. Counted, not failed; no hang or stray exception allowed.
        return _matrix(_csv_file(tmp), _read_emg,
                       lambda a, b: a[1] == b[1] and np.array_equal(a[0], b[0]), tmp, n, seed,
                       checked=False)
    raise ValueError(fmt)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["skill", "checkpoint", "csv", "edf", "c3d"])
def test_the_damaged_file_matrix_of_skill_checkpoint_and_semg_files(tmp_path, fmt) -> None:
    res = _formats(fmt, tmp_path, 48, seed=6)
    assert sum(res["counts"].values()) == 48 * len(KINDS)
    print(fmt, res)


def _lerobot_outcomes(recorded: Path, tmp: Path, n_per_kind: int, seed: int) -> dict:
    """The matrix for an exported LeRobot dataset: its data parquet (page CRCs written and
    verified) or its meta/info.json damaged; refused naming the dataset, or read equal."""
    import shutil

    from vistiff.data.lerobot import export_lerobot, read_lerobot

    source = tmp / "ds"
    export_lerobot(recorded, source)
    original = read_lerobot(source)
    targets = {"data": next((source / "data").glob("*/*.parquet")).relative_to(source),
               "info": Path("meta/info.json")}
    rng = np.random.default_rng(seed)
    counts = {}
    for kind in KINDS:
        for i in range(n_per_kind):
            which = "data" if i % 4 else "info"
            root = tmp / f"v_{kind}_{i}"
            shutil.copytree(source, root)
            path = root / targets[which]
            path.write_bytes(_damage(path.read_bytes(), kind, rng))
            faulthandler.dump_traceback_later(60, exit=True)
            try:
                info, eps = read_lerobot(root)
                same = info == original[0] and len(eps) == len(original[1]) and all(
                    a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
                    for a, b in zip(eps, original[1], strict=True))
                assert same, f"{which} {kind} #{i}: read different data"
                outcome = "equal"
            except VistiffError as exc:
                assert str(root) in str(exc), exc
                outcome = "refused"
            finally:
                faulthandler.cancel_dump_traceback_later()
            counts[which, kind, outcome] = counts.get((which, kind, outcome), 0) + 1
            shutil.rmtree(root)
    return counts


def test_a_sample_of_damaged_lerobot_datasets(recorded, tmp_path) -> None:
    counts = _lerobot_outcomes(recorded, tmp_path, 4, seed=7)
    assert sum(counts.values()) == 4 * len(KINDS)


@pytest.mark.slow
def test_the_damaged_lerobot_dataset_matrix(recorded, tmp_path) -> None:
    counts = _lerobot_outcomes(recorded, tmp_path, 48, seed=8)
    assert sum(counts.values()) == 48 * len(KINDS)
    print(counts)


def _robomimic_file(recorded: Path, tmp: Path) -> Path:
    from vistiff.data.robomimic import export_robomimic

    export_robomimic(recorded, tmp / "robomimic.hdf5")
    return tmp / "robomimic.hdf5"


def _robomimic_info(path: Path) -> dict:
    from vistiff.data.info import info

    return info(path)


def test_a_sample_of_damaged_robomimic_files(recorded, tmp_path) -> None:
    res = _matrix(_robomimic_file(recorded, tmp_path), _robomimic_info, dict.__eq__,
                  tmp_path, 4, seed=9)
    assert sum(res["counts"].values()) == 4 * len(KINDS)


@pytest.mark.slow
def test_the_damaged_robomimic_file_matrix(recorded, tmp_path) -> None:
    """What ``vistiff data info`` reads of a robomimic export (attributes, the stiffness
    actions), under the same 240 kinds of damage."""
    res = _matrix(_robomimic_file(recorded, tmp_path), _robomimic_info, dict.__eq__,
                  tmp_path, 48, seed=10)
    assert sum(res["counts"].values()) == 48 * len(KINDS)
    print(res)


def _edit_demo(path: Path, edit: str) -> None:
    """One structural edit of demo_1 in place (h5py, the file stays valid HDF5)."""
    with h5py.File(path, "a") as f:
        g = f["data/demo_1"]
        n = g["time"].shape[0]
        if edit == "int dtype":
            del g["wrench"]
            g["wrench"] = np.zeros((n, 6), dtype="i8")
        elif edit == "string dtype":
            del g["gripper"]
            g["gripper"] = np.array([b"open"] * n)
        elif edit == "wrong shape":
            del g["tcp_pos"]
            g["tcp_pos"] = np.zeros((n, 2))
        elif edit == "missing field":
            del g["cmd_stiffness"]
        elif edit == "extra field":
            g["my_notes"] = np.zeros(n)
        elif edit in ("nan", "inf"):
            w = g["wrench"][()]
            w[n // 2, 2] = np.nan if edit == "nan" else np.inf
            g["wrench"][...] = w
        elif edit == "huge declared size":
            del g["gripper"]
            g.create_dataset("gripper", shape=(2 ** 40,), chunks=(1024,), dtype="f8",
                             fletcher32=True)
        elif edit == "missing attribute":
            del g.attrs["record_hz"]
        elif edit == "group as field":
            del g["time"]
            g.create_group("time")
        else:
            raise ValueError(edit)


EDITS = ("int dtype", "string dtype", "wrong shape", "missing field", "extra field", "nan",
         "inf", "huge declared size", "missing attribute", "group as field")


@pytest.mark.parametrize("edit", EDITS)
def test_structural_damage_is_refused_by_name(recorded, tmp_path, edit) -> None:
    """Wrong dtypes and shapes, missing and extra fields, NaN and inf, a huge declared
    size: refused naming the file and the demonstration, except an extra field, which is
    ignored (the rest loads equal)."""
    import shutil

    path = tmp_path / "edited.h5"
    shutil.copy(recorded, path)
    _edit_demo(path, edit)
    faulthandler.dump_traceback_later(60, exit=True)
    try:
        if edit == "extra field":
            assert _same(load_demos(path), load_demos(recorded))
            return
        with pytest.raises(VistiffError) as err:
            load_demos(path)
    finally:
        faulthandler.cancel_dump_traceback_later()
    assert f"{path}:demo_1" in str(err.value)


def test_a_demo_killed_mid_flush_keeps_the_samples_every_field_holds(recorded,
                                                                   tmp_path) -> None:
    """The recorder resizes field after field when it flushes: killed in between, the
    interrupted demonstration keeps the rows all fields have (a complete one that differs
    in length is refused)."""
    import shutil

    path = tmp_path / "mid_flush.h5"
    shutil.copy(recorded, path)
    with h5py.File(path, "a") as f:
        g = f["data/demo_2"]
        g["complete"][0] = 0
        for key in ("tcp_pos", "wrench"):
            g[key].resize(SAMPLES - 500, axis=0)
    demos = load_demos(path)
    full = load_demos(recorded)[2]
    assert len(demos[2]) == SAMPLES - 500 and not demos[2].attrs["complete"]
    assert all(np.array_equal(demos[2][k], full[k][:SAMPLES - 500]) for k in full.fields)
