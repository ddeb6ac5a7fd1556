"""Argument checks shared by the renderer, the batch renderer, the camera sets and the CLI (no wgpu imports).

Each check raises ``ValueError`` naming the parameter and its valid range, and returns the value in the form
the caller stores. One limit, one message, one place: the CLI's option parsers call these too.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_SIZE", "MAX_ACCUMULATE", "check_size", "check_accumulation", "check_rgb", "check_count"]

MAX_SIZE = 8192  # pixels per side of a render target
MAX_ACCUMULATE = 1024  # sub-frames averaged by ``accumulate``


def _is_int(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, np.integer))


def check_size(width: int, height: int) -> tuple[int, int]:
    """(width, height) as ints; ValueError unless each is an integer in [1, MAX_SIZE]."""
    for name, v in (("width", width), ("height", height)):
        if not _is_int(v) or not 1 <= v <= MAX_SIZE:
            raise ValueError(f"{name} must be an integer in [1, {MAX_SIZE}], got {v!r}")
    return int(width), int(height)


def check_accumulation(accumulate, seed) -> None:
    """ValueError unless accumulate is an integer in [1, 1024] and seed an integer >= 0."""
    if not _is_int(accumulate) or not 1 <= accumulate <= MAX_ACCUMULATE:
        raise ValueError(f"accumulate must be an integer in [1, {MAX_ACCUMULATE}], got {accumulate!r}")
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")


def check_rgb(value, name: str) -> np.ndarray:
    """A colour as a float64 array of 3 (or 4) finite values >= 0; ValueError naming ``name`` otherwise."""
    try:
        c = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 (or 4) finite values >= 0, got {value!r}") from None
    if c.shape not in ((3,), (4,)) or not np.all(np.isfinite(c)) or np.any(c < 0):
        raise ValueError(f"{name} must be 3 (or 4) finite values >= 0, got {value!r}")
    return c


def check_count(n: int, name: str = "n") -> int:
    """``n`` as an int; ValueError unless it is an integer >= 1."""
    if not _is_int(n) or n < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {n!r}")
    return int(n)
