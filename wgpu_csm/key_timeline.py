"""KeyTimeline: which keys were held when, on the camera controller's clock (no GPU).

Each key press is an interval of the event clock (``time_stamp`` of rendercanvas events); the controller asks for
the held sets between its last update and now and moves the camera for each piece. So a tap between two frames
still counts for exactly the time it was held, a slow frame moves the camera further, and the first update after a
press is not lost. Events whose clock is not the controller's (a browser's) are mapped onto it by the smallest delay
seen so far, keeping their spacing; a hold lasts exactly as long as its two time stamps say.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

__all__ = ["KeyTimeline"]


class KeyTimeline:
    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self._keys: dict[str, list[list]] = {}  # key -> intervals [start, end or None, delay, stamp]
        self._t: float | None = None  # motion is integrated up to here (None: nothing held or pending)
        self._fresh = False  # the timeline began and nothing was integrated yet
        self._fixed_steps = False  # the last advance was by a fixed dt
        self._offset: float | None = None  # controller clock - event clock, the smallest seen

    def any_held(self, keys) -> bool:
        """Whether any of ``keys`` is held, or has a release not integrated yet."""
        return any(k in keys for k, ivs in self._keys.items() if ivs)

    def event_time(self, event: Mapping) -> float:
        """The event's time on the controller's clock (its receipt time when it has no time stamp)."""
        now = self._clock()
        ts = event.get("time_stamp")
        if ts is None:  # with fixed steps (update(dt)), or before any update, the controller's time is the present
            return self._t if (self._t is not None and (self._fixed_steps or self._fresh)) else now
        ts = float(ts)
        lag = now - ts
        if self._offset is None:
            self._offset = lag
        elif lag < self._offset:  # this one came quicker: move what is pending with it, keeping their spacing
            self._shift_pending(lag - self._offset)
            self._offset = lag
        return ts + self._offset

    def _shift_pending(self, delta: float) -> None:
        floor = -math.inf
        if self._t is not None:
            if self._fresh:  # nothing integrated since the timeline began: it may start earlier
                self._t += delta
            floor = self._t
        for ivs in self._keys.values():
            for iv in ivs:
                if iv[0] > floor:
                    new = max(iv[0] + delta, floor)
                    iv[2] += new - (iv[0] + delta)
                    iv[0] = new
                if iv[1] is not None and iv[1] > floor:
                    iv[1] = max(iv[1] + delta, floor)

    def press(self, key: str, t: float, stamp: float | None) -> None:
        ivs = self._keys.setdefault(key, [])
        if ivs and ivs[-1][1] is None:
            return  # auto-repeat of a held key
        start = t if self._t is None else max(t, self._t)
        if ivs:
            start = max(start, ivs[-1][1])  # after its previous (shifted) release
        if self._t is None:
            self._t = start
            self._fresh = True
        # [start, end, how much later than it happened, the press's own time stamp]
        ivs.append([start, None, start - t, stamp])

    def release(self, key: str, t: float, stamp: float | None) -> bool:
        ivs = self._keys.get(key)
        if not ivs or ivs[-1][1] is not None:
            return False
        iv = ivs[-1]
        if stamp is not None and iv[3] is not None and stamp >= iv[3]:
            end = iv[0] + (stamp - iv[3])  # exactly as long as it was held, on the event clock
        else:
            end = t + iv[2]
        # Never before what has been integrated already (a release delivered after a frame that moved past it).
        iv[1] = max(end, iv[0], self._t if self._t is not None else iv[0])
        return True

    def release_all(self, t: float) -> None:
        """Release every held key at time ``t`` (focus lost, window closed)."""
        for key, ivs in self._keys.items():
            if ivs and ivs[-1][1] is None:
                self.release(key, t, None)

    def advance(self, dt: float | None) -> tuple[float, float] | None:
        """The span to integrate now: from the last one's end to the clock's now (``dt=None``) or by ``dt``
        seconds of the timeline's own time; None when nothing is held or pending."""
        self._fixed_steps = dt is not None
        if self._t is None:
            return None
        end = self._clock() if dt is None else self._t + dt
        start, end = self._t, max(end, self._t)
        self._fresh = False
        self._t = end
        return start, end

    def segments(self, start: float, end: float):
        """(a, b, keys held throughout [a, b]) for the pieces of [start, end] between presses and releases."""
        if end <= start:
            return
        cuts = {start, end}
        for ivs in self._keys.values():
            for s, e, *_ in ivs:
                if start < s < end:
                    cuts.add(s)
                if e is not None and start < e < end:
                    cuts.add(e)
        times = sorted(cuts)
        for a, b in zip(times[:-1], times[1:], strict=True):
            held = {k for k, ivs in self._keys.items() if any(s <= a and (e is None or e >= b) for s, e, *_ in ivs)}
            yield a, b, held

    def forget_before(self, end: float) -> None:
        """Drop the holds that ended by ``end`` (integrated); with none left the next press starts a new timeline."""
        for key in list(self._keys):
            self._keys[key] = [iv for iv in self._keys[key] if iv[1] is None or iv[1] > end]
            if not self._keys[key]:
                del self._keys[key]
        if not self._keys:
            self._t = None
