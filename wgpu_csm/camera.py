"""Yaw/pitch camera with a reverse-Z, finite-far perspective projection.

Conventions (spec "Camera System", digest 1.1-1.5): right-handed, Y up, metres. yaw = pitch = 0 looks along
-Z, positive pitch looks up, right() stays horizontal (no roll). Reverse-Z maps the near plane to depth 1 and
the far plane to depth 0:

    z_ndc = (A * z_eye + B) / (-z_eye),  A = near / (far - near),  B = near * far / (far - near)

Matrices are numpy float64 (4, 4) arrays acting on column vectors (``M @ v``). This module never imports wgpu.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .bounds import AABB

__all__ = ["Camera", "look_at", "perspective_reverse_z"]


def _finite_vec3(value: Sequence[float], name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return arr


def _finite_float(value: float, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Right-handed view matrix (glm::lookAtRH): camera at ``eye`` looking toward ``target``."""
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[0, 3], m[1, 3], m[2, 3] = -s @ eye, -u @ eye, f @ eye
    return m


def perspective_reverse_z(fov: float, aspect: float, near: float, far: float) -> np.ndarray:
    """Reverse-Z perspective with a finite far plane (digest 1.3): near -> depth 1, far -> depth 0.

    ``fov`` is the vertical field of view in radians. There is no Y flip in the matrix: WebGPU's NDC is y-up.
    """
    f = 1.0 / math.tan(fov / 2.0)
    p = np.zeros((4, 4))
    p[0, 0] = f / aspect
    p[1, 1] = f
    p[2, 2] = near / (far - near)
    p[2, 3] = near * far / (far - near)
    p[3, 2] = -1.0
    return p


class Camera:
    """A free camera: input state (position, yaw, pitch, fov, near, far, aspect) and cached matrices.

    Derived matrices (``view``, ``projection``, ``view_projection`` and their inverses) are recomputed lazily,
    only after an input changed. Every setter validates and raises ``ValueError`` naming the parameter and its
    valid range; a rejected value leaves the camera unchanged.

    Example::

        cam = Camera(position=(0, 2, 5), pitch=-0.3, fov=math.radians(60), aspect=16 / 9)
        cam.forward(), cam.view_projection
    """

    def __init__(
        self,
        position: Sequence[float] = (0.0, 0.0, 3.0),
        yaw: float = 0.0,
        pitch: float = 0.0,
        fov: float = math.radians(60.0),
        near: float = 0.1,
        far: float = 1000.0,
        aspect: float = 16.0 / 9.0,
    ) -> None:
        self._position = _finite_vec3(position, "position")
        self._yaw = _finite_float(yaw, "yaw")
        self._pitch = 0.0
        self.pitch = pitch
        self._fov = math.radians(60.0)
        self._near, self._far = 0.1, 1000.0
        self._aspect = 16.0 / 9.0
        self.set_projection(fov=fov, near=near, far=far, aspect=aspect)
        self._cache: dict[str, np.ndarray] = {}
        self._version = 0

    # ---- inputs -------------------------------------------------------------------------------------------

    @property
    def position(self) -> np.ndarray:
        """World position (a copy; assign to change it)."""
        return self._position.copy()

    @position.setter
    def position(self, value: Sequence[float]) -> None:
        self._position = _finite_vec3(value, "position")
        self._invalidate()

    @property
    def yaw(self) -> float:
        """Rotation about world +Y in radians; 0 looks along -Z, positive turns toward +X."""
        return self._yaw

    @yaw.setter
    def yaw(self, value: float) -> None:
        self._yaw = _finite_float(value, "yaw")
        self._invalidate()

    @property
    def pitch(self) -> float:
        """Elevation in radians; positive looks up. Must lie strictly inside (-pi/2, pi/2)."""
        return self._pitch

    @pitch.setter
    def pitch(self, value: float) -> None:
        v = _finite_float(value, "pitch")
        if not -math.pi / 2 < v < math.pi / 2:
            raise ValueError(f"pitch must be in (-pi/2, pi/2) radians, got {value!r}")
        self._pitch = v
        self._invalidate()

    @property
    def fov(self) -> float:
        """Vertical field of view in radians, in (0, pi)."""
        return self._fov

    @fov.setter
    def fov(self, value: float) -> None:
        self.set_projection(fov=value)

    @property
    def near(self) -> float:
        """Near plane distance, > 0 (maps to depth 1)."""
        return self._near

    @near.setter
    def near(self, value: float) -> None:
        self.set_projection(near=value)

    @property
    def far(self) -> float:
        """Far plane distance, > near (maps to depth 0)."""
        return self._far

    @far.setter
    def far(self, value: float) -> None:
        self.set_projection(far=value)

    @property
    def aspect(self) -> float:
        """Width / height of the image, > 0."""
        return self._aspect

    @aspect.setter
    def aspect(self, value: float) -> None:
        self.set_projection(aspect=value)

    def set_projection(
        self,
        fov: float | None = None,
        near: float | None = None,
        far: float | None = None,
        aspect: float | None = None,
    ) -> None:
        """Change several projection inputs at once, validated together (e.g. near and far)."""
        fov_v = self._fov if fov is None else _finite_float(fov, "fov")
        near_v = self._near if near is None else _finite_float(near, "near")
        far_v = self._far if far is None else _finite_float(far, "far")
        aspect_v = self._aspect if aspect is None else _finite_float(aspect, "aspect")
        if not 0.0 < fov_v < math.pi:
            raise ValueError(f"fov must be in (0, pi) radians (vertical), got {fov_v!r}")
        if near_v <= 0.0:
            raise ValueError(f"near must be > 0, got {near_v!r}")
        if far_v <= near_v:
            raise ValueError(f"far must be > near ({near_v!r}), got {far_v!r}")
        if aspect_v <= 0.0:
            raise ValueError(f"aspect must be > 0, got {aspect_v!r}")
        self._fov, self._near, self._far, self._aspect = fov_v, near_v, far_v, aspect_v
        self._invalidate()

    def _invalidate(self) -> None:
        # __init__ calls set_projection before the cache exists.
        if hasattr(self, "_cache"):
            self._cache.clear()
            self._version += 1

    @property
    def version(self) -> int:
        """Counter bumped on every input change (lets callers cache work derived from the camera)."""
        return self._version

    # ---- directions ---------------------------------------------------------------------------------------

    def forward(self) -> np.ndarray:
        """Unit view direction: (sin(yaw)cos(pitch), sin(pitch), -cos(yaw)cos(pitch))."""
        cy, sy = math.cos(self._yaw), math.sin(self._yaw)
        cp, sp = math.cos(self._pitch), math.sin(self._pitch)
        return np.array([sy * cp, sp, -cy * cp])

    def right(self) -> np.ndarray:
        """Unit right vector, always horizontal: (cos(yaw), 0, sin(yaw))."""
        return np.array([math.cos(self._yaw), 0.0, math.sin(self._yaw)])

    def up(self) -> np.ndarray:
        """Camera up = cross(right, forward); tilts with pitch."""
        return np.cross(self.right(), self.forward())

    # ---- matrices -----------------------------------------------------------------------------------------

    def _cached(self, key: str, build) -> np.ndarray:
        m = self._cache.get(key)
        if m is None:
            m = build()
            m.setflags(write=False)
            self._cache[key] = m
        return m

    @property
    def view(self) -> np.ndarray:
        """World -> view (right-handed lookAt with world up +Y)."""
        return self._cached(
            "view", lambda: look_at(self._position, self._position + self.forward(), np.array([0.0, 1.0, 0.0]))
        )

    @property
    def projection(self) -> np.ndarray:
        """View -> clip, reverse-Z, finite far."""
        return self._cached(
            "proj", lambda: perspective_reverse_z(self._fov, self._aspect, self._near, self._far)
        )

    @property
    def view_projection(self) -> np.ndarray:
        """projection @ view."""
        return self._cached("vp", lambda: self.projection @ self.view)

    @property
    def inv_view(self) -> np.ndarray:
        return self._cached("iv", lambda: np.linalg.inv(self.view))

    @property
    def inv_projection(self) -> np.ndarray:
        return self._cached("ip", lambda: np.linalg.inv(self.projection))

    @property
    def inv_view_projection(self) -> np.ndarray:
        return self._cached("ivp", lambda: np.linalg.inv(self.view_projection))

    def linearize_depth(self, depth: np.ndarray | float) -> np.ndarray | float:
        """Reverse-Z depth buffer value -> positive view distance: P[2,3] / (d + P[2,2]) (digest 1.3)."""
        p = self.projection
        return p[2, 3] / (np.asarray(depth, dtype=np.float64) + p[2, 2])

    # ---- framing ------------------------------------------------------------------------------------------

    def look_at(self, target: Sequence[float]) -> None:
        """Turn (yaw and pitch only) to look at ``target``; pitch is kept inside +/-89 degrees."""
        d = _finite_vec3(target, "target") - self._position
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            raise ValueError("target must differ from the camera position")
        d /= n
        self._yaw = math.atan2(d[0], -d[2])
        self._pitch = float(np.clip(math.asin(np.clip(d[1], -1.0, 1.0)), -math.radians(89), math.radians(89)))
        self._invalidate()

    def focus_position(self, aabb: AABB) -> np.ndarray:
        """Position that frames ``aabb``'s bounding sphere with the current orientation (digest 1.5).

        distance = radius / sin(min(half_vertical_fov, half_horizontal_fov)). A degenerate box (diagonal
        < 1e-4) returns the current position unchanged.
        """
        if aabb.is_empty:
            return self.position
        diagonal = float(np.linalg.norm(aabb.size))
        if diagonal < 1e-4:
            return self.position
        half_v = self._fov / 2.0
        half_h = math.atan(math.tan(half_v) * self._aspect)
        distance = (diagonal / 2.0) / math.sin(min(half_v, half_h))
        return aabb.center - self.forward() * distance

    def focus_on(self, aabb: AABB) -> None:
        """Move the camera so that the whole box is in view (the F key). Orientation is kept."""
        if aabb.is_empty:
            return
        self.position = self.focus_position(aabb)
        # Keep the far plane beyond the box so framing never clips it.
        needed = float(np.linalg.norm(aabb.center - self._position) + np.linalg.norm(aabb.size))
        if needed > self._far:
            self.set_projection(far=needed * 1.5)

    def copy(self) -> Camera:
        return Camera(self._position, self._yaw, self._pitch, self._fov, self._near, self._far, self._aspect)

    def __repr__(self) -> str:
        p = ", ".join(f"{v:.3f}" for v in self._position)
        return (
            f"Camera(position=({p}), yaw={self._yaw:.4f}, pitch={self._pitch:.4f}, fov={self._fov:.4f}, "
            f"near={self._near}, far={self._far}, aspect={self._aspect:.4f})"
        )
