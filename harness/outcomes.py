"""What a sweep measures in each approach-and-touch co-simulation (one row of the outcome table).

The measures read the recorded rows of a ``SimulationResult`` (communication points and both limits of every
located event) and the parameters after initialization.  The sweep engine (``harness.cosim.sweep``) knows nothing
of them: it calls ``contact_outcomes(result)`` and writes the columns named in ``CONTACT_COLUMNS``.
"""

from __future__ import annotations

import math

import numpy as np

from harness.cosim.master import SimulationResult

SETTLE_BAND = 0.02  # settled: |Fc - Fd| <= 2 % of Fd from then on

# column: (type, description)
CONTACT_COLUMNS: dict[str, tuple[type, str]] = {
    "impacts": (int, "contact onsets (plant.impacts at the end)"),
    "lift_offs": (int, "contact openings after an onset (in_contact true -> false between rows)"),
    "min_contact_force": (float, "smallest Fc from the first contact on [N]: 0 after a lift-off; in contact the "
                                 "plant's exact Fc_min, between communication points too"),
    "peak_contact_force": (float, "largest Fc at the recorded rows [N]"),
    "contact_time": (float, "time of the first row in contact [s] (with event location: the located onset)"),
    "settle_time": (float, "first row time from which |Fc - Fd| <= 2 % Fd at every later row [s]; empty if "
                           "never"),
    # at the stop time the force may still be settling (zeta = 0.1 at the paper's values: at t = 1 s it is a
    # transient), so these are named for the instant, not as steady-state errors
    "x2_at_stop_minus_rest": (float, "x2 at the stop time minus the rest position -Fd/k of the plant's k [m]"),
    "Fc_at_stop_minus_Fd": (float, "Fc at the stop time minus Fd [N]"),
}


def contact_outcomes(result: SimulationResult) -> dict:
    """The measures of ``CONTACT_COLUMNS`` for one co-simulation of plant and controller."""
    values = result.values
    time = values["time"]
    force = values["plant.Fc"]
    contact = values["plant.in_contact"].astype(bool)
    desired = float(result.parameters["controller.Fd"])
    stiffness = float(result.parameters["plant.k"])
    touched = np.flatnonzero(contact)
    if len(touched):
        first = touched[0]
        after = slice(first, None)
        # in contact Fc_min is the exact smallest force since the last onset; apart the force is 0
        in_contact_min = np.where(contact[after], np.minimum(force[after], values["plant.Fc_min"][after]), 0.0)
        min_force = float(in_contact_min.min())
        contact_time = float(time[first])
        lift_offs = int(np.count_nonzero(contact[first:-1] & ~contact[first + 1:]))
    else:
        min_force, contact_time, lift_offs = math.nan, math.nan, 0
    outside = np.flatnonzero(np.abs(force - desired) > SETTLE_BAND * desired)
    if not len(outside):
        settle_time = float(time[0])
    elif outside[-1] + 1 < len(time):
        settle_time = float(time[outside[-1] + 1])
    else:
        settle_time = math.nan
    return {
        "impacts": int(values["plant.impacts"][-1]),
        "lift_offs": lift_offs,
        "min_contact_force": min_force,
        "peak_contact_force": float(force.max()),
        "contact_time": contact_time,
        "settle_time": settle_time,
        "x2_at_stop_minus_rest": float(values["plant.x2"][-1] + desired / stiffness),
        "Fc_at_stop_minus_Fd": float(force[-1] - desired),
    }


contact_outcomes.columns = {name: kind for name, (kind, _) in CONTACT_COLUMNS.items()}
