"""CameraController (spec "Camera Controller"): rendercanvas events in, camera changes out. No GPU.

Fly mode (the spec's) and model-viewer orbit controls at once, on different buttons, so they never conflict:

- W/S move along forward() (pitch included), D/A along right(), Space/E up and Ctrl/Q down along world Y; the
  summed direction is normalised, so diagonals are not faster; ``speed`` m/s, times ``sprint`` with Shift.
- Right-button drag looks around: yaw += dx * sensitivity, pitch -= dy * sensitivity, pitch clamped to +/-89 deg.
- Left-button drag orbits around the pivot (yaw and pitch as above, the camera swinging round the pivot);
  middle drag or Shift + left drag pans (the point at the pivot's depth stays under the cursor); the wheel zooms
  toward the cursor (the point under the cursor at the pivot's depth stays put).
- F frames ``focus_target`` (an AABB): the orientation is kept and the box is fitted into ``free_region`` (the
  part of the view no panel covers; default the whole view), its centre at that region's centre.
- UI capture: while ``ui_wants_mouse`` / ``ui_wants_keyboard`` is true (a bool or a callable returning one),
  that input is ignored, except that a drag which started in the scene keeps going.

Movement follows wall time, however few frames there are. Each key press is an interval of the event clock
(``time_stamp`` of rendercanvas events), and ``update()`` integrates the keys held over the time since the last
update: a tap between two frames still moves the camera by the time it was held, a slow frame moves it further,
and the first update after a press is not a lost frame. ``update(dt)`` instead advances the controller's own
time by ``dt`` (fixed-step loops, tests); events without a time stamp then happen at that time. Events whose
clock is not ``time.perf_counter`` (a browser's) are mapped onto it by the smallest delay seen so far, keeping
their spacing; a hold lasts exactly as long as its two time stamps say.

The pivot (the orbit centre) is a point held in the camera's own frame (right, up, forward), so any camera
motion, the controller's or the caller's, carries it along; orbiting and zooming move it as they should.

Events are rendercanvas dicts: ``{"event_type": "key_down", "key": "w", "modifiers": (), "time_stamp": t}``,
``pointer_down`` / ``pointer_move`` / ``pointer_up`` with ``x``, ``y``, ``button`` (1 left, 2 right, 3 middle) and
``buttons``, ``wheel`` with ``dx``, ``dy``, ``x``, ``y``, and ``resize`` with ``width``, ``height``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping

import numpy as np

from ._validate import real
from .bounds import AABB
from .camera import Camera
from .framing import camera_basis, fit_box
from .key_timeline import KeyTimeline

__all__ = ["CameraController", "CameraMotions", "PITCH_LIMIT"]

PITCH_LIMIT = math.radians(89.0)
LEFT_BUTTON, RIGHT_BUTTON, MIDDLE_BUTTON = 1, 2, 3
# Movement keys and the direction each adds: camera-relative ("forward", "right") or world up (+1 / -1).
_MOVES = {"w": ("forward", 1.0), "s": ("forward", -1.0), "d": ("right", 1.0), "a": ("right", -1.0),
          "space": ("up", 1.0), "e": ("up", 1.0), "control": ("up", -1.0), "q": ("up", -1.0)}
_KEYS = set(_MOVES) | {"shift"}


def _flag(value) -> bool:
    return bool(value()) if callable(value) else bool(value)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: ``v`` turned by ``angle`` radians about the unit ``axis`` (right-hand rule)."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * float(axis @ v) * (1.0 - c)


class CameraMotions:
    """The camera operations the controller maps input onto, callable directly: turn in place, orbit round a
    pivot, pan, zoom toward a point, frame a box. The pivot is held in the camera's own frame (right, up,
    forward), so any camera motion carries it along."""

    def __init__(self, camera: Camera) -> None:
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a wgpu_csm.Camera, got {type(camera).__name__}")
        self.camera = camera
        self.focus_target: AABB | None = None
        self.free_region: tuple | Callable[[], tuple | None] | None = None
        self.viewport: tuple[float, float] | None = None
        self.on_frame: Callable[[], None] | None = None  # called after F framed the target
        self._pivot_local = np.array([0.0, 0.0, 5.0])  # right, up, forward coordinates of the pivot

    @property
    def pivot(self) -> np.ndarray:
        """The orbit centre in world space."""
        return self.camera.position + self._pivot_local @ camera_basis(self.camera)

    def set_pivot(self, point) -> None:
        """Orbit around ``point`` from now on (it must lie in front of the camera)."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        local = camera_basis(self.camera) @ (p - self.camera.position)
        if not (np.all(np.isfinite(local)) and local[2] > 1e-9):
            raise ValueError(f"the pivot must be a finite point in front of the camera, got {point!r}")
        self._pivot_local = local

    # -- camera motions (also callable directly)
    def _turn(self, d_yaw: float, d_pitch: float) -> float:
        """Turn the camera in place; returns the pitch change actually applied (after the clamp)."""
        cam = self.camera
        pitch = float(np.clip(cam.pitch + d_pitch, -PITCH_LIMIT, PITCH_LIMIT))
        applied = pitch - cam.pitch
        cam.yaw = math.remainder(cam.yaw + d_yaw, 2.0 * math.pi)  # kept in [-pi, pi]: no precision lost to turns
        cam.pitch = pitch
        return applied

    def orbit(self, d_yaw: float, d_pitch: float) -> None:
        """Swing the camera round the pivot: yaw and pitch change by these angles (pitch clamped to +/-89 deg)
        and the camera moves so the pivot stays where it is on screen and at the same distance."""
        d_yaw, d_pitch = real(d_yaw, "d_yaw", unit="radians"), real(d_pitch, "d_pitch", unit="radians")
        cam = self.camera
        pivot = self.pivot
        offset = cam.position - pivot
        offset = _rotate(offset, np.array([0.0, 1.0, 0.0]), -d_yaw)  # yaw turns forward from -Z toward +X
        cam.yaw = math.remainder(cam.yaw + d_yaw, 2.0 * math.pi)
        pitch = float(np.clip(cam.pitch + d_pitch, -PITCH_LIMIT, PITCH_LIMIT))
        offset = _rotate(offset, cam.right(), pitch - cam.pitch)
        cam.pitch = pitch
        cam.position = pivot + offset

    def _units_per_pixel(self) -> float:
        """World units per logical pixel at the pivot's depth."""
        h = self.viewport[1] if self.viewport else 1000.0  # a nominal view until a resize event says
        return 2.0 * float(self._pivot_local[2]) * math.tan(self.camera.fov / 2.0) / h

    def pan(self, dx: float, dy: float) -> None:
        """Slide the camera (and the pivot) so the scene at the pivot's depth follows a drag of (dx, dy) px."""
        cam = self.camera
        s = self._units_per_pixel()
        cam.position = cam.position - cam.right() * (dx * s) + cam.up() * (dy * s)

    def zoom(self, factor: float, at: tuple[float, float] | None = None) -> None:
        """Scale the distance to the point under ``at`` (logical px; default the pivot) at the pivot's depth by
        ``factor`` (< 1 moves closer). That point stays under the cursor; the pivot moves toward it."""
        factor = float(factor)
        if not (factor > 0 and math.isfinite(factor)):
            raise ValueError(f"factor must be a finite number > 0, got {factor!r}")
        cam = self.camera
        depth = float(self._pivot_local[2])
        min_depth = 2.0 * cam.near
        if depth * factor < min_depth:
            factor = min(1.0, min_depth / depth)
        if factor == 1.0:
            return
        basis = camera_basis(cam)
        if at is None or not self.viewport:
            local = self._pivot_local.copy()
        else:
            w, h = self.viewport
            tan_v = math.tan(cam.fov / 2.0)
            nx, ny = 2.0 * at[0] / w - 1.0, 1.0 - 2.0 * at[1] / h
            local = np.array([nx * tan_v * cam.aspect * depth, ny * tan_v * depth, depth])
        target = cam.position + local @ basis
        cam.position = target + (cam.position - target) * factor
        self._pivot_local = self._pivot_local * factor  # scaled about the target, like the camera's offset

    def frame(self) -> bool:
        """Fit ``focus_target`` into ``free_region`` keeping the orientation (the F key); the box centre becomes
        the pivot. Returns False when there is nothing to frame."""
        box = self.focus_target
        if box is None or box.is_empty:
            return False
        region = self.free_region() if callable(self.free_region) else self.free_region
        cam = self.camera
        cam.position = fit_box(cam, box, self.viewport, region)
        needed = float(np.linalg.norm(box.center - cam.position) + np.linalg.norm(box.size))
        if needed > cam.far:
            cam.set_projection(far=needed * 1.5)
        self._pivot_local = camera_basis(cam) @ (box.center - cam.position)
        if self.on_frame is not None:
            self.on_frame()
        return True


def _coordinate(event: Mapping, name: str, default: float | None = None) -> float | None:
    """An event's number ``name`` as a finite float; ``default`` when absent; None when it is not a finite number
    (such an event is dropped: it moved no pointer)."""
    value = event.get(name, default)
    if value is None:
        return default
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return v if math.isfinite(v) else None


class CameraController(CameraMotions):
    """Fly and orbit controller for a ``Camera``: rendercanvas events mapped onto ``CameraMotions``.

    Args:
        camera: the camera to drive.
        speed: metres per second (> 0).
        sensitivity: radians per pixel of look and orbit drags (> 0).
        sprint: speed factor while Shift is held (>= 1).
        capture_cursor: called with True when a look drag starts and False when it ends, so a window can
            hide and capture the cursor (rendercanvas: ``canvas.set_cursor("none")``).
        zoom_rate: the wheel's zoom per pixel of scroll: the distance to the cursor's point is multiplied by
            ``2 ** (dy * zoom_rate)`` (> 0; the default halves it over 500 px, about five notches).
        clock: the controller's time source in seconds (default ``time.perf_counter``, rendercanvas's).
    """

    def __init__(self, camera: Camera, speed: float = 5.0, sensitivity: float = 0.003, sprint: float = 3.0,
                 capture_cursor: Callable[[bool], None] | None = None, *, zoom_rate: float = 1.0 / 500.0,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        super().__init__(camera)
        self.speed = speed
        self.sensitivity = sensitivity
        self.sprint = sprint
        self.zoom_rate = zoom_rate
        self.capture_cursor = capture_cursor
        self.ui_wants_mouse: bool | Callable[[], bool] = False
        self.ui_wants_keyboard: bool | Callable[[], bool] = False
        self._clock = clock
        self._keys = KeyTimeline(clock)  # the key holds as intervals of the controller's clock
        self._shift_modifier = False
        self._drag: str | None = None  # "look", "orbit" or "pan"
        self._drag_button: int | None = None
        self._down_time: float | None = None
        self._last: tuple[float, float] | None = None

    # -- settings
    @staticmethod
    def _positive(value, name: str, minimum: float = 0.0, strict: bool = True) -> float:
        v = float(value)
        ok = (v > minimum if strict else v >= minimum) and math.isfinite(v)
        if not ok:
            raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {minimum:g}, got {value!r}")
        return v

    @property
    def speed(self) -> float:
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        self._speed = self._positive(value, "speed (m/s)")

    @property
    def sensitivity(self) -> float:
        return self._sensitivity

    @sensitivity.setter
    def sensitivity(self, value: float) -> None:
        self._sensitivity = self._positive(value, "sensitivity (rad/px)")

    @property
    def sprint(self) -> float:
        return self._sprint

    @sprint.setter
    def sprint(self, value: float) -> None:
        self._sprint = self._positive(value, "sprint", 1.0, strict=False)

    @property
    def zoom_rate(self) -> float:
        return self._zoom_rate

    @zoom_rate.setter
    def zoom_rate(self, value: float) -> None:
        self._zoom_rate = self._positive(value, "zoom_rate (per px)")

    # -- state
    @property
    def rotating(self) -> bool:
        """True while a right-button drag turns the camera in place."""
        return self._drag == "look"

    @property
    def dragging(self) -> str | None:
        """The drag in progress: "look", "orbit", "pan" or None."""
        return self._drag

    @property
    def is_moving(self) -> bool:
        """True while a movement key is held, or a release has not been integrated yet: keep calling update()."""
        return self._keys.any_held(_MOVES)

    @property
    def is_interacting(self) -> bool:
        """True while the camera is being moved by keys or a drag."""
        return self.is_moving or self._drag is not None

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
        if kind == "wheel":
            return self._wheel(event)
        if kind == "resize":
            w, h = _coordinate(event, "width"), _coordinate(event, "height")
            if w is not None and h is not None and w > 0 and h > 0:
                self.viewport = (w, h)
            return False
        if kind in ("blur", "close"):
            self.reset(self._keys.event_time(event))
        return False

    def _key(self, event: Mapping, down: bool) -> bool:
        key = str(event.get("key", "")).lower()
        key = "space" if key == " " else key
        mods = {str(m).lower() for m in event.get("modifiers", ()) or ()}
        self._shift_modifier = "shift" in mods
        stamp = event.get("time_stamp")
        stamp = None if stamp is None else float(stamp)
        if not down:
            # Always honour releases (a key pressed before the UI took the keyboard must not stick).
            return self._keys.release(key, self._keys.event_time(event), stamp)
        if _flag(self.ui_wants_keyboard):
            return False
        if key == "f":
            self.frame()
            return True
        if key in _KEYS:
            self._keys.press(key, self._keys.event_time(event), stamp)
            return True
        return False

    def _pointer_down(self, event: Mapping) -> bool:
        if self._drag is not None or _flag(self.ui_wants_mouse):
            return False
        button = event.get("button")
        mods = {str(m).lower() for m in event.get("modifiers", ()) or ()}
        if button == RIGHT_BUTTON:
            drag = "look"
        elif button == MIDDLE_BUTTON or (button == LEFT_BUTTON and "shift" in mods):
            drag = "pan"
        elif button == LEFT_BUTTON:
            drag = "orbit"
        else:
            return False
        x, y = _coordinate(event, "x", 0.0), _coordinate(event, "y", 0.0)
        if x is None or y is None:
            return False  # a position no pointer has: the event is dropped
        self._drag, self._drag_button = drag, button
        self._down_time = event.get("time_stamp")
        self._last = (x, y)
        if drag == "look" and self.capture_cursor is not None:
            self.capture_cursor(True)
        return True

    def _pointer_move(self, event: Mapping) -> bool:
        if self._drag is None:
            return False
        buttons = event.get("buttons")
        if buttons is not None and self._drag_button not in tuple(buttons):
            t = event.get("time_stamp")
            if t is not None and self._down_time is not None and t <= self._down_time:
                return False  # a move from before the press, delivered late (rendercanvas coalesces moves)
            self._end_drag()  # the release happened outside the canvas
            return False
        x, y = _coordinate(event, "x", 0.0), _coordinate(event, "y", 0.0)
        if x is None or y is None:
            return False
        lx, ly = self._last if self._last is not None else (x, y)
        dx, dy = x - lx, y - ly
        if self._drag == "look":
            moved = self._atomic(self._turn, dx * self._sensitivity, -dy * self._sensitivity)
        elif self._drag == "orbit":
            moved = self._atomic(self.orbit, dx * self._sensitivity, -dy * self._sensitivity)
        else:
            moved = self._atomic(self.pan, dx, dy)
        if moved:
            self._last = (x, y)  # a move the camera refused (a point 1e200 px away) is not where the drag is
        return moved

    def _atomic(self, motion, *args) -> bool:
        """Apply ``motion``; if the camera refuses where it would take it (past its coordinate range), leave the
        camera and the pivot as they were and return False."""
        cam = self.camera
        saved = (cam.position.copy(), cam.yaw, cam.pitch, self._pivot_local.copy())
        try:
            motion(*args)
        except ValueError:
            cam.position, cam.yaw, cam.pitch = saved[:3]
            self._pivot_local = saved[3]
            return False
        return True

    def _pointer_up(self, event: Mapping) -> bool:
        if self._drag is None or event.get("button") != self._drag_button:
            return False
        self._end_drag()
        return True

    def _end_drag(self) -> None:
        was_look = self._drag == "look"
        self._drag, self._drag_button, self._last = None, None, None
        if was_look and self.capture_cursor is not None:
            self.capture_cursor(False)

    def _wheel(self, event: Mapping) -> bool:
        if _flag(self.ui_wants_mouse):
            return False
        dy = _coordinate(event, "dy", 0.0)
        if not dy:
            return False
        x, y = _coordinate(event, "x"), _coordinate(event, "y")
        at = None if x is None or y is None else (x, y)
        # A scroll of more than 64 doublings (any real wheel's is a few) is clamped: 2 ** (1e6 / 500) overflowed.
        return self._atomic(self.zoom, 2.0 ** float(np.clip(dy * self._zoom_rate, -64.0, 64.0)), at)

    def reset(self, t: float | None = None) -> None:
        """Release every held key (at time ``t``, default now) and end any drag (focus lost, window closed)."""
        self._keys.release_all(self._clock() if t is None else t)
        self._shift_modifier = False
        if self._drag is not None:
            self._end_drag()

    # -- per frame
    def update(self, dt: float | None = None) -> bool:
        """Move the camera for the keys held since the last update; returns True if it moved.

        ``dt=None`` integrates up to the clock's now (wall time, however long the frame took); a number advances
        the controller's time by ``dt`` seconds instead (fixed steps, tests)."""
        if dt is not None:
            dt = float(dt)
            if not math.isfinite(dt) or dt < 0:
                raise ValueError(f"dt must be a finite number of seconds >= 0, got {dt!r}")
        span = self._keys.advance(dt)
        if span is None:
            return False
        moved = False
        if not _flag(self.ui_wants_keyboard):  # typing into the UI does not fly the camera
            moved = self._integrate(*span)
        self._keys.forget_before(span[1])
        return moved

    def _integrate(self, start: float, end: float) -> bool:
        cam = self.camera
        fwd, right = cam.forward(), cam.right()
        step = np.zeros(3)
        for a, b, held in self._keys.segments(start, end):
            move = np.zeros(3)
            for k in held & _MOVES.keys():
                axis, sign = _MOVES[k]
                move += sign * (fwd if axis == "forward" else right if axis == "right" else np.array([0, 1.0, 0]))
            length = float(np.linalg.norm(move))
            if length < 1e-12:
                continue
            speed = self._speed * (self._sprint if ("shift" in held or self._shift_modifier) else 1.0)
            step += move / length * speed * (b - a)
        if not np.any(step):
            return False
        cam.position = cam.position + step
        return True
