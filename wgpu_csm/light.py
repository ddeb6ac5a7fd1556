"""Directional lights and their 32-byte GPU packing (spec "GPU Light Representation", digest 2.2).

GPUDirectionalLight (std430 / WGSL storage layout, 32 bytes):

    offset  0  vec4 direction_and_intensity   xyz = unit direction toward the scene, w = intensity
    offset 16  vec4 color_and_shadow          xyz = linear colour, w = 1.0 if it casts shadows else 0.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["DirectionalLight", "GPU_DIRECTIONAL_LIGHT", "pack_lights", "sun_direction", "disc_samples",
           "jittered_light"]

GPU_DIRECTIONAL_LIGHT = np.dtype(
    {"names": ["direction_and_intensity", "color_and_shadow"], "formats": [("<f4", 4), ("<f4", 4)],
     "offsets": [0, 16], "itemsize": 32}
)


def sun_direction(azimuth: float, elevation: float) -> np.ndarray:
    """Direction of travel of sunlight for a sun at ``azimuth`` (radians, 0 = sun toward -Z, turning to +X)
    and ``elevation`` (radians above the horizon). Returns the unit vector from the sun toward the scene."""
    toward_sun = np.array(
        [math.sin(azimuth) * math.cos(elevation), math.sin(elevation), -math.cos(azimuth) * math.cos(elevation)]
    )
    return -toward_sun


class DirectionalLight:
    """A sun-like light: parallel rays travelling along ``direction`` (normalised on input).

    ``color`` is linear RGB (each >= 0), ``intensity`` >= 0 multiplies it; ``cast_shadows`` turns this light's
    shadow cascades on or off. Bad values raise ``ValueError`` naming the parameter.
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
        d = np.asarray(value, dtype=np.float64).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise ValueError(f"direction must be 3 finite numbers, got {value!r}")
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            raise ValueError("direction must be non-zero (it points from the light toward the scene)")
        self._direction = d / n

    @property
    def color(self) -> np.ndarray:
        return self._color.copy()

    @color.setter
    def color(self, value: Sequence[float]) -> None:
        c = np.asarray(value, dtype=np.float64).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0):
            raise ValueError(f"color must be 3 finite linear RGB values >= 0, got {value!r}")
        self._color = c

    @property
    def intensity(self) -> float:
        return self._intensity

    @intensity.setter
    def intensity(self, value: float) -> None:
        v = float(value)
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"intensity must be a finite number >= 0, got {value!r}")
        self._intensity = v

    @property
    def cast_shadows(self) -> bool:
        return self._cast_shadows

    @cast_shadows.setter
    def cast_shadows(self, value: bool) -> None:
        self._cast_shadows = bool(value)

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
