"""Image-quality settings of a frame: anti-aliasing, environment, tone map, dither (pure, no wgpu).

``Imaging`` is the part of a ``ViewPlan`` the forward pass, the environment pass and the accumulation read:
MSAA sample count, this sub-frame's sub-pixel jitter, the environment (and the sky's sun for this frame),
whether the background shows it, the tone map and the dither. The ``check_*`` helpers validate the Renderer's
arguments with errors that name the parameter and its range. See docs/design.md, "Anti-aliasing" and "Lighting".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import real
from .environment import Environment

__all__ = ["Imaging", "TONEMAPS", "MSAA_COUNTS", "subpixel_offsets", "check_msaa", "check_tonemap",
           "check_exposure_ev", "check_environment", "NO_IMAGING"]

TONEMAPS = {"aces": 0, "agx": 1, "linear": 2}  # -> ImagingParams.tonemap (tonemap.wgsl)
MSAA_COUNTS = (1, 4)  # the sample counts WebGPU guarantees for every colour format
EV_RANGE = (-24.0, 24.0)


@dataclass(frozen=True)
class Imaging:
    msaa: int = 1
    jitter: tuple[float, float] = (0.0, 0.0)  # this sub-frame's offset of the image, in pixels (colour only)
    environment: Environment | None = None  # None: the hemisphere ambient
    sun_direction: tuple[float, float, float] | None = None  # a following sky's sun (direction of travel)
    sun_intensity: float = 3.0  # a sky's scale: the primary light's intensity
    sun_color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # the sky's sun disc colour (the light's)
    show_environment: bool = False  # the background shows the environment, not the flat colour
    tonemap: str = "aces"
    dither: bool = False

    @property
    def split_data_pass(self) -> bool:
        """Colour and data targets need separate passes (multisampled or jittered colour; exact data)."""
        return self.msaa > 1 or self.jitter != (0.0, 0.0)


NO_IMAGING = Imaging()


def subpixel_offsets(n: int, seed: int) -> np.ndarray:
    """(n, 2) pixel offsets in [-0.5, 0.5): the Halton (2, 3) sequence, turned by a seed-derived
    Cranley-Patterson rotation (so each seed is its own low-discrepancy set, and seed 0 starts near the centre)."""

    def radical_inverse(i: np.ndarray, base: int) -> np.ndarray:
        f, r = np.ones_like(i, dtype=np.float64), np.zeros_like(i, dtype=np.float64)
        i = i.copy()
        while np.any(i > 0):
            f /= base
            r += f * (i % base)
            i //= base
        return r

    i = np.arange(n, dtype=np.int64)
    pts = np.stack([radical_inverse(i, 2), radical_inverse(i, 3)], axis=1)
    shift = np.array([(seed * 0.7548776662466927) % 1.0, (seed * 0.5698402909980532) % 1.0])
    return (pts + 0.5 + shift) % 1.0 - 0.5


def check_msaa(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) not in MSAA_COUNTS:
        raise ValueError(f"msaa must be 1 (off) or 4 (4x multisampling), got {value!r}")
    return int(value)


def check_tonemap(value) -> str:
    if not isinstance(value, str) or value not in TONEMAPS:
        raise ValueError(f"tonemap must be one of {list(TONEMAPS)}, got {value!r}")
    return value


def check_exposure_ev(value) -> float:
    return real(value, "exposure_ev", *EV_RANGE, unit="stops")


def check_environment(value) -> Environment | None:
    """An Environment, 'sky' (``Environment.sky()``), 'hemisphere' or None (the hemisphere ambient)."""
    if value is None or (isinstance(value, str) and value == "hemisphere"):
        return None
    if isinstance(value, str) and value == "sky":
        return Environment.sky()
    if isinstance(value, Environment):
        return value
    raise TypeError(f"environment must be a wgpu_csm.Environment, 'sky', 'hemisphere' or None, got {value!r}")
