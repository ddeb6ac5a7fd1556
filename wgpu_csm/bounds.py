"""Axis-aligned bounding boxes (pure numpy, no wgpu)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["AABB"]


@dataclass(frozen=True, eq=False)
class AABB:
    """An axis-aligned box in world space. ``AABB.empty()`` has min = +inf, max = -inf. Boxes compare equal when
    their corners are equal."""

    min: np.ndarray
    max: np.ndarray

    def __post_init__(self) -> None:
        try:  # copies, frozen: a box is a value (a mesh's bounds)
            lo = np.array(self.min, dtype=np.float64).reshape(3)
            hi = np.array(self.max, dtype=np.float64).reshape(3)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"AABB min and max must be 3 numbers each, got min={self.min!r:.60} "
                             f"max={self.max!r:.60}") from None
        if np.isnan(lo).any() or np.isnan(hi).any():
            raise ValueError("AABB min/max must not contain NaN")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "min", lo)
        object.__setattr__(self, "max", hi)

    def __eq__(self, other) -> bool:
        if not isinstance(other, AABB):
            return NotImplemented
        return bool(np.array_equal(self.min, other.min) and np.array_equal(self.max, other.max))

    def __hash__(self) -> int:
        return hash(((self.min + 0.0).tobytes(), (self.max + 0.0).tobytes()))  # (+ 0.0: -0.0 hashes as 0.0)

    def __reduce__(self):  # pickled and copied through the constructor: the copy's arrays are frozen too
        return (AABB, (self.min, self.max))

    @staticmethod
    def empty() -> AABB:
        return AABB(np.full(3, np.inf), np.full(3, -np.inf))

    @staticmethod
    def from_points(points: np.ndarray | Sequence[Sequence[float]]) -> AABB:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            return AABB.empty()
        return AABB(pts.min(axis=0), pts.max(axis=0))

    @property
    def is_empty(self) -> bool:
        return bool(np.any(self.min > self.max))

    @property
    def center(self) -> np.ndarray:
        return (self.min + self.max) / 2.0

    @property
    def size(self) -> np.ndarray:
        return np.maximum(self.max - self.min, 0.0)

    @property
    def diagonal(self) -> float:
        return 0.0 if self.is_empty else float(np.linalg.norm(self.size))

    def corners(self) -> np.ndarray:
        """The 8 corners, shape (8, 3)."""
        lo, hi = self.min, self.max
        idx = np.array([[i >> 0 & 1, i >> 1 & 1, i >> 2 & 1] for i in range(8)], dtype=bool)
        return np.where(idx, hi, lo)

    def union(self, other: AABB) -> AABB:
        return AABB(np.minimum(self.min, other.min), np.maximum(self.max, other.max))

    def transformed(self, matrix: np.ndarray) -> AABB:
        """The AABB of this box's corners after a 4x4 affine transform."""
        if self.is_empty:
            return self
        c = self.corners() @ np.asarray(matrix, np.float64)[:3, :3].T + np.asarray(matrix)[:3, 3]
        return AABB(c.min(axis=0), c.max(axis=0))
