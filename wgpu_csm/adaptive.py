"""When the viewers draw next and at what scale: adaptive resolution while the camera moves, one full-quality
frame once it is still, the next frame while keys move it (no GPU here)."""

from __future__ import annotations

import asyncio
import time

__all__ = ["AdaptiveDrawing", "SCALES", "SETTLE_S"]

SCALES = (1.0, 0.75, 0.5, 0.375)  # adaptive render scales, largest first (below 3/8 it stops paying)
SETTLE_S = 0.2  # full resolution once the camera has been still this long


class AdaptiveDrawing:
    """Mixed into Viewer, which holds ``controller``, ``frames``, ``target_fps``, ``frame_time_s`` and the
    ``_scale_index`` / ``_full_time`` / ``_reduced`` / ``_last_input`` / ``_settle_pending`` state, and provides
    ``request_draw``."""

    def _interacting(self) -> bool:
        c = self.controller
        return c.is_interacting or time.perf_counter() - self._last_input < SETTLE_S

    def record_frame_time(self, seconds: float) -> None:
        """The last frame's wall time, for the readout and the adaptive resolution. ``render_frame`` records it;
        a window that presents without a readback records it again once the GPU has finished the frame."""
        self.frame_time_s = float(seconds)
        if not self._reduced and self.frames > 1:  # the first frame's time is mostly shader compilation
            self._full_time = self.frame_time_s

    def _adapt_scale(self) -> float:
        """The render scale of a moving frame, aiming at ``target_fps``: first guessed from the last full-quality
        frame time (time ~ pixels), then stepped by each reduced frame's time."""
        target = 1.0 / self.target_fps
        if self._scale_index is None:
            full = self._full_time or 0.0
            self._scale_index = next((i for i, s in enumerate(SCALES) if full * s * s <= target), len(SCALES) - 1)
        elif self._reduced and self.frame_time_s is not None:
            if self.frame_time_s > 1.3 * target and self._scale_index < len(SCALES) - 1:
                self._scale_index += 1
            elif self.frame_time_s < 0.5 * target and self._scale_index > 0:
                self._scale_index -= 1
        return SCALES[self._scale_index]

    def after_draw(self) -> None:
        """Schedule what follows a frame: the next one while keys move the camera, the full-quality one once
        it is still."""
        if self.controller.is_moving or (self._reduced and self._interacting()):
            if self.controller.is_moving:
                self.request_draw()
            else:
                self._settle_later()
        elif self._reduced:
            self.request_draw()

    def _settle_later(self) -> None:
        if self._settle_pending:
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return  # no event loop (offscreen): the caller draws when it wants
        self._settle_pending = True

        def settle():
            self._settle_pending = False
            self.request_draw()

        loop.call_later(SETTLE_S, settle)
