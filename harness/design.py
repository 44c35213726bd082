"""``python -m harness design``: the paper's Table 1 (four bang-bang strategies), plus two extensions.

The design itself lives in ``fmu_src/controller/bangbang_design.py`` and the robust design (model error
and late switching, ``--uncertainty``, ``--max-delay``) in ``fmu_src/controller/bangbang_robust.py`` (both
ship inside the controller FMU); this module re-exports them and adds the tables, the frontier figure, the
command line and an extension beyond the paper for designs that lift off.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from harness.cosim.cli_util import Once, parse_relative, parse_start_values
from harness.cosim.outputs import FIGURE_SUFFIXES, OutputPathError, add_mkdir_option, check_output_path, save_figure
from harness.fmu_sources import model_module

bangbang_design = model_module("bangbang_design")
bangbang_robust = model_module("bangbang_robust")
design = bangbang_design.design
Design = bangbang_design.Design
robust_design = bangbang_robust.robust_design
Uncertainty = bangbang_robust.Uncertainty

DEFAULTS = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
START_VALUES = {
    "m": "mass of the block [kg]",
    "k": "contact (sensor) stiffness [N/m]",
    "c": "contact (sensor) damping [N s/m]",
    "Fd": "desired contact force [N]",
    "Qm": "saturation force of the controller [N]",
}
_GRID_POINTS = 64


def jacobi_max_delay(step: float) -> float:
    """How late a force change reaches the plant in a fixed-step Jacobi host of step h: at most 2 h.

    The contact at t0 in (t_j - h, t_j] reaches the controller at t_j (Fc is passed on after the step); the
    controller's answer, read at t_j before its input changed, is passed on at t_(j+1): the braking is
    h to 2 h late.  Every later switch is due at t_j + t_i, measured from the contact the controller saw
    (t_j - t0 < h late already) and applied from the first communication point at or after it (< h more),
    which passes it on at once: 0 to 2 h late.  (A host that passes the outputs on before stepping the next
    FMU, Gauss-Seidel, is faster by up to h.)"""
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be a finite time > 0 s, got {step!r}")
    return 2.0 * step


def design_table(m=1.0, k=100.0, c=2.0, Fd=5.0, Qm=10.0) -> list[Design]:
    """The designs of strategies 1..4 (the paper's Table 1 for the default values, Qm = 10 N)."""
    return [design(strategy, m, k, c, Fd, Qm) for strategy in (1, 2, 3, 4)]


def three_level_schedule(v_a, m, k, c, Fd, Qm):
    """EXTENSION (not in the paper). Switch times (t1, t2) of -Qm, +Qm, Fd that end at rest at x2d, for v2 <= v_a <= v3.

    t1 is no longer the instant x2' = 0: braking continues into the rebound until the +Qm phase that
    follows has its next maximum of x2 exactly at x2d (so x2(t2) = x2d, x2'(t2) = 0).  The robust design's
    3-step family (``bangbang_robust.family_schedule``).
    """
    times = bangbang_robust.family_schedule(3, v_a, m, k, c, Fd, Qm)
    if times is None:
        raise ValueError(f"no 3-level schedule ends at rest at x2d for v_a = {v_a!r} m/s (outside v2 to v3)")
    return times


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


def parse_uncertainty(text: str) -> dict[str, float]:
    """``"m=5%,k=0.05,c=5%"`` -> ``{"m": 0.05, ...}``: relative half-widths in [0, 1) of the true plant's m, k, c
    (written ``m`` or ``plant.m``; a percentage or a fraction, as everywhere); each name once."""
    values, given = {}, {}
    for item in text.split(","):
        name, equals, number = item.strip().partition("=")
        bare = name.strip().removeprefix("plant.")
        if not equals or bare not in ("m", "k", "c"):
            raise argparse.ArgumentTypeError(
                f"NAME=VALUE items separated by commas, NAME one of m, k, c (or plant.m, plant.k, plant.c); got "
                f"{item!r}")
        if bare in values:
            raise argparse.ArgumentTypeError(f"{given[bare]} and {item.strip()} set {bare} twice; give it once")
        value = parse_relative(number, f"{name.strip()}={number}")
        if not 0.0 <= value < 1.0:
            raise argparse.ArgumentTypeError(
                f"{name.strip()}={number} must be a relative half-width in [0, 1): e.g. 5% or 0.05 for +-5 %")
        values[bare], given[bare] = value, item.strip()
    return values


def design_start_values(tokens: list[str] | None) -> dict[str, float]:
    """``--start-values``: the controller's model, ``controller.k 120`` or (the only instance here) ``k 120``."""
    tokens = list(tokens or [])
    for position in range(0, len(tokens) - 1, 2):
        name = tokens[position]
        if name.startswith("plant."):
            raise argparse.ArgumentTypeError(
                f"start value {name!r}: the design uses the controller's model of the plant, "
                f"controller.{name.removeprefix('plant.')}; the true plant's deviation is --uncertainty")
        tokens[position] = name.removeprefix("controller.")
    return parse_start_values(tokens, START_VALUES)


def _max_delay(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--max-delay {text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"--max-delay {text} must be a finite time >= 0 s")
    return value


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser(
        "design",
        help="offline design of the four bang-bang strategies (the paper's Table 1), optionally robust",
        description="Design the paper's 1- to 4-step bang-bang schedules and verify them on the exact "
        "contact trajectory.  With --uncertainty and/or --max-delay, also the fastest schedule of each strategy "
        "that keeps one impact for every plant within the bounds and every late switch up to the delay.",
    )
    parser.add_argument(
        "--start-values",
        nargs="+",
        action="extend",
        metavar="NAME VALUE",
        help="the controller's model as NAME VALUE pairs, names controller.NAME or NAME: "
        + ", ".join(f"{name} ({text}, default {DEFAULTS[name]:g})" for name, text in START_VALUES.items()),
    )
    parser.add_argument("--uncertainty", type=parse_uncertainty, action=Once, default={}, metavar="m=U,k=U,c=U",
                        help="relative half-widths of the true plant's m, k, c (or plant.m, ...) around the model, "
                             "as percentages or fractions (5%% or 0.05: +-5 %%)")
    parser.add_argument("--max-delay", type=_max_delay, action=Once, default=0.0, metavar="SECONDS",
                        help="each force change reaches the plant up to this late (default 0)")
    parser.add_argument("--frontier", type=Path, action=Once, metavar="FILE.png",
                        help="draw v_a of the robust designs against the uncertainty (0 to +-10 %%, at --max-delay) "
                        "and against the delay (0 to 10 ms, at --uncertainty)")
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    add_mkdir_option(parser)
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


def _robust_json(item) -> dict:
    worst = item.worst
    return {
        "v_approach": _value(item.v_approach),
        "t1": _value(item.t1),
        "t2": _value(item.t2),
        "t3": _value(item.t3),
        "feasible": item.feasible,
        "reason": item.reason,
        "margin": _value(item.margin),
        "worst_case": None if worst is None else {"m": 1 + worst.e_m, "k": 1 + worst.e_k, "c": 1 + worst.e_c,
                                                  "delays": list(worst.delays)},
    }


def paper_margin(paper: Design, uncertainty, m, k, c) -> float:
    """Worst-case minimum contact force of the paper's schedule over the bounds (negative: it lifts off)."""
    if not paper.feasible:
        return math.nan
    schedule = (paper.levels, paper.switch_times)
    return bangbang_robust.worst_case(schedule, paper.v_approach, (m, k, c), uncertainty)[0]


def _scenario_text(worst) -> str:
    if worst is None:
        return ""
    plant = " ".join(f"{name}{100 * e:+.3g}%" for name, e in (("m", worst.e_m), ("k", worst.e_k), ("c", worst.e_c)))
    return f"{plant}, late by ({', '.join(f'{1e3 * d:.3g}' for d in worst.delays)}) ms"


def _robust_table(designs, robust, margins, params, uncertainty) -> str:
    bounds = ", ".join(f"{name} +-{100 * getattr(uncertainty, name):g} %" for name in ("m", "k", "c"))
    lines = [
        "",
        f"Robust designs (extension, not in the paper): every plant with {bounds} around the model, every force "
        f"change up to {1e3 * uncertainty.max_delay:g} ms late",
        "(t from the detected contact; min Fc: the smallest contact force over all those plants and delays, "
        "which must stay >= 0 for one impact; its min Fc: the same for the paper's schedule)",
        "",
        f"{'steps':>5}  {'paper v_a':>9}  {'its min Fc':>10}  {'robust v_a':>10}  {'of paper':>8}  {'t1 [s]':>8}  "
        f"{'t2 [s]':>8}  {'t3 [s]':>8}  {'min Fc [N]':>10}  worst case",
    ]
    for paper, item, paper_min in zip(designs, robust, margins):
        ratio = item.v_approach / paper.v_approach if paper.feasible and item.feasible else math.nan
        cells = [_cell(paper.v_approach).rjust(9), _cell(paper_min).rjust(10), _cell(item.v_approach).rjust(10),
                 ("-" if math.isnan(ratio) else f"{100 * ratio:.1f} %").rjust(8),
                 _cell(item.t1).rjust(8), _cell(item.t2).rjust(8), _cell(item.t3).rjust(8),
                 _cell(item.margin if item.feasible else math.nan).rjust(10)]
        lines.append(f"{item.strategy:>5}  " + "  ".join(cells) + "  " + _scenario_text(item.worst))
        if not item.feasible:
            lines.append(f"       no robust schedule: {item.reason}")
    return "\n".join(lines)


def frontier(params, uncertainty, points: int = 11):
    """v_a of the robust design of each strategy along the uncertainty (m = k = c from 0 to 0.1, at the given
    delay) and along the delay (0 to 10 ms, at the given uncertainty): {"uncertainty": ..., "delay": ...}."""
    sweeps = {
        "uncertainty": [(0.1 * i / (points - 1),) * 3 + (uncertainty.max_delay,) for i in range(points)],
        "delay": [(uncertainty.m, uncertainty.k, uncertainty.c, 0.01 * i / (points - 1)) for i in range(points)],
    }
    out = {}
    for name, bounds in sweeps.items():
        rows = []
        for bound in bounds:
            velocities = []
            for strategy in (1, 2, 3, 4):
                item = robust_design(strategy, **params, uncertainty=Uncertainty(*bound))
                velocities.append(item.v_approach if item.feasible else math.nan)
            rows.append((bound, velocities))
        out[name] = rows
    return out


def _bounds_text(uncertainty) -> str:
    widths = {name: 100 * getattr(uncertainty, name) for name in ("m", "k", "c")}
    if len(set(widths.values())) == 1:
        return f"m, k, c +-{widths['m']:g} %"
    return ", ".join(f"{name} +-{width:g} %" for name, width in widths.items())


def draw_frontier(path: Path, params, uncertainty, designs) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = frontier(params, uncertainty)
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for axis, name, scale, label, fixed in (
        (left, "uncertainty", 100.0, "relative half-width of m, k and c [+- %]",
         f"late switches up to {1e3 * uncertainty.max_delay:g} ms"),
        (right, "delay", 1e3, "largest delay of a force change [ms]", _bounds_text(uncertainty)),
    ):
        rows = data[name]
        x = [scale * (bound[0] if name == "uncertainty" else bound[3]) for bound, _ in rows]
        for index, color in enumerate(colors):
            axis.plot(x, [velocities[index] for _, velocities in rows], "o-", color=color, markersize=3,
                      label=f"{index + 1} step{'s' if index else ''} (paper {designs[index].v_approach:.5g} m/s)")
            axis.axhline(designs[index].v_approach, color=color, linestyle=":", linewidth=0.8)
        axis.set_xlabel(label)
        axis.set_title(f"robust v_a, {fixed}", fontsize=10)
        axis.grid(True, alpha=0.3)
    target = (uncertainty.m, uncertainty.k, uncertainty.c) != (0.0, 0.0, 0.0) or uncertainty.max_delay
    if target:
        for axis, x in ((left, 100 * uncertainty.m), (right, 1e3 * uncertainty.max_delay)):
            axis.axvline(x, color="grey", linewidth=0.8, linestyle="--")
    left.set_ylabel("approach velocity v_a [m/s]")
    left.legend(fontsize=8, loc="center left")
    figure.suptitle("The price of robustness: fastest single-impact approach (dotted: the paper's design)",
                    fontsize=11)
    figure.tight_layout()
    save_figure(figure, path, dpi=110)
    plt.close(figure)
    return data


def run_design_cli(args, parser) -> int:
    try:
        params = {**DEFAULTS, **design_start_values(args.start_values)}
        designs = design_table(**params)
    except (argparse.ArgumentTypeError, ValueError) as error:
        parser.error(str(error))
    if args.frontier is not None:
        try:  # before anything is computed: a folder that does not exist needs --mkdir, as everywhere
            check_output_path(args.frontier, "--frontier", FIGURE_SUFFIXES, mkdir=args.mkdir)
        except OutputPathError as error:
            parser.error(str(error))
    uncertainty = Uncertainty(**args.uncertainty, max_delay=args.max_delay)
    robust_wanted = not uncertainty.is_zero or args.frontier is not None
    if not any(item.feasible for item in designs):
        reasons = list(dict.fromkeys(item.reason for item in designs))
        if len(reasons) == 1:
            print(f"python -m harness design: no strategy can be designed: {reasons[0]}", file=sys.stderr)
            return 1
    robust = [robust_design(item.strategy, **params, uncertainty=uncertainty) for item in designs] \
        if not uncertainty.is_zero else []
    model = (params["m"], params["k"], params["c"])
    margins = [paper_margin(item, uncertainty, *model) for item in designs] if robust else []
    extensions = [
        None if item.feasible else largest_contact_keeping_velocity(item.strategy, **params) for item in designs
    ]
    if args.json:
        rows = [_as_json_object(item, ext) for item, ext in zip(designs, extensions)]
        for row, item, paper_min in zip(rows, robust, margins):
            row["robust"] = _robust_json(item)
            row["robust"]["paper_margin"] = _value(paper_min)
        print(json.dumps(rows, indent=2))
    else:
        print(_table(designs, extensions, params))
        if robust:
            print(_robust_table(designs, robust, margins, params, uncertainty))
    if args.frontier is not None and robust_wanted:
        draw_frontier(args.frontier, params, uncertainty, designs)
        print(f"wrote {args.frontier}", file=sys.stderr if args.json else sys.stdout)
    if not any(item.feasible for item in designs) or (robust and not any(item.feasible for item in robust)):
        print("python -m harness design: no strategy could be designed "
              + ("for these bounds" if robust else "for these parameters"), file=sys.stderr)
        return 1
    return 0
