"""RenderSettings: a renderer's image settings (exposure, ambient, background, MSAA, environment, tone map,
dither), validated on assignment, and ``check_render_args``, the validation of ``Renderer.render``'s arguments
(no wgpu here)."""

from __future__ import annotations

import math

import numpy as np

from ._validate import boolean, check_accumulation, check_rgb, real
from .camera import Camera
from .environment import Environment, primary_light
from .imaging import EV_RANGE, Imaging, check_environment, check_exposure_ev, check_msaa, check_tonemap
from .layouts import DEBUG_MODE_CODES
from .light import DirectionalLight
from .outputs import OUTPUTS
from .scene import Scene
from .shadow import ShadowConfig

__all__ = ["RenderSettings", "check_render_args", "DEFAULT_BACKGROUND"]

DEFAULT_BACKGROUND = (0.32, 0.42, 0.58, 1.0)  # the flat background where no environment is shown


def _ambient_setting(name: str, side: str) -> property:
    """A hemisphere ambient radiance, checked on assignment as check_rgb's colour and kept as a read-only (3,)
    float64 array, as it always was (a 4th value, an alpha, is dropped); assigning NaN was accepted and made NaN
    pixels."""
    def get(self) -> np.ndarray:
        return getattr(self, "_" + name)

    def put(self, value) -> None:
        rgb = check_rgb(value, name)[:3].copy()
        rgb.setflags(write=False)
        setattr(self, "_" + name, rgb)

    return property(get, put, doc=f"Hemisphere ambient radiance from {side} (linear RGB), used when "
                                  "``environment`` is None.")


def _image_size(name: str) -> property:
    """A read-only image size: ``resize`` changes it, with the render targets (an assigned width was accepted, and
    the next frame failed in wgpu or came out at the wrong aspect)."""
    def get(self) -> int:
        return getattr(self, "_" + name)

    def refuse(self, value) -> None:
        raise AttributeError(f"{name} cannot be assigned (got {value!r}): use resize(width, height), which also "
                             "rebuilds the render targets")

    return property(get, refuse, doc=f"The image {name} in pixels (``resize`` changes it).")


class RenderSettings:
    """The image settings of a Renderer; each assignment is validated (ValueError naming the setting)."""

    # ---- properties ---------------------------------------------------------------------------------------

    width = _image_size("width")
    height = _image_size("height")

    @property
    def exposure(self) -> float:
        return self._exposure

    @exposure.setter
    def exposure(self, value: float) -> None:
        # The range of exposure_ev's stops (2**-24 to 2**24): past it the float32 shading overflows.
        self._exposure = real(value, "exposure", 2.0 ** EV_RANGE[0], 2.0 ** EV_RANGE[1])

    @property
    def exposure_ev(self) -> float:
        """Exposure in stops: ``exposure == 2 ** exposure_ev``."""
        return math.log2(self._exposure)

    @exposure_ev.setter
    def exposure_ev(self, value: float) -> None:
        self._exposure = 2.0 ** check_exposure_ev(value)

    @property
    def background(self):
        """"environment" or the flat linear RGBA background colour."""
        return "environment" if self._show_environment else self._background

    @background.setter
    def background(self, value) -> None:
        if isinstance(value, str):
            if value != "environment":
                raise ValueError("background must be 'environment' or 3 finite values in [0, 1e+06] (or 4, the 4th "
                                 f"an alpha in [0, 1]), got {value!r}")
            self._show_environment = True
            self._background = DEFAULT_BACKGROUND
            return
        bg = check_rgb(value, "background")
        self._background = tuple(float(v) for v in (bg if len(bg) == 4 else np.append(bg, 1.0)))
        self._show_environment = False

    ambient_sky = _ambient_setting("ambient_sky", "above")
    ambient_ground = _ambient_setting("ambient_ground", "below")

    @property
    def shadows(self) -> ShadowConfig | None:
        """The shadows a render uses when it names none: a ShadowConfig, or None (no shadows); assigning
        "default" gives ShadowConfig()."""
        return self._shadows

    @shadows.setter
    def shadows(self, value) -> None:
        self._shadows = default_shadows(value)

    @property
    def msaa(self) -> int:
        return self._msaa

    @msaa.setter
    def msaa(self, value: int) -> None:
        self._msaa = check_msaa(value)

    @property
    def environment(self) -> Environment | None:
        return self._environment

    @environment.setter
    def environment(self, value) -> None:
        self._environment = check_environment(value)

    @property
    def tonemap(self) -> str:
        return self._tonemap

    @tonemap.setter
    def tonemap(self, value: str) -> None:
        self._tonemap = check_tonemap(value)

    @property
    def dither(self) -> bool:
        return self._dither

    @dither.setter
    def dither(self, value: bool) -> None:
        self._dither = boolean(value, "dither")

    def imaging(self, lights) -> Imaging:
        """The imaging part of a frame's plan for these lights (the sky follows the primary light)."""
        env = self._environment
        sun, intensity, color = None, 3.0, (1.0, 1.0, 1.0)
        if env is not None and env.kind == "sky":
            sun = tuple(float(v) for v in np.round(env.sky_sun(lights), 6))
            intensity = env.sky_scale(lights)
            primary = primary_light(lights)
            if primary is not None:
                color = tuple(float(c) for c in primary.color)
        return Imaging(msaa=self._msaa, environment=env, sun_direction=sun, sun_intensity=intensity,
                       sun_color=color, show_environment=self._show_environment, tonemap=self._tonemap,
                       dither=self._dither)


def check_render_args(scene, camera, lights, config, outputs, debug_view, frame_index, accumulate, seed,
                      jitter_light, readback):
    """Validate Renderer.render's arguments; returns (lights as a list, outputs as a tuple, config)."""
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a wgpu_csm.Scene, got {type(scene).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a wgpu_csm.Camera, got {type(camera).__name__}")
    if isinstance(lights, DirectionalLight):
        lights = [lights]
    try:
        lights = list(lights)
    except TypeError:
        raise TypeError(f"lights must be a list of DirectionalLight, got {type(lights).__name__}") from None
    for i, light in enumerate(lights):
        if not isinstance(light, DirectionalLight):
            raise TypeError(f"lights[{i}] must be a wgpu_csm.DirectionalLight, got {type(light).__name__}")
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        outputs = tuple(dict.fromkeys(outputs))
    except TypeError:
        raise ValueError(f"outputs must be a non-empty subset of {tuple(OUTPUTS)}, got {outputs!r}") from None
    if not outputs or any(not isinstance(o, str) or o not in OUTPUTS for o in outputs):
        raise ValueError(f"outputs must be a non-empty subset of {tuple(OUTPUTS)}, got {outputs!r}")
    if not isinstance(debug_view, (str, type(None))) or debug_view not in DEBUG_MODE_CODES:
        valid = [k for k in DEBUG_MODE_CODES if k is not None]
        raise ValueError(f"debug_view must be None or one of {valid}, got {debug_view!r}")
    if frame_index is not None and (isinstance(frame_index, bool) or not isinstance(frame_index, (int, np.integer))
                                    or frame_index < 0):
        raise ValueError(f"frame_index must be None or an integer >= 0, got {frame_index!r}")
    if config is not None and not isinstance(config, ShadowConfig):
        raise TypeError(f"shadows must be a ShadowConfig, None or 'default', got {config!r}")
    check_accumulation(accumulate, seed)
    for name, flag in (("jitter_light", jitter_light), ("readback", readback)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {flag!r}")
    if accumulate > 1 and debug_view is not None:
        raise ValueError("debug_view works on single frames; use accumulate=1 with a debug_view")
    if accumulate > 1 and not readback:
        raise ValueError("readback=False works on single frames; use accumulate=1")
    return lights, outputs, config


def default_shadows(shadows) -> ShadowConfig | None:
    """Renderer(shadows=...): a ShadowConfig, None (no shadows unless a render asks) or "default" (ShadowConfig())."""
    is_default = isinstance(shadows, str) and shadows == "default"
    if not (is_default or shadows is None or isinstance(shadows, ShadowConfig)):
        raise TypeError(f"shadows must be a ShadowConfig, None (no shadows) or 'default', got {shadows!r} "
                        f"({type(shadows).__name__})")
    return ShadowConfig() if is_default else shadows
