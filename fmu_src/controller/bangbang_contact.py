"""The controller's contact detection, as pure functions: the latch, and its event indicator for Model Exchange."""

from __future__ import annotations

BELOW_THRESHOLD_OFFSET = 1.0  # N: the indicator's step down at or below the threshold (see contact_indicator)


def detected_contact(t_contact: float | None, Fc: float, threshold: float, time: float) -> float | None:
    """The contact time: kept once set, else ``time`` where the measured force exceeds the threshold."""
    if t_contact is not None:
        return t_contact
    return time if Fc > threshold else None


def contact_indicator(t_contact: float | None, Fc: float, threshold: float) -> float:
    """An event indicator that turns positive exactly where ``detected_contact`` would latch, then stays 1.

    ``Fc - threshold`` above the threshold and ``Fc - threshold - 1 N`` at or below it: negative up to the
    instant Fc exceeds the threshold even where Fc sits exactly on it (before contact the plant's force is
    exactly 0 = the default threshold, and an integrator's root finder ignores an indicator that stays at 0,
    so it would miss a force rising continuously from 0)."""
    if t_contact is not None:
        return 1.0
    excess = Fc - threshold
    return excess if excess > 0.0 else excess - BELOW_THRESHOLD_OFFSET
