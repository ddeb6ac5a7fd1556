"""Poisson-disk sample sets for PCSS (spec "Shadow Sampling and
Filtering"), generated reproducibly and uploaded once to a storage buffer.

The generator is the reference's dart throwing: ``random.Random(seed)``, candidates at angle U(0, 2 pi) and
radius sqrt(U(0, 1)) (uniform over the unit disc), accepted when at least 0.7 / sqrt(N) from every accepted
point, at most N * 1000 attempts. Seed 42 gives the 32-point blocker-search set and seed 43 the 49-point
filter set; the low and medium presets use their first 16 or 25 points. The filter set's first 16 are reordered so
that its first 8 are an evenly spread set of their own (``SMALL_FILTER_POINTS``), which PCSS uses alone for small
penumbrae.

The blocker search is shared by the four pixels of a 2 x 2 quad (shadow.wgsl, ``pcss_blocker_share``): each pixel
takes the two points nearest the centre and a quarter of the outer rings, so that the quad together takes the disk.
``BLOCKER_QUAD_TAPS`` says which.
"""

from __future__ import annotations

import itertools
import math
import random

import numpy as np

__all__ = ["poisson_disk", "quad_shares", "half_plane_discrepancy", "BLOCKER_SAMPLES", "FILTER_SAMPLES",
           "BLOCKER_QUAD_TAPS", "SMALL_FILTER_TAPS", "SMALL_FILTER_POINTS"]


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


def half_plane_discrepancy(points: np.ndarray, directions: int = 90) -> float:
    """The largest difference, over half-planes cutting the unit disc, between the share of ``points`` inside and the
    share of the disc's area inside: how far a straight shadow edge's coverage from these points can be off (a
    penumbra is locally such an edge). Half-planes x.u > t, for ``directions`` directions u and every t at which the
    count changes (either side of each point's projection)."""
    points = np.asarray(points, dtype=np.float64)
    k = len(points)
    angles = np.linspace(0.0, 2.0 * math.pi, directions, endpoint=False)
    proj = np.sort(points @ np.stack([np.cos(angles), np.sin(angles)]), axis=0)  # (k, directions), ascending
    t = np.clip(proj, -1.0, 1.0)
    area = (np.arccos(t) - t * np.sqrt(1.0 - t * t)) / math.pi  # disc area with x.u > t
    at_or_above = (k - np.arange(k))[:, None] / k
    return float(np.maximum(np.abs(area - at_or_above), np.abs(area - (at_or_above - 1.0 / k))).max())


# The small filter (shadow.wgsl, SMALL_FILTER_TAPS): PCSS filters a penumbra of at most 1.5 texels with the filter
# disk's first 8 points alone. Seed 43's first 8 points leave a quadrant empty (half-plane discrepancy 0.36); these 8
# of its first 16, the subset with the least discrepancy of all 12,870 (0.21: one point near the centre, seven
# around; tests/test_soft_shadows.py searches them again), come first instead. The first 16, 25 and 49 points stay
# the same sets, so the presets filter with the same disks.
SMALL_FILTER_TAPS = 8
SMALL_FILTER_POINTS = (0, 1, 2, 5, 9, 10, 13, 14)

BLOCKER_SAMPLES = poisson_disk(32, 42)
_FILTER_DISK = poisson_disk(49, 43)
FILTER_SAMPLES = _FILTER_DISK[[*SMALL_FILTER_POINTS, *(i for i in range(49) if i not in SMALL_FILTER_POINTS)]]


def quad_shares(points: np.ndarray) -> np.ndarray:
    """Deal 16 disc points out to the four pixels of a 2 x 2 quad, 4 each, so that every pixel reaches from the
    disc's centre to its rim and round it: (4, 4) indices into ``points``, row k the pixel's k-th tap, column j
    the pixel at place j of its quad (x + 2 y, x and y its column and row parity). The points are ranked by radius
    into four rings of 4, and each pixel takes one point of each ring: ring by ring, the way of dealing it (of the
    24) that leaves the pixels' directions most balanced (the longest of their mean unit vectors the shortest)."""
    points = np.asarray(points, dtype=np.float64)
    if points.shape != (16, 2):
        raise ValueError(f"points must be (16, 2), got {points.shape}")
    unit = points / np.maximum(np.hypot(points[:, 0], points[:, 1]), 1e-12)[:, None]
    by_radius = np.argsort(np.hypot(points[:, 0], points[:, 1]), kind="stable")
    taps = np.empty((4, 4), dtype=np.int64)
    pull = np.zeros((4, 2))  # per pixel: the sum of its points' unit vectors so far
    for k in range(4):
        ring = by_radius[4 * k:4 * k + 4]
        deal = min(itertools.permutations(ring), key=lambda d: np.hypot(*(pull + unit[list(d)]).T).max())
        taps[k] = deal
        pull += unit[list(deal)]
    return taps


# Tap k (row) of the quad's pixel j (column), as indices into BLOCKER_SAMPLES: rows 0-3 deal out the first 16 points
# (the low and medium presets), rows 4-7 the other 16 (high). shadow.wgsl has every pixel take the two points of row
# 0 (the innermost ring) nearest the centre itself (a pixel in a thin caster's shadow finds its blockers there),
# deals out rows 1-7, and takes the ring's other two only where it searches per pixel.
BLOCKER_QUAD_TAPS = np.concatenate([quad_shares(BLOCKER_SAMPLES[:16]), 16 + quad_shares(BLOCKER_SAMPLES[16:])])
