"""A progress line for a long co-simulation: a tqdm bar on a terminal, shown only once the run turns out to be
long (``ProgressLine`` is the master's ``progress`` hook, called after every communication step)."""

from __future__ import annotations

import sys
import time

SHOW_AFTER = 1.0  # seconds of wall-clock time before the bar may appear
LONGER_THAN = 3.0  # ... and only if the whole run is expected to take longer than this
REFRESH = 0.2  # seconds between updates of the bar


class ProgressLine:
    """``progress(t)`` after each step of a run from ``start`` to ``stop``: nothing for a short run; once
    ``after`` seconds have passed and the run, at its pace so far, takes longer than ``longer_than`` seconds
    in all, a bar on ``stream`` (default stderr) with the simulated time, the elapsed and the remaining time."""

    def __init__(self, start: float, stop: float, stream=None, after: float = SHOW_AFTER,
                 longer_than: float = LONGER_THAN, clock=time.monotonic):
        self.start, self.span = start, stop - start
        self.stream = stream if stream is not None else sys.stderr
        self.after, self.longer_than, self.clock = after, longer_than, clock
        self.started = clock()
        self.shown_at = None  # when the bar was last drawn
        self.bar = None

    def __call__(self, t: float) -> None:
        now = self.clock()
        if self.shown_at is not None and now - self.shown_at < REFRESH:
            return
        done = (t - self.start) / self.span
        if self.bar is None:
            elapsed = now - self.started
            if elapsed < self.after or not 0 < done < 1 or elapsed / done < self.longer_than:
                return
            from tqdm import tqdm

            # smoothing 0: the pace is the average since the run started (which the bar's clock is set back to)
            self.bar = tqdm(total=self.span, initial=t - self.start, file=self.stream, unit="s", dynamic_ncols=True,
                            leave=False, smoothing=0,
                            bar_format="{l_bar}{bar}| t = {n:.4g} of {total:.4g} s [{elapsed}<{remaining}]")
            self.bar.initial = 0  # (drawn at once where the run is; the pace counts from its start)
            self.bar.start_t -= elapsed
        self.bar.n = t - self.start
        self.bar.refresh()
        self.shown_at = now

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
