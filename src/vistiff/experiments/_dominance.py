"""Is the learned stiffness profile dominated by a constant stiffness? (issue 11, item 2)

Two axes: success (higher is better) and peak force (lower is better). A constant
stiffness dominates when it is at least as good on both.
"""

from __future__ import annotations


def dominating(sweep: list[dict], learned: dict) -> list[dict]:
    """The entries of ``sweep`` with ``success`` ≥ and ``peak_force`` ≤ those of ``learned``."""
    return [e for e in sweep
            if e["success"] >= learned["success"] and e["peak_force"] <= learned["peak_force"]]


def sentence(sweep: list[dict], learned: dict, unit: str, success: str) -> str:
    """The verdict as a sentence computed from the numbers.

    ``unit`` is the stiffness unit; ``success`` names the success measure (e.g.
    "success rate").
    """
    dom = dominating(sweep, learned)
    head = (f"The learned profile: {success} {learned['success']:.2f}, mean peak force "
            f"{learned['peak_force']:.1f} N. ")
    if not dom:
        return head + (f"No constant stiffness is at least as good on both axes ({success} "
                       "≥ and peak force ≤): the learned profile is not dominated.")
    names = ", ".join(f"{e['stiffness']:.3g} {unit} ({success} {e['success']:.2f}, "
                      f"{e['peak_force']:.1f} N)" for e in dom)
    return head + (f"{len(dom)} constant stiffness(es) are at least as good on both axes "
                   f"({success} ≥ and peak force ≤), so the learned profile is dominated: "
                   f"{names}.")
