"""The overlap check the experiments' figure tests use, on figures whose overlaps are known."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from helpers import overlapping_labels  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def test_texts_on_the_same_spot_overlap_and_texts_apart_do_not() -> None:
    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.text(0.5, 0.5, "AAAA")
    ax.text(0.52, 0.5, "BBBB")
    ax.text(0.05, 0.9, "far away")
    ax.text(0.5, 0.5, "")  # empty: nothing is drawn
    ax.text(0.5, 0.5, "hidden", visible=False)
    ax.annotate("note", xy=(0.5, 0.5), xytext=(0.8, 0.1), arrowprops={"arrowstyle": "->"})
    assert overlapping_labels(fig) == [("AAAA", "BBBB")]


def test_crowded_tick_labels_overlap_and_spaced_ones_do_not() -> None:
    fig = Figure(figsize=(3, 2))
    crowded, spaced = fig.subplots(2, 1)
    crowded.set_xticks(range(12), labels=[f"label {i}" for i in range(12)])
    spaced.set_xticks([0, 11], labels=["0", "11"])
    spaced.set_xlim(0, 11)
    pairs = overlapping_labels(fig)
    assert ("label 0", "label 1") in pairs
    assert all("11" not in (a, b) and "0" not in (a, b) for a, b in pairs)


def test_texts_of_different_axes_overlap_and_undrawn_ticks_do_not_count() -> None:
    fig = Figure(figsize=(4, 3))
    left, right = fig.subplots(1, 2)
    left.set_title("a title long enough to run into the next axes")
    right.set_title("second")
    right.set_xticks([0, 1, 5], labels=["0", "1", "beyond the limits"])
    right.set_xlim(0, 1)  # the tick at 5 is kept but not drawn
    for ax in (left, right):
        ax.set_yticks([])  # their top labels would meet the long title too
    assert overlapping_labels(fig) == [("a title long enough to run into the next axes",
                                        "second")]
