"""Metric tables of the command line: each measurement with its unit, the settings that
produced them apart, in the caption."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from rich.markup import escape
from rich.table import Table

#: Units of the measurements tasks and evaluations report ("" for a pure number).
UNITS: dict[str, str] = {
    "peak_force": "N", "mean_force": "N", "impulse": "N·s", "peak_object_force": "N",
    "peak_tracking_error": "m", "mean_tracking_error": "m", "controller_energy": "J",
    "sim_time": "s", "time_to_success": "s", "cube_height": "m", "cut_depth": "m",
    "cut_fraction": "", "distance_to_fixation": "m", "distance_to_goal": "m",
    "excessive_force_time": "s", "handle_angle": "rad", "hinge_angle": "rad",
    "screw_depth": "m", "screw_turn": "rad", "window_mean_force": "N",
    "window_std_force": "N", "wiped_fraction": "", "mean_return": "", "mean_calls": "calls",
    "mean_stiffness": "N/m", "success_rate_any_step": "",
    # the force metrics of compliance (vistiff.rl.forces), undisturbed and disturbed
    "impact_force": "N", "impacts": "", "peak_unintended_force": "N",
    "mean_unintended_force": "N", "unintended_contact_time": "s", "peak_excess_force": "N",
    "mean_excess_force": "N", "disturbed_rate": "", "disturbed_peak_force": "N",
    "disturbed_mean_force": "N",
}
UNITS.update({f"disturbed_{k}": UNITS[k] for k in (
    "impact_force", "impacts", "peak_unintended_force", "mean_unintended_force",
    "unintended_contact_time", "peak_excess_force", "mean_excess_force")})
#: Keys that are settings of the run (the task's draw or the oracle's options), not
#: measurements, with their units.
SETTINGS: dict[str, str] = {
    "thickness": "m", "toughness": "N/m", "threshold": "N", "pitch": "m/turn",
    "reference_force": "N", "noise": "action units", "stiffness": "N/m",
}


def metrics_table(title: str, values: Mapping[str, object]) -> Table:
    """A two-column table (metric with its unit, value) of the float entries of
    ``values``; the settings among them (:data:`SETTINGS`) go to the caption.

    Parameters
    ----------
    title : str
    values : mapping
        Metric name → value; non-float entries (counts, lists, names) are left out, and
        ``success_rate`` is shown in %.
    """
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    settings = []
    for key, value in values.items():
        # counts and seeds (ints), names and lists are not measurements
        if not isinstance(value, float | np.floating) or key == "success":
            continue
        if key in SETTINGS:
            settings.append(f"{key} {value:.4g} {SETTINGS[key]}")
        elif key in ("success_rate", "success_rate_any_step"):
            table.add_row(escape(key.replace("_", " ") + " [%]"), f"{100 * value:.0f}")
        else:
            unit = UNITS.get(key)
            table.add_row(escape(key if not unit else f"{key} [{unit}]"), f"{value:.4g}")
    if settings:
        table.caption = "settings: " + ", ".join(settings)
    return table
