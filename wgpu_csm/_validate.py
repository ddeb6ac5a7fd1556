"""Argument checks shared by the camera, lights, materials, renderer, batch renderer, camera sets and CLI (no
wgpu imports).

Each check raises an error naming the parameter and its valid range, and returns the value in the form the caller
stores. One limit, one message, one place: the CLI's option parsers call these too. A value of the wrong *type*
(``None``, a string where a number belongs, a float where a bool belongs) raises ``WrongTypeError``: a
``TypeError`` that is also a ``ValueError``, so ``except ValueError`` callers (the CLI, the batch renderer) report
it as a bad input instead of crashing, and ``except TypeError`` callers see the truth.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["MAX_SIZE", "MAX_ACCUMULATE", "MAX_RGB", "shown", "check_size", "check_accumulation", "check_rgb",
           "check_count", "WrongTypeError", "real", "boolean", "vector"]

MAX_SIZE = 8192  # pixels per side of a render target
MAX_ACCUMULATE = 1024  # sub-frames averaged by ``accumulate``
# Colours (background, ambient) at most this, as light.MAX_COLOR: the shading is float32, and a value past its
# range (3.4e38) is inf on the GPU (an inf radiance, or a NaN where it meets a zero).
MAX_RGB = 1e6


def shown(value, limit: int = 80) -> str:
    """``repr(value)`` for an error message, cut to ``limit`` characters (a 400-digit integer, a long list); an int
    too long for Python to print (over 4300 digits) is described instead."""
    try:
        text = repr(value)
    except ValueError:  # int -> str conversion limit
        return f"an integer of more than 4300 digits ({type(value).__name__})"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_int(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, np.integer))


def check_size(width: int, height: int) -> tuple[int, int]:
    """(width, height) as ints; ValueError unless each is an integer in [1, MAX_SIZE]."""
    for name, v in (("width", width), ("height", height)):
        if not _is_int(v) or not 1 <= v <= MAX_SIZE:
            raise ValueError(f"{name} must be an integer in [1, {MAX_SIZE}], got {v!r}")
    return int(width), int(height)


def check_accumulation(accumulate, seed) -> None:
    """ValueError unless accumulate is an integer in [1, 1024] and seed an integer in [0, 2**32 // accumulate - 1]:
    sub-frame i of seed s is frame seed * accumulate + i of the shaders' 32-bit frame index, so a larger seed
    would repeat a smaller one's image (2**53, 2**64 and 0 gave the same bytes)."""
    if not _is_int(accumulate) or not 1 <= accumulate <= MAX_ACCUMULATE:
        raise ValueError(f"accumulate must be an integer in [1, {MAX_ACCUMULATE}], got {shown(accumulate)}")
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {shown(seed)}")
    top = 2**32 // int(accumulate) - 1
    if seed > top:
        raise ValueError(f"seed must be an integer in [0, {top}] with accumulate={int(accumulate)} (seed x accumulate "
                         f"indexes the 2**32 sub-frame patterns), got {shown(seed)}")


def check_rgb(value, name: str) -> np.ndarray:
    """A colour as a float64 array of 3 finite values in [0, MAX_RGB], or 4 with an alpha in [0, 1]; ValueError
    naming ``name`` otherwise (an alpha of 2 was clamped to 1 in silence)."""
    want = f"{name} must be 3 finite values in [0, {MAX_RGB:g}] (or 4, the 4th an alpha in [0, 1])"
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{want}, got {shown(value)}")
    try:
        c = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{want}, got {shown(value)}") from None
    if c.shape not in ((3,), (4,)) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > MAX_RGB) \
            or (len(c) == 4 and c[3] > 1.0):
        raise ValueError(f"{want}, got {shown(value)}")
    return c


def check_count(n: int, name: str = "n") -> int:
    """``n`` as an int; ValueError unless it is an integer >= 1."""
    if not _is_int(n) or n < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {n!r}")
    return int(n)


# ---- typed, ranged scalars and vectors (camera, lights, materials) -----------------------------------------


class WrongTypeError(TypeError, ValueError):
    """An argument of the wrong type (also a ValueError: see the module docs)."""


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    return f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"


def real(value, name: str, lo: float | None = None, hi: float | None = None, *,
         lo_open: bool = False, hi_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float inside the range; bools, strings and None are rejected (WrongTypeError)."""
    rng = _range_text(lo, hi, lo_open, hi_open) + (f" {unit}" if unit else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise WrongTypeError(f"{name} must be a finite number in {rng}, got {shown(value)} ({type(value).__name__})")
    try:
        v = float(value)
    except (OverflowError, ValueError):  # a huge int
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number in {rng}, got {shown(value)}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ValueError(f"{name} must be in {rng}, got {shown(value)}")
    if hi is not None and (v >= hi if hi_open else v > hi):
        raise ValueError(f"{name} must be in {rng}, got {shown(value)}")
    return v


def boolean(value, name: str) -> bool:
    """Only ``True``/``False`` (or a numpy bool): ``bool("no")`` is True, so strings and numbers are refused."""
    if not isinstance(value, (bool, np.bool_)):
        raise WrongTypeError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


def vector(value, name: str, sizes: tuple[int, ...] = (3,), lo: float | None = None,
           hi: float | None = None, what: str = "numbers") -> np.ndarray:
    """``value`` as a float64 vector of one of ``sizes`` finite entries, each in [lo, hi] when given."""
    count = " or ".join(str(s) for s in sizes)
    rng = "" if lo is None and hi is None else f" in {_range_text(lo, hi, False, False)}"
    want = f"{name} must be {count} finite {what}{rng}"
    if isinstance(value, (str, bytes)) or value is None or isinstance(value, (bool, np.bool_)):
        raise WrongTypeError(f"{want}, got {shown(value)}")
    try:
        arr = np.asarray(value)
        if arr.dtype == object or arr.dtype.kind in "USVbcmM":  # strings, bools, complex, dates: not numbers
            raise TypeError(arr.dtype)
        arr = arr.astype(np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise WrongTypeError(f"{want}, got {shown(value)}") from None
    if arr.shape not in [(s,) for s in sizes]:
        raise ValueError(f"{want}, got {arr.size} values: {shown(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{want}, got {shown(value)}")
    if (lo is not None and np.any(arr < lo)) or (hi is not None and np.any(arr > hi)):
        raise ValueError(f"{want}, got {shown(value)}")
    return arr
