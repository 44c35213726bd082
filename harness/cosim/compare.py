"""Compare a simulation result with a reference trace: tubes around the signals, and event times.

In the spirit of ``fmpy.util.validate_signal`` and the FMI cross-check rules, but with absolute
tolerances and exact handling of events: both traces are structured arrays with the time first and a
repeated time row at every event (left limit, then right limit).  The result is interpolated piecewise
linearly onto the reference's times, each side of an event separately (never across a repeated time
row), reference samples within ``event_margin`` of an event are left out, and the largest deviation of
every signal is reported with the time where it occurs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SignalDeviation:
    name: str  # the reference's column
    max_deviation: float
    at_time: float
    tolerance: float
    passed: bool


@dataclass(frozen=True)
class Comparison:
    signals: list[SignalDeviation]
    passed: bool
    compared: int  # reference samples compared
    skipped: int  # reference samples left out near events

    def __getitem__(self, name: str) -> SignalDeviation:
        for entry in self.signals:
            if entry.name == name:
                return entry
        raise KeyError(name)

    def __str__(self) -> str:
        header = f"{'signal':<12} {'max deviation':>14} {'at time [s]':>16} {'tolerance':>10}  result"
        lines = [header, "-" * len(header)]
        for entry in self.signals:
            lines.append(
                f"{entry.name:<12} {entry.max_deviation:>14.3e} {entry.at_time:>16.9f} {entry.tolerance:>10.1e}  "
                + ("ok" if entry.passed else "FAIL")
            )
        lines.append(
            f"{'passed' if self.passed else 'FAILED'}: {self.compared} reference samples compared, "
            f"{self.skipped} left out near events"
        )
        return "\n".join(lines)


def _segments(times: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of strictly increasing runs, split at every repeated time."""
    cuts = np.flatnonzero(times[1:] == times[:-1]) + 1
    starts = np.concatenate(([0], cuts))
    stops = np.concatenate((cuts, [times.size]))
    return list(zip(starts.tolist(), stops.tolist()))


def _sides(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row: is it a left limit (the next row has the same time) / a right limit (the previous)?"""
    same = times[1:] == times[:-1]
    left = np.concatenate((same, [False]))
    right = np.concatenate(([False], same))
    return left, right


def compare_traces(
    result: np.ndarray,
    reference: np.ndarray,
    signals: dict[str, str],
    tolerances: dict[str, float],
    event_times: list[float],
    event_margin: float = 1e-9,
) -> Comparison:
    """Tube comparison of ``result`` against ``reference``.

    ``signals`` maps a reference column to a result column (e.g. ``{"x2": "plant.x2"}``), ``tolerances``
    gives the absolute tolerance of every reference column compared.  The first column of each array is
    its time.  A reference row that is a left limit (followed by a row of the same time) is compared with
    the result's segment that ends there, a right limit with the one that starts there; a single row
    at a time where the result has an event is compared with both sides (the larger deviation counts).
    Reference times outside the result's range (by more than ``event_margin``) count as an infinite
    deviation, and so does a NaN.
    """
    t_ref = np.asarray(reference[reference.dtype.names[0]], dtype=float)
    t_res = np.asarray(result[result.dtype.names[0]], dtype=float)
    for label, times in (("reference", t_ref), ("result", t_res)):
        if times.size == 0 or np.any(np.diff(times) < 0.0):
            raise ValueError(f"the {label} times must be non-empty and non-decreasing")
    for ref_name, res_name in signals.items():
        if ref_name not in reference.dtype.names:
            raise ValueError(f"reference has no column {ref_name!r}")
        if res_name not in result.dtype.names:
            raise ValueError(f"result has no column {res_name!r} (for {ref_name!r})")
        if ref_name not in tolerances:
            raise ValueError(f"no tolerance for {ref_name!r}")

    events = np.asarray(sorted(event_times), dtype=float)
    keep = np.ones(t_ref.size, dtype=bool)
    if events.size:
        position = np.searchsorted(events, t_ref)
        below = np.abs(t_ref - events[np.clip(position - 1, 0, events.size - 1)])
        above = np.abs(events[np.clip(position, 0, events.size - 1)] - t_ref)
        keep = np.minimum(below, above) > event_margin
    if not keep.any():
        raise ValueError("no reference sample is left to compare")
    is_left, is_right = _sides(t_ref)

    segments = _segments(t_res)
    entries = []
    for ref_name, res_name in signals.items():
        y_res = np.asarray(result[res_name], dtype=float)
        first = np.full(t_ref.size, np.nan)  # value of the earliest result segment containing t
        last = np.full(t_ref.size, np.nan)  # value of the latest one
        covered = np.zeros(t_ref.size, dtype=bool)
        for number, (start, stop) in enumerate(segments):
            lo_t, hi_t = t_res[start], t_res[stop - 1]
            if number == 0:
                lo_t -= event_margin
            if number == len(segments) - 1:
                hi_t += event_margin
            lo, hi = np.searchsorted(t_ref, lo_t, "left"), np.searchsorted(t_ref, hi_t, "right")
            if lo >= hi:
                continue
            values = np.interp(t_ref[lo:hi], t_res[start:stop], y_res[start:stop])
            fresh = ~covered[lo:hi]
            first[lo:hi][fresh] = values[fresh]
            last[lo:hi] = values
            covered[lo:hi] = True
        y_ref = np.asarray(reference[ref_name], dtype=float)
        dev_first, dev_last = np.abs(first - y_ref), np.abs(last - y_ref)
        deviation = np.where(is_left, dev_first, np.where(is_right, dev_last, np.fmax(dev_first, dev_last)))
        deviation[np.isnan(deviation) | ~covered] = math.inf
        deviation = np.where(keep, deviation, -1.0)
        worst = int(np.argmax(deviation))
        tolerance = float(tolerances[ref_name])
        value = float(deviation[worst])
        entries.append(SignalDeviation(ref_name, value, float(t_ref[worst]), tolerance, value <= tolerance))
    return Comparison(
        entries, all(entry.passed for entry in entries), int(keep.sum()), int(t_ref.size - keep.sum())
    )


def _instants(times, tolerance) -> list[float]:
    """Sorted times with coincident ones (closer than ``tolerance``) counted once."""
    merged: list[float] = []
    for t in sorted(float(t) for t in times):
        if not merged or t - merged[-1] > tolerance:
            merged.append(t)
    return merged


def compare_event_times(located: list[float], reference: list[float], tolerance: float) -> list[str]:
    """Problems with the located event times (missing, extra, off by more than ``tolerance``); [] if none.

    Times within ``tolerance`` of each other in one list count as one instant (a time event and a state
    event at the same instant are one event).  A located and a reference instant are paired when each
    is the other's nearest; a pair further apart than ``tolerance`` is reported as an error, an
    unpaired reference instant as missing, an unpaired located instant as extra.
    """
    found, expected = _instants(located, tolerance), _instants(reference, tolerance)
    problems: list[tuple[float, str]] = []
    if not found or not expected:
        problems += [(t, f"missing event at t = {t:.12g} s") for t in expected]
        problems += [(t, f"extra event at t = {t:.12g} s") for t in found]
        return [text for _, text in sorted(problems)]
    found_arr, expected_arr = np.asarray(found), np.asarray(expected)

    def nearest(values: np.ndarray, t: float) -> int:
        return int(np.argmin(np.abs(values - t)))

    paired_found = set()
    for i, t in enumerate(expected):
        j = nearest(found_arr, t)
        if nearest(expected_arr, found[j]) != i:
            problems.append((t, f"missing event at t = {t:.12g} s"))
            continue
        paired_found.add(j)
        error = found[j] - t
        if abs(error) > tolerance:
            problems.append(
                (t, f"event at t = {t:.12g} s located at {found[j]:.12g} s: error {error:+.3e} s "
                    f"beyond tolerance {tolerance:.1e} s")
            )
    problems += [(t, f"extra event at t = {t:.12g} s") for j, t in enumerate(found) if j not in paired_found]
    return [text for _, text in sorted(problems)]
