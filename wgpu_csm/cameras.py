"""Camera sets and light sweeps for batch renders (pure numpy, no wgpu).

Every function returns plain ``Camera`` / ``DirectionalLight`` lists, so they combine freely with
``render_batch`` or a hand-written loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ._validate import check_count
from .bounds import AABB
from .camera import Camera
from .light import DirectionalLight, sun_direction

__all__ = ["orbit", "turntable", "look_at_path", "random_views", "sun_sweep", "time_of_day"]


def _camera_at(position, target, fov: float, aspect: float, near: float, far: float) -> Camera:
    cam = Camera(position=position, fov=fov, aspect=aspect, near=near, far=far)
    cam.look_at(target)
    return cam


def orbit(target: Sequence[float], radius: float, n: int, *, elevation: float = math.radians(25.0),
          start_azimuth: float = 0.0, sweep: float = 2.0 * math.pi, fov: float = math.radians(50.0),
          aspect: float = 4.0 / 3.0, near: float = 0.1, far: float = 1000.0) -> list[Camera]:
    """``n`` cameras on a circle of ``radius`` around ``target`` at ``elevation`` (radians), looking at it.

    Azimuth 0 puts the camera on the target's +Z side; ``sweep`` (radians) is the arc covered (a full circle
    by default, without repeating the first view)."""
    n = check_count(n)
    if not (radius > 0 and math.isfinite(radius)):
        raise ValueError(f"radius must be > 0, got {radius!r}")
    target = np.asarray(target, float)
    step = sweep / n if math.isclose(abs(sweep), 2 * math.pi) else sweep / max(n - 1, 1)
    cams = []
    for i in range(n):
        a = start_azimuth + i * step
        offset = radius * np.array([math.sin(a) * math.cos(elevation), math.sin(elevation),
                                    math.cos(a) * math.cos(elevation)])
        cams.append(_camera_at(target + offset, target, fov, aspect, near, far))
    return cams


def turntable(box: AABB, n: int, *, elevation: float = math.radians(25.0), fov: float = math.radians(50.0),
              aspect: float = 4.0 / 3.0, margin: float = 1.1) -> list[Camera]:
    """An orbit around a box's centre at the distance that keeps the whole box in view."""
    if box.is_empty:
        raise ValueError("box is empty: nothing to frame")
    half = min(fov / 2.0, math.atan(math.tan(fov / 2.0) * aspect))
    radius = max(box.diagonal / 2.0, 1e-3) / math.sin(half) * margin
    far = max(1000.0, radius * 4.0)
    return orbit(box.center, radius, n, elevation=elevation, fov=fov, aspect=aspect, near=radius * 1e-3, far=far)


def _catmull_rom(points: np.ndarray, n: int) -> np.ndarray:
    """n points along a centripetal-free (uniform) Catmull-Rom spline through ``points`` (k, 3)."""
    p = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    segments = len(points) - 1
    out = []
    for t in np.linspace(0.0, segments, n):
        i = min(int(t), segments - 1)
        u = t - i
        p0, p1, p2, p3 = p[i], p[i + 1], p[i + 2], p[i + 3]
        out.append(0.5 * ((2 * p1) + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u * u
                          + (-p0 + 3 * p1 - 3 * p2 + p3) * u ** 3))
    return np.array(out)


def look_at_path(key_points: Sequence[Sequence[float]], n: int, *, target: Sequence[float] | None = None,
                 fov: float = math.radians(50.0), aspect: float = 4.0 / 3.0, near: float = 0.1,
                 far: float = 1000.0) -> list[Camera]:
    """``n`` cameras along a smooth (Catmull-Rom) path through ``key_points``, looking at ``target`` or, without
    one, along the path."""
    n = check_count(n)
    pts = np.asarray(key_points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise ValueError("key_points must be at least 2 finite 3-D points")
    path = _catmull_rom(pts, max(n, 2))[:n] if n > 1 else pts[:1]
    dense = _catmull_rom(pts, max(4 * n, 8))
    cams = []
    for i, p in enumerate(path):
        if target is not None:
            look = np.asarray(target, float)
        else:  # the direction of travel, from the densely sampled curve
            j = min(int(round(i / max(n - 1, 1) * (len(dense) - 1))), len(dense) - 2)
            look = p + (dense[j + 1] - dense[j])
        cams.append(_camera_at(p, look, fov, aspect, near, far))
    return cams


def random_views(target: Sequence[float], radius: float, n: int, *, seed: int = 0,
                 min_elevation: float = math.radians(5.0), max_elevation: float = math.radians(80.0),
                 fov: float = math.radians(50.0), aspect: float = 4.0 / 3.0) -> list[Camera]:
    """``n`` cameras at uniformly random directions on the sphere band between the elevations (radians),
    ``radius`` from ``target`` and looking at it; the same ``seed`` gives the same views."""
    n = check_count(n)
    rng = np.random.default_rng(seed)
    target = np.asarray(target, float)
    lo, hi = math.sin(min_elevation), math.sin(max_elevation)
    cams = []
    for _ in range(n):
        y = rng.uniform(lo, hi)  # uniform in sin(elevation) = uniform over the sphere's area
        a = rng.uniform(0, 2 * math.pi)
        r = math.sqrt(max(1 - y * y, 0.0))
        cams.append(_camera_at(target + radius * np.array([r * math.sin(a), y, r * math.cos(a)]), target, fov,
                               aspect, radius * 1e-3, radius * 100))
    return cams


def sun_sweep(n: int, *, azimuth: tuple[float, float] = (math.radians(90), math.radians(270)),
              elevation: tuple[float, float] = (math.radians(10), math.radians(10)),
              intensity: float = 3.0, color: Sequence[float] = (1.0, 1.0, 1.0)) -> list[DirectionalLight]:
    """``n`` suns moving linearly from (azimuth[0], elevation[0]) to (azimuth[1], elevation[1]) (radians)."""
    n = check_count(n)
    ts = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    return [DirectionalLight(sun_direction(azimuth[0] + t * (azimuth[1] - azimuth[0]),
                                           elevation[0] + t * (elevation[1] - elevation[0])),
                             color=color, intensity=intensity) for t in ts]


def time_of_day(n: int, *, max_elevation: float = math.radians(60.0), sunrise_azimuth: float = math.radians(90),
                intensity: float = 3.0) -> list[DirectionalLight]:
    """``n`` suns from just after sunrise to just before sunset: azimuth turns 180 degrees from
    ``sunrise_azimuth`` while elevation follows max_elevation * sin(pi * t), a simple day arc."""
    n = check_count(n)
    ts = (np.arange(n) + 0.5) / n
    return [DirectionalLight(sun_direction(sunrise_azimuth + math.pi * t, max(max_elevation * math.sin(math.pi * t),
                                                                              math.radians(1.0))),
                             intensity=intensity) for t in ts]
