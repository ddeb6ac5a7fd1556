"""Directional lights and their 32-byte GPU packing (spec "GPU Light Representation").

GPUDirectionalLight (std430 / WGSL storage layout, 32 bytes):

    offset  0  vec4 direction_and_intensity   xyz = unit direction toward the scene, w = intensity
    offset 16  vec4 color_and_shadow          xyz = linear colour, w = 1.0 if it casts shadows else 0.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ._validate import boolean, real, vector

__all__ = ["DirectionalLight", "GPU_DIRECTIONAL_LIGHT", "pack_lights", "sun_direction", "disc_samples",
           "jittered_light", "MAX_INTENSITY", "MAX_COLOR"]

# Upper bounds for a light's intensity and colour components. The shading is float32: radiance = colour x
# intensity x BRDF, and the Cook-Torrance peak at the minimum roughness is below 1e9 (D_GGX < 1e5 times the
# clamped visibility term < 5e3), so 1e6 x 1e6 x 1e9 = 1e21 stays far below float32's 3.4e38 and no inf reaches
# an `inf * 0 = NaN` (an intensity of 1e39 is inf in float32 and turned every pixel black). 1e6 still covers
# photometric units (the sun is about 1.2e5 lux). The 'hdr' target is float16 holding radiance times the exposure
# (max 65504): its range follows the exposure, so an image exposed for the sun keeps its radiance (a surface 16
# stops brighter than the exposure's white saturates there, never NaN).
MAX_INTENSITY = 1e6
MAX_COLOR = 1e6

GPU_DIRECTIONAL_LIGHT = np.dtype(
    {"names": ["direction_and_intensity", "color_and_shadow"], "formats": [("<f4", 4), ("<f4", 4)],
     "offsets": [0, 16], "itemsize": 32}
)


def unit_direction(value, name: str) -> np.ndarray:
    """``value`` (3 finite numbers, not all zero) scaled to unit length without overflow or underflow.

    Dividing by the largest component first keeps (1e200, 1e200, 1e200) and (1e-300, 0, 0) exact: their plain
    norm overflows to inf (the direction became zeros) or underflows to 0."""
    d = vector(value, name)
    m = float(np.max(np.abs(d)))
    if m == 0.0:
        raise ValueError(f"{name} must be non-zero (it points from the light toward the scene), got {value!r}")
    if 1e-150 < m < 1e150:  # the plain norm is exact enough here (and gives the same bits as before)
        return d / float(np.linalg.norm(d))
    d = d / m
    return d / float(np.linalg.norm(d))


def sun_direction(azimuth: float, elevation: float) -> np.ndarray:
    """Direction of travel of sunlight for a sun at ``azimuth`` (radians, 0 = sun toward -Z, turning to +X)
    and ``elevation`` (radians above the horizon). Returns the unit vector from the sun toward the scene."""
    azimuth, elevation = real(azimuth, "azimuth", unit="radians"), real(elevation, "elevation", unit="radians")
    toward_sun = np.array(
        [math.sin(azimuth) * math.cos(elevation), math.sin(elevation), -math.cos(azimuth) * math.cos(elevation)]
    )
    return -toward_sun


class DirectionalLight:
    """A sun-like light: parallel rays travelling along ``direction`` (normalised on input).

    ``color`` is linear RGB (each in [0, 1e6]), ``intensity`` in [0, 1e6] multiplies it (see ``MAX_INTENSITY``
    for why); ``cast_shadows`` (True or False) turns this light's shadow cascades on or off. Bad values raise
    ``ValueError`` naming the parameter (``WrongTypeError``, a TypeError and ValueError, for a wrong type); a
    rejected assignment leaves the light unchanged.
    """

    def __init__(
        self,
        direction: Sequence[float] = (0.0, -0.7071067811865476, -0.7071067811865476),
        color: Sequence[float] = (1.0, 1.0, 1.0),
        intensity: float = 3.0,
        cast_shadows: bool = True,
    ) -> None:
        self.direction = direction
        self.color = color
        self.intensity = intensity
        self.cast_shadows = cast_shadows

    @property
    def direction(self) -> np.ndarray:
        return self._direction.copy()

    @direction.setter
    def direction(self, value: Sequence[float]) -> None:
        self._direction = unit_direction(value, "direction")

    @property
    def color(self) -> np.ndarray:
        return self._color.copy()

    @color.setter
    def color(self, value: Sequence[float]) -> None:
        self._color = vector(value, "color", lo=0.0, hi=MAX_COLOR, what="linear RGB values")

    @property
    def intensity(self) -> float:
        return self._intensity

    @intensity.setter
    def intensity(self, value: float) -> None:
        self._intensity = real(value, "intensity", 0.0, MAX_INTENSITY)

    @property
    def cast_shadows(self) -> bool:
        return self._cast_shadows

    @cast_shadows.setter
    def cast_shadows(self, value: bool) -> None:
        self._cast_shadows = boolean(value, "cast_shadows")

    def pack(self) -> np.ndarray:
        """This light as one GPU_DIRECTIONAL_LIGHT record."""
        return pack_lights([self])[0]

    def __repr__(self) -> str:
        d = ", ".join(f"{v:.4f}" for v in self._direction)
        c = ", ".join(f"{v:.3f}" for v in self._color)
        return (f"DirectionalLight(direction=({d}), color=({c}), intensity={self._intensity}, "
                f"cast_shadows={self._cast_shadows})")


def pack_lights(lights: Sequence[DirectionalLight], out: np.ndarray | None = None) -> np.ndarray:
    """Pack lights into an array of GPU_DIRECTIONAL_LIGHT records (writes into ``out`` when given)."""
    n = len(lights)
    arr = np.zeros(max(n, 1), GPU_DIRECTIONAL_LIGHT) if out is None else out
    if out is not None and len(out) < n:
        raise ValueError(f"out holds {len(out)} lights, need {n}")
    for i, light in enumerate(lights):
        arr["direction_and_intensity"][i, :3] = light._direction
        arr["direction_and_intensity"][i, 3] = light._intensity
        arr["color_and_shadow"][i, :3] = light._color
        arr["color_and_shadow"][i, 3] = 1.0 if light._cast_shadows else 0.0
    return arr


GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def disc_samples(n: int, seed: int = 0) -> np.ndarray:
    """``n`` stratified points uniform over the unit disc (a Fibonacci spiral turned by ``seed``), (n, 2)."""
    i = np.arange(n, dtype=np.float64)
    r = np.sqrt((i + 0.5) / n)
    phi = i * GOLDEN_ANGLE + (seed * 0.6180339887498949 % 1.0) * 2.0 * math.pi
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def jittered_light(light: DirectionalLight, offset: np.ndarray, angular_radius: float) -> DirectionalLight:
    """A copy of ``light`` whose direction is moved to ``offset`` (a point of the unit disc) on the sun's disc
    of ``angular_radius`` radians."""
    d = light._direction
    ref = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.999 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(d, ref)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(d, t1)
    tilt = math.tan(angular_radius)
    moved = d + tilt * (offset[0] * t1 + offset[1] * t2)
    return DirectionalLight(moved, light._color, light._intensity, light._cast_shadows)


def sun_angles(direction: Sequence[float]) -> tuple[float, float]:
    """The inverse of ``sun_direction``: (azimuth, elevation) in radians of the sun whose light travels along
    ``direction``. Elevation is in [-pi/2, pi/2]; a sun straight overhead (or underfoot) gives azimuth 0."""
    d = np.asarray(direction, dtype=np.float64).reshape(-1)
    n = float(np.linalg.norm(d)) if d.shape == (3,) else float("nan")
    if not (math.isfinite(n) and n > 1e-12):
        raise ValueError(f"direction must be 3 finite numbers, not all zero, got {direction!r}")
    t = -d / n  # toward the sun
    horizontal = math.hypot(t[0], t[2])
    azimuth = math.atan2(t[0], -t[2]) if horizontal > 1e-12 else 0.0
    return azimuth, math.atan2(t[1], horizontal)


__all__ += ["sun_angles"]
