"""CameraController (spec "Camera Controller", digest 1.6): rendercanvas events in, camera changes out. No GPU.

- W/S move along forward() (fly mode, pitch included), D/A along right(), Space/Ctrl along world +Y/-Y; the
  summed direction is normalised, so diagonals are not faster; ``speed`` m/s, times ``sprint`` with Shift.
- Right-button drag rotates: yaw += dx * sensitivity, pitch -= dy * sensitivity, pitch clamped to +/-89 deg.
- F frames ``focus_target`` (an AABB), keeping the orientation.
- UI capture: while ``ui_wants_mouse`` / ``ui_wants_keyboard`` is true (a bool or a callable returning one),
  that input is ignored, except that a drag which started in the scene keeps going.
- Frame-rate independent: ``update(dt)`` moves by speed * dt.

Events are rendercanvas dicts: ``{"event_type": "key_down", "key": "w", "modifiers": ()}``, ``pointer_down`` /
``pointer_move`` / ``pointer_up`` with ``x``, ``y``, ``button`` (2 = right) and ``buttons``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from .bounds import AABB
from .camera import Camera

__all__ = ["CameraController"]

PITCH_LIMIT = math.radians(89.0)
RIGHT_BUTTON = 2
_MOVE_KEYS = {"w", "a", "s", "d", "space", "control", "shift"}


def _flag(value) -> bool:
    return bool(value()) if callable(value) else bool(value)


class CameraController:
    """Free-fly controller for a ``Camera``.

    Args:
        camera: the camera to drive.
        speed: metres per second (> 0).
        sensitivity: radians per pixel of right-drag (> 0).
        sprint: speed factor while Shift is held (>= 1).
        capture_cursor: called with True when a rotation drag starts and False when it ends, so a window can
            hide and capture the cursor (rendercanvas: ``canvas.set_cursor("none")``).
    """

    def __init__(self, camera: Camera, speed: float = 5.0, sensitivity: float = 0.003, sprint: float = 3.0,
                 capture_cursor: Callable[[bool], None] | None = None) -> None:
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a wgpu_csm.Camera, got {type(camera).__name__}")
        self.camera = camera
        self.speed = speed
        self.sensitivity = sensitivity
        self.sprint = sprint
        self.capture_cursor = capture_cursor
        self.focus_target: AABB | None = None
        self.ui_wants_mouse: bool | Callable[[], bool] = False
        self.ui_wants_keyboard: bool | Callable[[], bool] = False
        self._held: set[str] = set()
        self._shift_modifier = False
        self._dragging = False
        self._down_time: float | None = None
        self._last: tuple[float, float] | None = None

    # -- settings
    @property
    def speed(self) -> float:
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        v = float(value)
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"speed must be a finite number > 0 (m/s), got {value!r}")
        self._speed = v

    @property
    def sensitivity(self) -> float:
        return self._sensitivity

    @sensitivity.setter
    def sensitivity(self, value: float) -> None:
        v = float(value)
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"sensitivity must be a finite number > 0 (rad/px), got {value!r}")
        self._sensitivity = v

    @property
    def sprint(self) -> float:
        return self._sprint

    @sprint.setter
    def sprint(self, value: float) -> None:
        v = float(value)
        if not (v >= 1 and math.isfinite(v)):
            raise ValueError(f"sprint must be a finite number >= 1, got {value!r}")
        self._sprint = v

    @property
    def rotating(self) -> bool:
        """True while a right-button drag rotates the camera."""
        return self._dragging

    # -- events
    def handle_event(self, event: dict) -> bool:
        """Feed one rendercanvas event; returns True if the controller used it. Unknown events are ignored."""
        if not isinstance(event, Mapping):  # rendercanvas backends hand over dicts or dict-like event objects
            return False
        kind = event.get("event_type")
        if kind in ("key_down", "key_up"):
            return self._key(event, kind == "key_down")
        if kind == "pointer_down":
            return self._pointer_down(event)
        if kind == "pointer_move":
            return self._pointer_move(event)
        if kind == "pointer_up":
            return self._pointer_up(event)
        if kind in ("blur", "close", "pointer_leave"):
            if kind != "pointer_leave":
                self.reset()
            return False
        return False

    def _key(self, event: dict, down: bool) -> bool:
        key = str(event.get("key", "")).lower()
        key = "space" if key == " " else key
        mods = {str(m).lower() for m in event.get("modifiers", ()) or ()}
        self._shift_modifier = "shift" in mods
        if not down:
            # Always honour releases (a key pressed before the UI took the keyboard must not stick).
            released = key in self._held
            self._held.discard(key)
            return released
        if _flag(self.ui_wants_keyboard):
            return False
        if key == "f":
            if self.focus_target is not None and not self.focus_target.is_empty:
                self.camera.focus_on(self.focus_target)
            return True
        if key in _MOVE_KEYS:
            self._held.add(key)
            return True
        return False

    def _pointer_down(self, event: dict) -> bool:
        if event.get("button") != RIGHT_BUTTON or _flag(self.ui_wants_mouse):
            return False
        self._dragging = True
        self._down_time = event.get("time_stamp")
        self._last = (float(event.get("x", 0.0)), float(event.get("y", 0.0)))
        if self.capture_cursor is not None:
            self.capture_cursor(True)
        return True

    def _pointer_move(self, event: dict) -> bool:
        if not self._dragging:
            return False
        buttons = event.get("buttons")
        if buttons is not None and RIGHT_BUTTON not in tuple(buttons):
            t = event.get("time_stamp")
            if t is not None and self._down_time is not None and t <= self._down_time:
                return False  # a move from before the press, delivered late (rendercanvas coalesces moves)
            self._end_drag()  # the release happened outside the canvas
            return False
        x, y = float(event.get("x", 0.0)), float(event.get("y", 0.0))
        lx, ly = self._last if self._last is not None else (x, y)
        self._last = (x, y)
        cam = self.camera
        cam.yaw = cam.yaw + (x - lx) * self._sensitivity
        cam.pitch = float(np.clip(cam.pitch - (y - ly) * self._sensitivity, -PITCH_LIMIT, PITCH_LIMIT))
        return True

    def _pointer_up(self, event: dict) -> bool:
        if not self._dragging or event.get("button") != RIGHT_BUTTON:
            return False
        self._end_drag()
        return True

    def _end_drag(self) -> None:
        self._dragging = False
        self._last = None
        if self.capture_cursor is not None:
            self.capture_cursor(False)

    def reset(self) -> None:
        """Release every held key and end any drag (focus lost, window closed)."""
        self._held.clear()
        self._shift_modifier = False
        if self._dragging:
            self._end_drag()

    # -- per frame
    def update(self, dt: float) -> bool:
        """Move the camera for ``dt`` seconds of held keys; returns True if it moved."""
        dt = float(dt)
        if not math.isfinite(dt) or dt < 0:
            raise ValueError(f"dt must be a finite number of seconds >= 0, got {dt!r}")
        if _flag(self.ui_wants_keyboard):
            return False  # typing into the UI does not fly the camera
        cam = self.camera
        move = np.zeros(3)
        held = self._held
        if "w" in held:
            move += cam.forward()
        if "s" in held:
            move -= cam.forward()
        if "d" in held:
            move += cam.right()
        if "a" in held:
            move -= cam.right()
        if "space" in held:
            move[1] += 1.0
        if "control" in held:
            move[1] -= 1.0
        length = float(np.linalg.norm(move))
        if length < 1e-12 or dt == 0:
            return False
        speed = self._speed * (self._sprint if ("shift" in held or self._shift_modifier) else 1.0)
        cam.position = cam.position + move / length * speed * dt
        return True
