"""What the hrl experiment trains per task: the impedance method, MAPLE at every
stiffness of a sweep (its entry is the best of them, not the top of the range), MAPLE at
the paper's fixed stiffness (the paper's baseline), and two ablations of the impedance
method where stiffness matters most."""

from __future__ import annotations

from dataclasses import dataclass, field

from vistiff.tasks.registry import task_class

#: MAPLE's static stiffness sweep, as fractions of the task's stiffness range
#: (``--quick``: the top only).
MAPLE_SWEEP = (0.125, 0.5, 1.0)
#: Tasks that also train the impedance method without the coupled stiffness affordance
#: and without the adaptive stiffness law.
ABLATION_TASKS = ("door", "wipe")
#: N/m: robosuite's OSC default kp, at which MAPLE's public code runs (the HRL paper's
#: baseline).
PAPER_STIFFNESS = 150.0
#: The label of MAPLE at :data:`PAPER_STIFFNESS`, apart from the sweep.
PAPER_LABEL = "maple-paper"


@dataclass(frozen=True)
class Arm:
    """One training configuration of a task.

    Attributes
    ----------
    label : str
        Its key in ``metrics.json`` and the middle of its run folders' names.
    method : str
        "impedance" or "maple".
    adaptive : bool, optional
        Adaptive stiffness (None: the method's default).
    env_options : dict
        :attr:`vistiff.rl.train.TrainConfig.env_options`.
    """

    label: str
    method: str
    adaptive: bool | None = None
    env_options: dict = field(default_factory=dict, hash=False)


def maple_stiffnesses(task: str, quick: bool) -> list[float]:
    """MAPLE's sweep for ``task``, N/m."""
    lo, hi = task_class(task).stiffness_range
    return [float(round(lo + f * (hi - lo))) for f in ((1.0,) if quick else MAPLE_SWEEP)]


def arms(task: str, quick: bool) -> list[Arm]:
    """Every configuration the experiment trains on ``task``."""
    out = [Arm("impedance", "impedance")]
    out += [Arm(f"maple-K{k:g}", "maple", env_options={"static_stiffness": k})
            for k in maple_stiffnesses(task, quick)]
    out.append(Arm(PAPER_LABEL, "maple", env_options={"static_stiffness": PAPER_STIFFNESS}))
    if task in ABLATION_TASKS:
        out += [Arm("impedance-uncoupled", "impedance",
                    env_options={"coupled_affordance": False}),
                Arm("impedance-nonadaptive", "impedance", adaptive=False)]
    return out


def pick_maple(entries: dict[str, dict], task_arms: list[Arm]) -> None:
    """Replace the sweep's entries of ``entries`` (label → metrics) by ``maple_sweep``
    (one entry per stiffness, with ``static_stiffness_N_per_m`` and ``run_label``) and
    ``maple``: the entry of highest success rate, ties to the lower mean contact force.
    The paper's baseline stays apart, as ``maple_paper``."""
    sweep = []
    for arm in task_arms:
        if arm.label == PAPER_LABEL:
            entries["maple_paper"] = {**entries.pop(arm.label), "run_label": arm.label,
                                      "static_stiffness_N_per_m": PAPER_STIFFNESS}
        elif arm.method == "maple":
            sweep.append({**entries.pop(arm.label), "run_label": arm.label,
                          "static_stiffness_N_per_m": arm.env_options["static_stiffness"]})
    entries["maple_sweep"] = sweep
    entries["maple"] = dict(max(sweep, key=lambda e: (e["success_rate"], -e["mean_force_N"])))
