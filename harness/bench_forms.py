"""``python -m harness bench --forms``: the paper's 4-step scenario in each of its forms, side by side.

The forms: the FMI 2.0 Co-Simulation pair (the default), the FMI 3.0 CS pair, the FMI 3.0 Model Exchange plant
(integrated by the master, CVODE and solve_ivp) with the FMI 2.0 CS controller, and the FMI 3.0 ME plant with
the FMI 3.0 ME controller.  For each, against the closed-form reference (``harness.reference``): impacts, the
contact's time error, the largest switch-time error, |Fc - Fd| at 1 s, doStep calls, derivative evaluations
of the ME instances, and the median wall time of ``repeats`` runs, alternated so that load falls on all alike.
Then the paper's Fig. 2 case (several onsets in 3 s): the ME plant's onsets against the reference's.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from harness import reference
from harness.cosim.instances.integrators import IntegratorOptions
from harness.cosim.master import Master
from harness.cosim.system import MODEL_EXCHANGE
from harness.scenario import CONTROLLER_FMU, CONTROLLER_FMU3, PLANT_FMU, PLANT_FMU3, approach_and_touch_system

FD = 5.0
FORMS = {  # name: (plant FMU, its interface, controller FMU, its interface, integrator)
    "FMI 2.0 CS pair": (PLANT_FMU, None, CONTROLLER_FMU, None, "cvode"),
    "FMI 3.0 CS pair": (PLANT_FMU3, None, CONTROLLER_FMU3, None, "cvode"),
    "FMI 3.0 ME plant (CVODE) + FMI 2.0 CS controller": (PLANT_FMU3, MODEL_EXCHANGE, CONTROLLER_FMU, None, "cvode"),
    "FMI 3.0 ME plant (solve_ivp) + FMI 2.0 CS controller": (PLANT_FMU3, MODEL_EXCHANGE, CONTROLLER_FMU, None,
                                                             "scipy"),
    "FMI 3.0 ME plant + FMI 3.0 ME controller (CVODE)": (PLANT_FMU3, MODEL_EXCHANGE, CONTROLLER_FMU3,
                                                         MODEL_EXCHANGE, "cvode"),
}


def changes(values, column: str) -> list[float]:
    """The instants after which ``column`` takes a new value."""
    changed = np.flatnonzero(values[column][1:] != values[column][:-1]) + 1
    return [float(values["time"][i]) for i in changed]


def master_of(form: str, strategy: int = 4, start_values: dict | None = None, step: float = 1e-2) -> Master:
    plant, plant_interface, controller, controller_interface, method = FORMS[form]
    system = approach_and_touch_system(strategy, start_values, plant, controller, plant_interface,
                                       controller_interface)
    return Master(system, step=step, tolerance=1e-10, integrator=IntegratorOptions(method))


def measure_form(form: str, repeats: int) -> dict:
    meta = reference.scenario_metadata("fig6")
    seconds, result = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        result = master_of(form).simulate(0.0, 1.0)
        seconds.append(time.perf_counter() - started)
    values, stats = result.values, result.statistics
    onsets = changes(values, "plant.impacts")
    switches = changes(values, "controller.Q")
    expected = meta["schedule"]["switch_times"]
    return {"form": form, "impacts": int(values["plant.impacts"][-1]),
            "contact_error_s": onsets[0] - meta["t_contact"] if onsets else None,
            "switch_error_s": (max(abs(a - b) for a, b in zip(switches, expected))
                               if len(switches) == len(expected) else None),
            "force_error_N": abs(float(values["plant.Fc"][-1]) - FD), "do_step_calls": dict(stats.do_step_calls),
            "derivative_calls": dict(stats.derivative_calls), "wall_s": statistics.median(seconds),
            "rows": len(values)}


def fig2_onsets() -> dict:
    """The paper's Fig. 2 (Q = Fd from rest, delta = 0.2 m, several impacts): the ME plant's onsets against the
    reference's."""
    expected = [e["time"] for e in reference.scenario_metadata("fig2")["events"] if "contact" in e["kind"]]
    form = "FMI 3.0 ME plant (CVODE) + FMI 2.0 CS controller"
    values = master_of(form, 0, {"plant.delta": 0.2}).simulate(0.0, 3.0).values
    onsets = changes(values, "plant.impacts")
    return {"form": form, "onsets": len(onsets), "expected_onsets": len(expected),
            "max_onset_error_s": max(abs(a - b) for a, b in zip(onsets, expected)) if onsets else None}


def run_forms_bench(repeats: int = 5) -> dict:
    rows = {form: None for form in FORMS}
    for form in FORMS:  # one warm-up each: the FMUs loaded once per process
        master_of(form).simulate(0.0, 1.0)
    runs = {form: [] for form in FORMS}
    for _ in range(repeats):  # alternated
        for form in FORMS:
            runs[form].append(measure_form(form, 1))
    for form, measured in runs.items():
        row = measured[-1]
        row["wall_s"] = statistics.median(m["wall_s"] for m in measured)
        rows[form] = row
    results = {"forms": list(rows.values()), "fig2": fig2_onsets(), "repeats": repeats}
    print(forms_table(results))
    return results


def _seconds(value) -> str:
    return "-" if value is None else f"{value:+.1e}"


def forms_table(results: dict) -> str:
    header = ("form", "impacts", "contact err [s]", "switch err [s]", "|Fc-Fd| [N]", "doStep", "RHS", "wall [s]")
    rows = [(r["form"], str(r["impacts"]), _seconds(r["contact_error_s"]),
             "-" if r["switch_error_s"] is None else f"{r['switch_error_s']:.1e}", f"{r['force_error_N']:.1e}",
             " + ".join(str(n) for n in r["do_step_calls"].values()),
             " + ".join(str(n) for n in r["derivative_calls"].values()) or "-", f"{r['wall_s']:.3f}")
            for r in results["forms"]]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    lines = ["  ".join(f"{cell:<{w}}" if i == 0 else f"{cell:>{w}}" for i, (cell, w) in enumerate(zip(row, widths)))
             for row in (header, *rows)]
    fig2 = results["fig2"]
    lines.append(f"Fig. 2, {fig2['form']}: {fig2['onsets']} onsets (reference: {fig2['expected_onsets']}), largest "
                 f"error {fig2['max_onset_error_s']:.1e} s")
    return "\n".join(lines)
