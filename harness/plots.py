"""Figures in the layout of the paper's Figs. 2-6: phase portrait on the left, time histories on the right.

The curves are smooth whatever the communication step: between two communication points the plant's input
``Q`` is held (zero-order hold), so the plant's trajectory there follows from its recorded state and ``Q``
alone.  ``dense_plant_trace`` evaluates it with the plant's own exact physics (``contact_plant_physics``,
the module the FMU ships) at a fine spacing and at both sides of every mode change the plant makes inside
a step.  This only draws what the co-simulation did; it does not run it again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

SAMPLES_PER_SECOND = 4000.0  # spacing of the dense trace
_LABEL_BOX = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}
_LIMIT_OFFSET = 1e-12  # [s] the two sides of a mode change inside a step are drawn this far from it

COSIM_COLOR, REFERENCE_COLOR = "tab:blue", "tab:orange"
STATE_COLOR, TIME_COLOR, CONTACT_COLOR, MARK_COLOR = "tab:red", "tab:green", "black", "tab:purple"

from harness.cosim.outputs import save_figure  # noqa: E402


@dataclass
class DenseTrace:
    """The plant between communication points: time, x2, dx2/dt and Fc; the plant's own contact onsets."""

    time: np.ndarray
    x2: np.ndarray
    x2_rate: np.ndarray
    Fc: np.ndarray
    contacts: list[float] = field(default_factory=list)  # exact onset instants [s]


def bumper_rate(x2, v, in_contact, k: float, c: float):
    """dx2/dt: -v in contact; the massless bumper's relaxation -(k/c) x2 apart (0 with c = 0)."""
    apart = -(k / c) * np.asarray(x2) if c > 0 else np.zeros_like(np.asarray(x2, dtype=float))
    return np.where(in_contact, -np.asarray(v), apart)


def dense_plant_trace(result, samples_per_second: float = SAMPLES_PER_SECOND) -> DenseTrace:
    """The plant's trajectory of ``result`` (an approach-and-touch SimulationResult) between its rows."""
    from harness.fmu_sources import model_module

    physics = model_module("contact_plant_physics")
    p = result.parameters
    params = physics.PlantParameters(m=p["plant.m"], k=p["plant.k"], c=p["plant.c"], delta=p["plant.delta"],
                                     force_tolerance=p.get("plant.force_tolerance", 1e-6))
    values = result.values
    samples: list[tuple[float, float, float, bool, float]] = []  # time, x2, v, in contact, Fc
    contacts = []

    def record(t, state):
        samples.append((t, state.x2, state.v, state.in_contact, physics.contact_force(state, params)))

    for i in range(len(values) - 1):
        row, t0, t1 = values[i], float(values["time"][i]), float(values["time"][i + 1])
        if not t1 > t0:
            continue  # the two limits of an event
        in_contact = bool(row["plant.in_contact"])
        start = physics.PlantState(x1=float(row["plant.x1"]), x2=float(row["plant.x2"]), v=float(row["plant.v"]),
                                   in_contact=in_contact, gap=None if in_contact else float(row["plant.gap"]))
        Q, span = float(row["controller.Q"]), t1 - t0
        _, changes = physics.advance(start, Q, span, params)
        count = max(1, math.ceil(span * samples_per_second))
        offsets = {span * j / count for j in range(1, count + 1)}
        for change in changes:
            offsets |= {max(change.time - _LIMIT_OFFSET, 0.0), min(change.time + _LIMIT_OFFSET, span)}
            if change.kind == "contact":
                contacts.append(t0 + change.time)
        record(t0, start)
        for offset in sorted(offsets - {0.0}):
            record(t0 + offset, physics.advance(start, Q, offset, params)[0])
    time, x2, v, touching, Fc = (np.array(column) for column in zip(*samples)) if samples else [np.zeros(0)] * 5
    return DenseTrace(time, x2, bumper_rate(x2, v, touching.astype(bool), params.k, params.c), Fc, contacts)


def plot_approach_and_touch(
    result,
    path: Path | str,
    title: str = "",
    reference: np.ndarray | None = None,
    *,
    fixed_step: bool = False,
    time_from_contact: bool = False,
    marks: dict[str, float] | None = None,
    graze: float | None = None,
) -> Path:
    """``result``: a master SimulationResult of the approach-and-touch system; ``reference``: an optional
    trace with columns time, x2, Fc, Q (and x2_rate for the phase portrait) drawn dashed on top, on the
    co-simulation's time axis.  ``fixed_step``: the master did not locate events, so the crossings it
    recorded are what it saw at communication points.  ``time_from_contact``: the time axis starts at the
    plant's first contact, as in the paper's Figs. 3-6.  ``marks``: labelled instants (on the plotted time
    axis), e.g. the graze; ``graze``: an instant whose neighbourhood the F_c panel shows magnified."""
    values = result.values
    k = result.parameters.get("plant.k", 100.0)
    Fd = result.parameters.get("controller.Fd", 5.0)
    dense = dense_plant_trace(result)
    contact = dense.contacts[0] if dense.contacts else None
    shift = contact if time_from_contact and contact is not None else 0.0

    figure = plt.figure(figsize=(13, 7.2), layout="constrained")
    grid = figure.add_gridspec(3, 2, width_ratios=[1, 1.45])
    phase = figure.add_subplot(grid[:, 0])
    phase.plot(dense.x2, dense.x2_rate, color=COSIM_COLOR, lw=1.3, label="co-simulation")
    if reference is not None and "x2_rate" in (reference.dtype.names or ()):
        phase.plot(reference["x2"], reference["x2_rate"], "--", color=REFERENCE_COLOR, lw=1.1,
                   label="reference (closed form)")
    phase.plot([-Fd / k], [0.0], "k*", ms=11, label=r"desired rest $x_{2,d} = -F_d/k$", zorder=5)
    phase.set_xlabel(r"$x_2$ [m]")
    phase.set_ylabel(r"$\dot x_2$ [m/s]")
    phase.set_title("phase space")
    phase.grid(alpha=0.3)
    phase.legend(loc="lower left", fontsize=9)

    dense_time = dense.time - shift
    panels = [(dense.x2, r"$x_2$ [m]", "x2"), (dense.Fc, r"$F_c$ [N]", "Fc")]
    axes = []
    for curve, label, ref_column in panels:
        axis = figure.add_subplot(grid[len(axes), 1], sharex=axes[0] if axes else None)
        axis.plot(dense_time, curve, color=COSIM_COLOR, lw=1.3)
        if reference is not None:
            axis.plot(reference["time"] - shift, reference[ref_column], "--", color=REFERENCE_COLOR, lw=1.1)
        axis.set_ylabel(label)
        axes.append(axis)
    q_axis = figure.add_subplot(grid[2, 1], sharex=axes[0])
    q_axis.plot(values["time"] - shift, values["controller.Q"], color=COSIM_COLOR, lw=1.3, drawstyle="steps-post")
    if reference is not None:
        q_axis.plot(reference["time"] - shift, reference["Q"], "--", color=REFERENCE_COLOR, lw=1.1,
                    drawstyle="steps-post")
    q_axis.set_ylabel(r"$Q$ [N]")
    low, high = min(0.0, float(np.min(values["controller.Q"]))), max(0.0, float(np.max(values["controller.Q"])))
    pad = 0.08 * (high - low or 1.0)
    q_axis.set_ylim(low - pad, high + pad)
    axes.append(q_axis)
    axes[0].axhline(-Fd / k, color="k", lw=0.8, ls=":")
    axes[1].axhline(Fd, color="k", lw=0.8, ls=":")

    state_label = "crossing seen at a communication point" if fixed_step else "state event (located)"
    time_events = [e.time for e in result.statistics.events if e.kind == "time"]
    state_events = [e.time for e in result.statistics.events if e.kind != "time"]
    for axis in axes:
        axis.grid(alpha=0.3)
        for t in state_events:
            axis.axvline(t - shift, color=STATE_COLOR, lw=0.7, alpha=0.7)
        for t in time_events:
            axis.axvline(t - shift, color=TIME_COLOR, lw=0.7, alpha=0.8)
        for t in dense.contacts:
            axis.axvline(t - shift, color=CONTACT_COLOR, lw=1.0, ls="--")
        for t in (marks or {}).values():
            axis.axvline(t, color=MARK_COLOR, lw=1.0, ls="-.")
    top = axes[0].get_ylim()[1]
    for n, t in enumerate(dense.contacts, start=1):
        axes[0].annotate("contact" if n == 1 else f"impact {n}", (t - shift, top), xytext=(3, -3),
                         textcoords="offset points", va="top", fontsize=9, bbox=_LABEL_BOX)
    for label, t in (marks or {}).items():
        axes[0].annotate(label, (t, top), xytext=(3, -3), textcoords="offset points", va="top", fontsize=9,
                         color=MARK_COLOR, bbox=_LABEL_BOX)
    if time_from_contact:
        q_top = q_axis.get_ylim()[1]
        for n, t in enumerate(time_events, start=1):
            q_axis.annotate(f"$t_{n}$", (t - shift, q_top), xytext=(3, -3), textcoords="offset points",
                            va="top", fontsize=10, color=TIME_COLOR, bbox=_LABEL_BOX)
    if graze is not None:
        smallest = float(np.min(values["plant.Fc_min"])) if "plant.Fc_min" in (values.dtype.names or ()) else None
        _graze_inset(axes[1], dense_time, dense.Fc, reference, shift, graze, smallest)

    handles = [Line2D([], [], color=COSIM_COLOR, lw=1.3, label="co-simulation")]
    if reference is not None:
        handles.append(Line2D([], [], color=REFERENCE_COLOR, ls="--", lw=1.1, label="reference (closed form)"))
    handles += [Line2D([], [], color="k", ls=":", lw=0.8, label=r"$x_{2,d} = -F_d/k$ (top), $F_d$ (middle)")]
    if contact is not None:
        handles.append(Line2D([], [], color=CONTACT_COLOR, ls="--", lw=1.0, label="contact onset (plant)"))
    if state_events:
        handles.append(Line2D([], [], color=STATE_COLOR, lw=0.7, label=state_label))
    if time_events:
        handles.append(Line2D([], [], color=TIME_COLOR, lw=0.7, label="time event (switch of Q)"))
    if marks:
        handles.append(Line2D([], [], color=MARK_COLOR, ls="-.", lw=1.0, label=", ".join(marks)))
    figure.legend(handles=handles, loc="outside lower right", fontsize=9, ncols=math.ceil(len(handles) / 2))
    for axis in axes[:-1]:
        axis.tick_params(labelbottom=False)
    q_axis.set_xlabel(r"$t$ [s], from contact" if shift else r"$t$ [s]")
    figure.suptitle(title or "approach and touch")
    try:
        return save_figure(figure, Path(path), dpi=110)
    finally:
        plt.close(figure)


def _graze_inset(axis, time, Fc, reference, shift: float, graze: float, smallest: float | None,
                 half_width: float = 0.05) -> None:
    """F_c magnified around the graze: it touches zero and rises again; ``smallest``: the plant's exact
    minimum contact force (its output Fc_min), if it has one."""
    inset = axis.inset_axes([0.56, 0.38, 0.42, 0.58])
    window = (time > graze - half_width) & (time < graze + half_width)
    inset.plot(time[window], Fc[window], color=COSIM_COLOR, lw=1.3)
    if reference is not None:
        ref_time = reference["time"] - shift
        near = (ref_time > graze - half_width) & (ref_time < graze + half_width)
        inset.plot(ref_time[near], reference["Fc"][near], "--", color=REFERENCE_COLOR, lw=1.1)
    inset.axhline(0.0, color="k", lw=0.7)
    inset.axvline(graze, color=MARK_COLOR, lw=1.0, ls="-.")
    top = float(np.max(Fc[window])) if window.any() else 1.0
    inset.set_ylim(-0.1 * top, top)
    inset.set_xlim(graze - half_width, graze + half_width)
    if smallest is not None:
        inset.set_title(f"graze: smallest $F_c$ = {smallest:.2g} N (plant)", fontsize=8)
    inset.tick_params(labelsize=7)
    inset.grid(alpha=0.3)
