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


def tradeoff_figure(path, sweep: list[dict], learned: dict, y_key: str, y_label: str,
                    scale: float, unit: str, title: str) -> None:
    """``y_key`` (× ``scale``) against peak force: the constant sweep and the learned profile,
    the entries that succeeded marked ✓; written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    f = [e["peak_force"] for e in sweep]
    y = [scale * e[y_key] for e in sweep]
    ax.plot(f, y, "o-", color="tab:blue", label=f"constant stiffness ({unit})")
    for e, xx, yy in zip(sweep, f, y, strict=True):
        ax.annotate(f"{e['stiffness']:.3g}{' ✓' if e['success'] else ''}", (xx, yy),
                    textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.plot(learned["peak_force"], scale * learned[y_key], "*", ms=14, color="tab:red",
            label="learned profile" + (" ✓" if learned["success"] else ""))
    ax.set_xlabel("peak force [N]")
    ax.set_ylabel(y_label)
    ax.legend(fontsize=8)
    ax.set_title(title + " (✓ = success)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
