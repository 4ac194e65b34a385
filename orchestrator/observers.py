"""Observers that watch the loop: a tqdm progress bar and real-time pacing."""

from __future__ import annotations

import shutil
import sys
import time as _time
from typing import TYPE_CHECKING, Any, TextIO

from .master import Observer, RunOutcome

if TYPE_CHECKING:
    from .master import Master


class ProgressBar(Observer):
    """tqdm bar over the communication steps, with the real-time factor as a postfix.

    Parameters
    ----------
    n_steps : int
        Planned steps.
    stream : TextIO
        Where the bar goes (stderr).
    min_interval : float
        Shortest wall time between two refreshes [s].
    """

    def __init__(self, n_steps: int, stream: TextIO | None = None,
                 min_interval: float = 0.2) -> None:
        self.n_steps = n_steps
        self.stream = stream or sys.stderr
        self.min_interval = min_interval
        self._bar: Any = None
        self._shown = 0
        self._t0 = 0.0
        self._wall0 = 0.0
        self._last = 0.0

    def on_start(self, master: Master) -> None:
        from tqdm import tqdm
        self._t0 = master.config.start_time
        # explicit size: on a pseudo-terminal without a window size tqdm detects -1 rows and
        # then prints nothing at all
        size = shutil.get_terminal_size((100, 20))
        self._bar = tqdm(total=self.n_steps, file=self.stream, unit="step", ncols=size.columns,
                         nrows=max(size.lines, 2), leave=True)
        self._wall0 = self._last = _time.perf_counter()

    def on_sample(self, k: int, time: float) -> None:
        now = _time.perf_counter()
        if now - self._last < self.min_interval and k != self.n_steps:
            return
        self._last = now
        wall = now - self._wall0
        rtf = (time - self._t0) / wall if wall > 0 else float("inf")
        self._bar.set_postfix_str(f"t={time:.3f} s, RTF={rtf:.2f}", refresh=False)
        self._bar.update(k - self._shown)
        self._shown = k

    def on_finish(self, outcome: RunOutcome) -> None:
        if self._bar is not None:
            self._bar.close()


class RealtimePacer(Observer):
    """Holds the loop back to wall-clock time and counts overruns.

    At each point t_k the pacer sleeps until ``wall0 + (t_k - t0) / speed`` (wall0: when the
    point t0 was sampled); a step that ends after that deadline is an overrun (its lateness is measured, the schedule is not
    shifted, so later steps may catch up).

    Parameters
    ----------
    speed : float
        Simulated seconds per wall-clock second (1.0 = real time).
    """

    def __init__(self, speed: float = 1.0) -> None:
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.speed = speed
        self.overruns = 0
        self.max_lateness = 0.0
        self._t0 = 0.0
        self._wall0 = 0.0

    def on_start(self, master: Master) -> None:
        self._t0 = master.config.start_time

    def on_sample(self, k: int, time: float) -> None:
        if k == 0:                      # the schedule starts at the first point
            self._wall0 = _time.perf_counter()
            return
        deadline = self._wall0 + (time - self._t0) / self.speed
        now = _time.perf_counter()
        if now < deadline:
            _time.sleep(deadline - now)
        else:
            self.overruns += 1
            self.max_lateness = max(self.max_lateness, now - deadline)

    def report(self) -> dict[str, float | int]:
        """JSON-ready counters for ``summary.json``."""
        return {"speed": self.speed, "overruns": self.overruns,
                "max_lateness_s": self.max_lateness}
