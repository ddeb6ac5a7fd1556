"""Yaw/pitch camera with a reverse-Z, finite-far perspective projection.

Conventions (spec "Coordinate System and Orientation", "Reverse-Z Projection"): right-handed, Y up, metres.
yaw = pitch = 0 looks along -Z, positive pitch looks up, right() stays horizontal (no roll). Reverse-Z maps the
near plane to depth 1 and the far plane to depth 0:

    z_ndc = (A * z_eye + B) / (-z_eye),  A = near / (far - near),  B = near * far / (far - near)

Matrices are numpy float64 (4, 4) arrays acting on column vectors (``M @ v``). This module never imports wgpu.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ._validate import WrongTypeError, real, shown, vector
from .bounds import AABB

__all__ = ["Camera", "look_at", "perspective_reverse_z", "MAX_COORD", "MIN_NEAR", "MAX_FAR"]


# Valid ranges. The GPU computes in float32 (max 3.4e38, smallest normal 1.2e-38): the limits keep every
# projection entry and every squared distance finite and normal there, with a wide margin.
MAX_COORD = 1e15  # metres, any position component: squared distances (dot products) stay below ~1e31
MIN_NEAR = 1e-12  # metres: near/far and near*far/(far-near) stay normal float32 numbers for any far <= MAX_FAR
MAX_FAR = 1e15  # metres
MIN_FOV = 1e-6  # radians: 1 / tan(fov / 2) <= 2e6
MAX_FOV = math.pi - 1e-6
MIN_ASPECT, MAX_ASPECT = 1e-4, 1e4  # the renderer's own sizes give 1/8192 .. 8192


def _finite_vec3(value: Sequence[float], name: str) -> np.ndarray:
    return vector(value, name, lo=-MAX_COORD, hi=MAX_COORD, what="numbers (metres)")


def _finite_float(value: float, name: str) -> float:
    return real(value, name, unit="radians")


def _given(value, name: str):
    """``value``, refusing None (set_projection reads None as 'keep', which a setter or __init__ must not)."""
    if value is None:
        raise WrongTypeError(f"{name} must be a finite number, got None")
    return value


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
    """Reverse-Z perspective with a finite far plane (spec "Reverse-Z Projection"): near -> depth 1, far -> depth 0.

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
        self.set_projection(fov=_given(fov, "fov"), near=_given(near, "near"), far=_given(far, "far"),
                            aspect=_given(aspect, "aspect"))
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
        v = real(value, "pitch", -math.pi / 2, math.pi / 2, lo_open=True, hi_open=True, unit="radians")
        self._pitch = v
        self._invalidate()

    @property
    def fov(self) -> float:
        """Vertical field of view in radians, in [1e-6, pi - 1e-6]."""
        return self._fov

    @fov.setter
    def fov(self, value: float) -> None:
        self.set_projection(fov=_given(value, "fov"))

    @property
    def near(self) -> float:
        """Near plane distance in metres, in [1e-12, 1e15] (maps to depth 1)."""
        return self._near

    @near.setter
    def near(self, value: float) -> None:
        self.set_projection(near=_given(value, "near"))

    @property
    def far(self) -> float:
        """Far plane distance in metres, > near and <= 1e15 (maps to depth 0)."""
        return self._far

    @far.setter
    def far(self, value: float) -> None:
        self.set_projection(far=_given(value, "far"))

    @property
    def aspect(self) -> float:
        """Width / height of the image, in [1e-4, 1e4]."""
        return self._aspect

    @aspect.setter
    def aspect(self, value: float) -> None:
        self.set_projection(aspect=_given(value, "aspect"))

    def set_projection(
        self,
        fov: float | None = None,
        near: float | None = None,
        far: float | None = None,
        aspect: float | None = None,
    ) -> None:
        """Change several projection inputs at once, validated together (e.g. near and far)."""
        fov_v = self._fov if fov is None else real(fov, "fov", MIN_FOV, MAX_FOV, unit="radians (vertical)")
        near_v = self._near if near is None else real(near, "near", MIN_NEAR, MAX_FAR, unit="metres")
        far_v = self._far if far is None else real(far, "far", MIN_NEAR, MAX_FAR, unit="metres")
        aspect_v = self._aspect if aspect is None else real(aspect, "aspect", MIN_ASPECT, MAX_ASPECT)
        if far_v <= near_v:
            raise ValueError(f"far must be > near ({near_v!r}) and <= {MAX_FAR:g} metres, got {far_v!r}")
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

    def basis(self) -> np.ndarray:
        """(3, 3) read-only rows: forward, right, up (kept until the camera changes: the shadow planning reads it
        several times a frame)."""
        return self._cached("basis", lambda: np.stack([self.forward(), self.right(), self.up()]))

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
        """Reverse-Z depth buffer value -> positive view distance: P[2,3] / (d + P[2,2])."""
        p = self.projection
        return p[2, 3] / (np.asarray(depth, dtype=np.float64) + p[2, 2])

    # ---- framing ------------------------------------------------------------------------------------------

    def look_at(self, target: Sequence[float]) -> None:
        """Turn (yaw and pitch only) to look at ``target``; pitch is kept inside +/-89 degrees."""
        t = _finite_vec3(target, "target")
        d = t - self._position
        m = float(np.max(np.abs(d)))
        # Relative to the coordinates, not an absolute floor: a micrometre scene has micrometre offsets.
        if m <= 4.0 * np.finfo(np.float64).eps * max(float(np.max(np.abs(t))), float(np.max(np.abs(self._position)))):
            at = ", ".join(f"{v:.9g}" for v in self._position)
            raise ValueError(f"target must differ from the camera position ({at}), got {shown(target)}")
        d = d / m
        d /= float(np.linalg.norm(d))
        self._yaw = math.atan2(d[0], -d[2])
        self._pitch = float(np.clip(math.asin(np.clip(d[1], -1.0, 1.0)), -math.radians(89), math.radians(89)))
        self._invalidate()

    def _framing(self, aabb: AABB) -> tuple[np.ndarray, float, float] | None:
        """(centre, distance, radius) that frame ``aabb``, or None for an empty box or a point."""
        if not isinstance(aabb, AABB):
            raise TypeError(f"aabb must be a wgpu_csm.AABB, got {type(aabb).__name__}")
        if aabb.is_empty or not np.all(np.isfinite(aabb.min)) or not np.all(np.isfinite(aabb.max)):
            return None
        size = aabb.size
        scale = float(np.max(size))
        center = aabb.center
        # A point (zero size, or a size below float64's resolution at its coordinates) has nothing to frame.
        # No absolute floor: a 1e-6 m object is framed like a 1e4 m one.
        if scale <= 4.0 * np.finfo(np.float64).eps * float(np.max(np.abs(center))) or scale == 0.0:
            return None
        radius = scale * float(np.linalg.norm(size / scale)) / 2.0  # no overflow or underflow in the norm
        half_v = self._fov / 2.0
        half_h = math.atan(math.tan(half_v) * self._aspect)
        distance = radius / math.sin(min(half_v, half_h))
        return center, distance, radius

    def focus_position(self, aabb: AABB) -> np.ndarray:
        """Position that frames ``aabb``'s bounding sphere with the current orientation (the F key).

        distance = radius / sin(min(half_vertical_fov, half_horizontal_fov)). An empty box or a point (zero
        size) returns the current position unchanged; any box with a size is framed, however small or large.
        """
        framing = self._framing(aabb)
        if framing is None:
            return self.position
        center, distance, _ = framing
        return center - self.forward() * distance

    def focus_on(self, aabb: AABB) -> None:
        """Move the camera so that the whole box is in view (the F key). Orientation is kept.

        The near plane moves in (never out) to half the distance to the box's bounding sphere, so a small object
        is not clipped by a near plane meant for a larger scene, and the far plane moves out (never in) beyond
        the box. Both scale with the box: there is no absolute minimum size.
        """
        framing = self._framing(aabb)
        if framing is None:
            return
        center, distance, radius = framing
        position = center - self.forward() * distance
        self.position = position  # validated: a box beyond MAX_COORD raises here, the camera unchanged
        # The sphere's nearest point is distance - radius away (>= 0); keep a margin for the box's corners and
        # float rounding, and at least 1e-3 x the distance when the field of view is nearly 180 degrees.
        near = self._near
        clearance = max(0.5 * (distance - radius), 1e-3 * distance)
        if near > clearance:
            near = max(clearance, MIN_NEAR)
        far = self._far
        needed = float(np.linalg.norm(center - self._position)) + 2.0 * radius
        if needed > far:
            far = min(needed * 1.5, MAX_FAR)
        self.set_projection(near=near, far=max(far, near * 2.0))

    def copy(self) -> Camera:
        return Camera(self._position, self._yaw, self._pitch, self._fov, self._near, self._far, self._aspect)

    def __repr__(self) -> str:
        p = ", ".join(f"{v:.3f}" for v in self._position)
        return (
            f"Camera(position=({p}), yaw={self._yaw:.4f}, pitch={self._pitch:.4f}, fov={self._fov:.4f}, "
            f"near={self._near}, far={self._far}, aspect={self._aspect:.4f})"
        )
