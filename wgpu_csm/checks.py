"""Input checks shared by the camera, lights and materials (pure Python + numpy, no wgpu).

Every check raises an error whose message starts with the parameter's name and states what is valid. A value of
the wrong *type* (``None``, a string where a number belongs, a float where a bool belongs) raises
``WrongTypeError``: a ``TypeError`` that is also a ``ValueError``, so ``except ValueError`` callers (the CLI, the
batch renderer) report it as a bad input instead of crashing, and ``except TypeError`` callers see the truth.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["WrongTypeError", "real", "boolean", "vector"]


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
        raise WrongTypeError(f"{name} must be a finite number in {rng}, got {value!r} ({type(value).__name__})")
    try:
        v = float(value)
    except (OverflowError, ValueError):  # a huge int
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number in {rng}, got {value!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ValueError(f"{name} must be in {rng}, got {value!r}")
    if hi is not None and (v >= hi if hi_open else v > hi):
        raise ValueError(f"{name} must be in {rng}, got {value!r}")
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
        raise WrongTypeError(f"{want}, got {value!r}")
    try:
        arr = np.asarray(value)
        if arr.dtype == object or arr.dtype.kind in "USVbcmM":  # strings, bools, complex, dates: not numbers
            raise TypeError(arr.dtype)
        arr = arr.astype(np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise WrongTypeError(f"{want}, got {value!r}") from None
    if arr.shape not in [(s,) for s in sizes]:
        raise ValueError(f"{want}, got {arr.size} values: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{want}, got {value!r}")
    if (lo is not None and np.any(arr < lo)) or (hi is not None and np.any(arr > hi)):
        raise ValueError(f"{want}, got {value!r}")
    return arr
