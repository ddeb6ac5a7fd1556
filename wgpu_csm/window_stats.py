"""When the desktop window gathers shadow statistics (``Frame.shadow_stats``), and the table it shows.

The window presents its frames without a readback, and the statistics need one (the depth-fit pass copies them
out with the frame's targets). So with ``Viewer.shadow_statistics`` on, the window reads back one scene render
in each ``STATS_INTERVAL_S`` of the event clock (``time.perf_counter``, the clock of the canvas's events), and
once more after the last render if that one was not read back, so the table always ends on the view shown. The
table is ``Viewer.cascade_statistics()`` of the last read-back frame: ranges, densities, pixels served and map use
all from the same frame. No GPU and no UI toolkit here.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable

__all__ = ["ShadowStatsSampler", "STATS_INTERVAL_S"]

STATS_INTERVAL_S = 0.5


class ShadowStatsSampler:
    """The window's statistics state: ``enabled`` (follows the checkbox through ``sync``), ``table`` (the last
    gathered ``Viewer.cascade_statistics()``, None before one), ``gathered`` (read-back renders so far) and
    ``stale`` (the last scene render was not read back)."""

    def __init__(self, interval_s: float = STATS_INTERVAL_S, clock: Callable[[], float] = time.perf_counter) -> None:
        self.interval_s = float(interval_s)
        self.clock = clock
        self.enabled = False
        self.stale = False
        self.table: list[dict] | None = None
        self.gathered = 0
        self._last = -math.inf
        self._timer = False

    def sync(self, enabled: bool) -> None:
        """Follow the checkbox: switched on, the next render is read back; switched off, the table goes."""
        enabled = bool(enabled)
        if enabled != self.enabled:
            self.enabled = enabled
            self.stale = enabled
            self.table = None

    def due(self) -> bool:
        """Whether the next scene render should be read back (on, and the interval has passed)."""
        return self.enabled and self.clock() - self._last >= self.interval_s

    def rendered(self, viewer, gathered: bool) -> None:
        """After a scene render, read back (``gathered``) or not: keep its statistics, or mark the table stale."""
        if not self.enabled:
            return
        if gathered:
            self.table = viewer.cascade_statistics()
            self._last = self.clock()
            self.gathered += 1
        self.stale = not gathered

    def wait_s(self) -> float | None:
        """Seconds until a read-back render is due while the table is stale; None when none is needed."""
        if not (self.enabled and self.stale):
            return None
        return max(0.0, self._last + self.interval_s - self.clock())

    def schedule(self, request_draw: Callable[[], None]) -> None:
        """Ask for the frame that refreshes a stale table: now if it is due, else once the interval has passed
        (one timer at a time, on the running event loop; without one the caller draws when it wants)."""
        wait = self.wait_s()
        if wait is None or self._timer:
            return
        if wait <= 0.0:
            request_draw()
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return
        self._timer = True

        def fire():
            self._timer = False
            request_draw()

        loop.call_later(wait, fire)
