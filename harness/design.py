"""``python -m harness design``: the paper's Table 1 (four bang-bang strategies), plus one extension.

The design itself lives in ``fmu_src/controller/bangbang_design.py`` (it ships inside the controller
FMU); this module re-exports it and adds the table, the command line and an extension beyond the paper.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from scipy.optimize import brentq

from harness.cli_util import parse_start_values
from harness.fmu_sources import model_module

bangbang_design = model_module("bangbang_design")
design = bangbang_design.design
Design = bangbang_design.Design

DEFAULTS = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
START_VALUES = {
    "m": "mass of the block [kg]",
    "k": "contact (sensor) stiffness [N/m]",
    "c": "contact (sensor) damping [N s/m]",
    "Fd": "desired contact force [N]",
    "Qm": "saturation force of the controller [N]",
}
_GRID_POINTS = 64


def design_table(m=1.0, k=100.0, c=2.0, Fd=5.0, Qm=10.0) -> list[Design]:
    """The designs of strategies 1..4 (the paper's Table 1 for the default values, Qm = 10 N)."""
    return [design(strategy, m, k, c, Fd, Qm) for strategy in (1, 2, 3, 4)]


def three_level_schedule(v_a, m, k, c, Fd, Qm):
    """EXTENSION (not in the paper). Switch times (t1, t2) of -Qm, +Qm, Fd that end at rest at x2d, for v2 <= v_a < v3.

    t1 is no longer the instant x2' = 0: braking continues into the rebound until the +Qm phase that
    follows has its next maximum of x2 exactly at x2d (so x2(t2) = x2d, x2'(t2) = 0).
    """
    propagate = bangbang_design.propagate_phase
    wn, sigma = math.sqrt(k / m), c / (2.0 * m)
    wd = math.sqrt(wn**2 - sigma**2)
    f0, x2d = Qm / k, -Fd / k
    t_turn = math.atan2(wd * v_a, wn**2 * f0 + sigma * v_a) / wd  # eq. (18)
    theta_maximum = -math.atan2(sigma, wd)  # phase angle of every maximum of x2 under +Qm

    def braked(t1):
        return propagate(0.0, -v_a, -Qm, t1, m, k, c)

    def time_to_maximum(x, v):
        # y = x2 + f0 = R cos(theta), y' + sigma y = -wd R sin(theta); a gap of ~2 pi is round-off at 0.
        y = x + f0
        gap = (theta_maximum - math.atan2(-(v + sigma * y) / wd, y)) % (2.0 * math.pi)
        return 0.0 if gap > 2.0 * math.pi - 1e-12 else gap / wd

    def peak_error(t1):
        x, v = braked(t1)
        return propagate(x, v, Qm, time_to_maximum(x, v), m, k, c)[0] - x2d

    if peak_error(t_turn) >= 0.0:  # v_a <= v2: the 2-step schedule, +Qm phase of zero length
        return t_turn, t_turn
    # After its turning point the braked x2 rises through x2d before its own maximum (beyond +f0).
    t_cross = brentq(lambda t: braked(t)[0] - x2d, t_turn, t_turn + math.pi / wd, xtol=1e-300, rtol=1e-14)
    t1 = brentq(peak_error, t_turn, t_cross, xtol=1e-300, rtol=1e-14)
    return t1, t1 + time_to_maximum(*braked(t1))


def _minimum_force(levels, switch_times, v_a, m, k, c):
    x, v, lowest = 0.0, -v_a, math.inf
    starts, ends = (0.0, *switch_times), (*switch_times, math.inf)
    for Q, start, end in zip(levels, starts, ends):
        lowest = min(lowest, bangbang_design.minimum_contact_force(x, v, Q, end - start, m, k, c)[0])
        if math.isfinite(end):
            x, v = bangbang_design.propagate_phase(x, v, Q, end - start, m, k, c)
    return lowest


def largest_contact_keeping_velocity(strategy, m, k, c, Fd, Qm) -> float | None:
    """EXTENSION, not in the paper: the fastest approach that keeps contact when the design lifts off.

    Only the 3-step design can lift off (1 and 2 steps have x2 <= 0, x2' <= 0 while braking and then
    rest; the 4-step design exists only when the 3-step one keeps contact, and then grazes at most).
    Kept structure: the same levels -Qm, +Qm, Fd, with t1 and t2 re-solved for each v_a so that the
    +Qm phase ends exactly at rest at x2d (t1 is then no longer the instant x2' = 0).  Over
    v2 < v_a < v3 (v2, v3: the 2- and 3-step designs) this family runs from the 2-step schedule to the
    paper's; any v_a >= v3 contains the lift-off of the paper's schedule.  The range is scanned on a
    geometric grid and the edge of contact (min Fc = 0) refined with Brent's method.

    Returns None when ``design(strategy, ...)`` is feasible or infeasible for another reason than
    lift-off, or when no such velocity is found.
    """
    paper = design(strategy, m, k, c, Fd, Qm)
    if paper.feasible or strategy != 3 or not (paper.reason or "").startswith("lift-off"):
        return None
    levels = paper.levels
    two_step = design(2, m, k, c, Fd, Qm)
    v2, v3 = two_step.v_approach, paper.v_approach
    known = {v3: paper.switch_times, v2: two_step.switch_times * 2}  # v2: +Qm phase of zero length

    def margin(v_a):
        schedule = known[v_a] if v_a in known else three_level_schedule(v_a, m, k, c, Fd, Qm)
        return _minimum_force(levels, schedule, v_a, m, k, c)

    upper = v3
    inner = v2 * (v3 / v2) ** np.linspace(1.0, 0.0, _GRID_POINTS + 1)[1:-1]
    for v_a in (*inner, v2):
        if margin(v_a) >= 0.0:
            return brentq(margin, v_a, upper, xtol=1e-300, rtol=1e-12)
        upper = v_a
    return None


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser(
        "design",
        help="offline design of the four bang-bang strategies (the paper's Table 1)",
        description="Design the paper's 1- to 4-step bang-bang schedules and verify them on the exact "
        "contact trajectory.",
    )
    parser.add_argument(
        "--start-values",
        nargs="+",
        metavar="NAME VALUE",
        help="parameters as NAME VALUE pairs, names: "
        + ", ".join(f"{name} ({text}, default {DEFAULTS[name]:g})" for name, text in START_VALUES.items()),
    )
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    parser.set_defaults(func=run_design_cli)


def _value(x):
    return None if x is None or not math.isfinite(x) else x


def _as_json_object(item: Design, extension: float | None) -> dict:
    entry = {
        "strategy": item.strategy,
        "v_approach": _value(item.v_approach),
        "t1": _value(item.t1),
        "t2": _value(item.t2),
        "t3": _value(item.t3),
        "tc": _value(item.t_graze),
        "feasible": item.feasible,
        "reason": item.reason,
    }
    if not item.feasible:
        entry["extension_v_approach"] = extension
    return entry


def _cell(x) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.5f}" if abs(x) < 1e6 else f"{x:.5e}"


def _table(designs: list[Design], extensions: list[float | None], params: dict[str, float]) -> str:
    m, k, c = params["m"], params["k"], params["c"]
    zeta = c / (2.0 * math.sqrt(k * m))
    lines = [
        "Bang-bang approach-and-touch designs (paper Sec. 3, Table 1); t measured from contact",
        "parameters: "
        + ", ".join(f"{name} = {value:g}" for name, value in params.items())
        + f"  (zeta = {zeta:.5g}, wn = {math.sqrt(k / m):.5g} rad/s, x2d = {-params['Fd'] / k:.5g} m)",
        "",
        f"{'steps':>5}  {'v_a [m/s]':>11}  {'t1 [s]':>9}  {'t2 [s]':>9}  {'t3 [s]':>9}  {'tc [s]':>9}  feasible",
    ]
    for item, extension in zip(designs, extensions):
        cells = (_cell(item.v_approach), _cell(item.t1), _cell(item.t2), _cell(item.t3), _cell(item.t_graze))
        widths = (11, 9, 9, 9, 9)
        row = "  ".join(cell.rjust(width) for cell, width in zip(cells, widths))
        lines.append(f"{item.strategy:>5}  {row}  {'yes' if item.feasible else 'NO'}")
        if not item.feasible:
            lines.append(f"       reason: {item.reason}")
            if extension is not None:
                lines.append(
                    f"       extension (not in the paper): largest contact-keeping v_a = {extension:.5f} m/s "
                    "with the same levels, t1 and t2 re-solved to end at rest at x2d"
                )
    return "\n".join(lines)


def run_design_cli(args, parser) -> int:
    try:
        params = {**DEFAULTS, **parse_start_values(args.start_values, START_VALUES)}
        designs = design_table(**params)
    except (argparse.ArgumentTypeError, ValueError) as error:
        parser.error(str(error))
    extensions = [
        None if item.feasible else largest_contact_keeping_velocity(item.strategy, **params) for item in designs
    ]
    if args.json:
        print(json.dumps([_as_json_object(item, ext) for item, ext in zip(designs, extensions)], indent=2))
    else:
        print(_table(designs, extensions, params))
    return 0
