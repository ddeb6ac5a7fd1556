"""Poisson-disk sample sets for PCSS (spec "Shadow Sampling and
Filtering"), generated reproducibly and uploaded once to a storage buffer.

The generator is the reference's dart throwing: ``random.Random(seed)``, candidates at angle U(0, 2 pi) and
radius sqrt(U(0, 1)) (uniform over the unit disc), accepted when at least 0.7 / sqrt(N) from every accepted
point, at most N * 1000 attempts. Seed 42 gives the 32-point blocker-search set and seed 43 the 49-point
filter set; the low and medium presets use their first 16 or 25 points.
"""

from __future__ import annotations

import math
import random

import numpy as np

__all__ = ["poisson_disk", "BLOCKER_SAMPLES", "FILTER_SAMPLES"]


def poisson_disk(n: int, seed: int, min_dist_factor: float = 0.7) -> np.ndarray:
    """``n`` points in the unit disc, pairwise at least ``min_dist_factor / sqrt(n)`` apart; (n, 2) float64."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    rng = random.Random(seed)
    min_dist = min_dist_factor / math.sqrt(n)
    points: list[tuple[float, float]] = []
    attempts = 0
    while len(points) < n and attempts < n * 1000:
        attempts += 1
        angle = rng.uniform(0.0, 2.0 * math.pi)
        radius = math.sqrt(rng.uniform(0.0, 1.0))
        p = (radius * math.cos(angle), radius * math.sin(angle))
        if all((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 >= min_dist * min_dist for q in points):
            points.append(p)
    if len(points) < n:
        raise RuntimeError(f"could not place {n} points at distance {min_dist:.3f} (seed {seed})")
    return np.array(points)


BLOCKER_SAMPLES = poisson_disk(32, 42)
FILTER_SAMPLES = poisson_disk(49, 43)
