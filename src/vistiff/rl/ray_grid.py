"""The hrl experiment's runs as Ray Tune trials (``vistiff experiment hrl --ray``).

Needs Ray Tune: ``pip install "vistiff[distributed]"``.

- ``address="local"`` starts Ray on this machine with its usable cores; ``"auto"`` joins
  the cluster this machine belongs to; ``"HOST:PORT"`` joins the cluster whose head
  listens there (checked to answer within :data:`CONNECT_TIMEOUT_S` first, so a wrong
  address is an error, not a hang).
- Each trial is one training run. It reserves the learner and its env workers as one
  placement group of ``1 + workers`` CPUs in a single bundle: the workers are processes
  of the trial, so they must share its node.
- A trial reports the whole run folder (config, checkpoint, logs) to Tune after every
  checkpoint; Tune keeps it under ``storage`` (for a cluster: a path every node reaches,
  e.g. NFS or ``s3://``). A trial that fails is restarted by Tune from its last reported
  checkpoint, and the run resumes from it.
- When the grid is done, every run folder is copied from its final checkpoint to
  ``OUT/runs/<name>``, where the experiment evaluates and compares them.
"""

from __future__ import annotations

import shutil
import socket
import tempfile
from dataclasses import asdict
from pathlib import Path

from vistiff.errors import InvalidArgumentError, VistiffError
from vistiff.rl.train import TrainConfig, train
from vistiff.rl.workers import usable_cores

#: How to install what ``--ray`` needs.
INSTALL = 'pip install "vistiff[distributed]"'
#: Seconds a cluster address has to accept a connection.
CONNECT_TIMEOUT_S = 10.0
#: Restarts Tune grants a failed trial.
MAX_FAILURES = 2


class RayUnavailableError(VistiffError, RuntimeError):
    """Ray Tune is not installed, or the cluster cannot be reached."""


def _import_ray():
    try:
        import ray
        from ray import tune
    except ImportError as exc:
        raise RayUnavailableError(f"--ray needs Ray Tune: {INSTALL} ({exc})") from None
    return ray, tune


def _check_reachable(address: str) -> None:
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise InvalidArgumentError(f"ray address must be 'local', 'auto' or HOST:PORT, got "
                                   f"{address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise RayUnavailableError(f"no Ray cluster answers at {address} within "
                                  f"{CONNECT_TIMEOUT_S:.0f} s: {exc}") from None


def connect(address: str) -> None:
    """Start or join Ray (see the module docstring for ``address``)."""
    ray, _ = _import_ray()
    if address not in ("local", "auto"):
        _check_reachable(address)
    try:
        if address == "local":
            ray.init(num_cpus=usable_cores(), include_dashboard=False,
                     ignore_reinit_error=True, log_to_driver=False)
        else:
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    except (ConnectionError, RuntimeError) as exc:
        raise RayUnavailableError(f"could not join the Ray cluster at {address!r}: "
                                  f"{exc}") from None


def _trial(params: dict) -> None:
    """One Tune trial: train (or resume from Tune's checkpoint) and report checkpoints."""
    from ray import tune

    name, crash = params["name"], params["crash_after_checkpoints"]
    config = TrainConfig.from_dict(params["configs"][name])
    run = Path(tempfile.mkdtemp(prefix=f"vistiff-{name}-"))
    restored = tune.get_checkpoint()
    if restored is not None:
        with restored.as_directory() as d:
            shutil.copytree(d, run, dirs_exist_ok=True)
    reported = 0

    def report(out: Path, progress: dict) -> None:
        nonlocal reported
        tune.report({**progress, "restored": restored is not None},
                    checkpoint=tune.Checkpoint.from_directory(str(out)))
        reported += 1
        if crash is not None and restored is None and reported >= crash \
                and not progress["done"]:
            raise RuntimeError(f"fault injected after {reported} checkpoints")

    try:
        if restored is not None:
            train(run, resume=True, steps=config.steps, show_progress=False,
                  on_checkpoint=report)
        else:
            train(run, config, force=True, show_progress=False, on_checkpoint=report)
    finally:
        shutil.rmtree(run, ignore_errors=True)


def run_grid(runs: dict[str, TrainConfig], runs_dir: Path, storage: Path | str,
             workers: int = 0, crash_after_checkpoints: int | None = None) -> dict[str, dict]:
    """Train every run as a Tune trial (Ray must be connected, see :func:`connect`).

    Parameters
    ----------
    runs : dict
        Run name → its configuration.
    runs_dir : Path
        Where each finished run folder is copied (``runs_dir / name``).
    storage : path or URI
        Tune's storage path for results and checkpoints.
    workers : int
        Env worker processes per trial (the trial reserves ``1 + workers`` CPUs).
    crash_after_checkpoints : int, optional
        Fault injection for tests: every trial raises once after reporting this many
        checkpoints, so that Tune must restore it.

    Returns
    -------
    dict
        Run name → the last progress it reported (see :func:`vistiff.rl.train.train`),
        plus ``restored`` (whether its last attempt started from a checkpoint Tune
        restored after a failure).
    """
    _, tune = _import_ray()
    from ray.tune import FailureConfig, RunConfig

    trainable = tune.with_resources(_trial, tune.PlacementGroupFactory([{"CPU": 1 + workers}]))
    configs = {n: {**asdict(c), "workers": workers} for n, c in runs.items()}
    tuner = tune.Tuner(
        trainable,
        param_space={"name": tune.grid_search(list(runs)), "configs": configs,
                     "crash_after_checkpoints": crash_after_checkpoints},
        run_config=RunConfig(name="hrl", storage_path=str(Path(storage).absolute())
                             if "://" not in str(storage) else str(storage),
                             failure_config=FailureConfig(max_failures=MAX_FAILURES),
                             verbose=0))
    results = tuner.fit()
    out: dict[str, dict] = {}
    for result in results:
        name = result.config["name"]
        if result.error is not None or result.checkpoint is None:
            raise VistiffError(f"Tune trial {name} failed: {result.error}")
        with result.checkpoint.as_directory() as d:
            shutil.copytree(d, Path(runs_dir) / name, dirs_exist_ok=True)
        out[name] = dict(result.metrics)
    return out
