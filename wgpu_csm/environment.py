"""Environment lighting: what surrounds the scene, as equirectangular radiance (pure numpy, no wgpu).

Three kinds (docs/design.md, "Lighting"):

- ``Environment.uniform(rgb)``: the same radiance from every direction (the furnace test's white sky).
- ``Environment.sky(...)``: an analytic clear daylight sky (Preetham, Shirley and Smits 1999: the Perez
  luminance distribution with turbidity-dependent coefficients, zenith luminance and chromaticity) over a
  diffuse ground. By default its sun follows the frame's primary light (the first shadow-casting light, else
  the first light), so a sun sweep gives a matching sky; its brightness is scaled so that the light's
  ``intensity`` is the direct sun's illuminance at that elevation (Kasten's clear-sky beam attenuation).
  The sun itself is not in the lighting map (the DirectionalLight is the sun, with its shadows); the background
  draws its disc.
- ``Environment.load(path)`` / ``Environment.from_equirect(array)``: an equirectangular HDR map (Radiance
  ``.hdr`` through imagecodecs, OpenEXR ``.exr`` through OpenEXR). ``extract_sun=True`` finds the map's
  brightest region and gives it back as ``env.sun``, a DirectionalLight of the same direction and
  illuminance, and removes it from the map used for lighting (the background still shows it), so the sun's
  light comes once, with shadows.

Directions: right-handed, Y up. Column ``u`` of a map is longitude ``atan2(x, -z)``, 0 (the image centre) along
-Z (where a camera with yaw 0 looks), increasing toward +X; row 0 is straight up. ``rotation`` turns the
environment about +Y (radians, positive turns -Z toward +X... as yaw does for the camera).

The renderer turns an environment into GPU data once (radiance cube, a GGX-prefiltered cube with one roughness
per mip, 9 spherical-harmonic irradiance coefficients): see ``passes/environment_pass.py``.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence

import numpy as np

from ._validate import boolean, real, vector
from .light import MAX_INTENSITY, DirectionalLight

__all__ = ["Environment", "equirect_directions", "direction_to_equirect", "SUN_ANGULAR_DIAMETER"]

SUN_ANGULAR_DIAMETER = 0.00925  # radians, the sun's disc (0.53 degrees)
SKY_MAP_SIZE = (128, 256)  # (rows, columns) of the generated sky: it is smooth
_DEFAULT_SUN = (-0.3535533905932738, -0.7071067811865476, -0.6123724356957945)  # 45 degrees up, ahead-left


def _rgb(value, name: str) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value, value)
    return vector(value, name, (3,), lo=0.0, what="values >= 0 (linear RGB)")


def equirect_directions(rows: int, cols: int) -> np.ndarray:
    """(rows, cols, 3) unit directions of the texel centres of an equirectangular map (unrotated)."""
    theta = (np.arange(rows) + 0.5) / rows * math.pi  # from +Y down
    phi = ((np.arange(cols) + 0.5) / cols - 0.5) * 2.0 * math.pi  # 0 along -Z, toward +X
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(np.broadcast_arrays(st * np.sin(phi)[None], ct, -st * np.cos(phi)[None]), axis=-1)


def direction_to_equirect(d) -> tuple[float, float]:
    """(u, v) in [0, 1) of a direction in an unrotated map (u across, v down)."""
    d = np.asarray(d, np.float64)
    d = d / np.linalg.norm(d)
    u = math.atan2(d[0], -d[2]) / (2 * math.pi) + 0.5
    v = math.acos(max(-1.0, min(1.0, d[1]))) / math.pi
    return u % 1.0, v


def _texel_solid_angle(rows: int, cols: int) -> np.ndarray:
    theta0 = np.arange(rows) / rows * math.pi
    band = np.cos(theta0) - np.cos(theta0 + math.pi / rows)  # exact solid angle of a row / (2 pi)
    return np.repeat((band * 2 * math.pi / cols)[:, None], cols, axis=1)


def _rotate_y(d: np.ndarray, angle: float) -> np.ndarray:
    """Directions turned by ``angle`` about +Y (the environment's rotation applied to map directions)."""
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([c * x - s * z, y, s * x + c * z], axis=-1)


def _luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb[..., 0] * 0.2126 + rgb[..., 1] * 0.7152 + rgb[..., 2] * 0.0722


# ---- Preetham sky ------------------------------------------------------------------------------------------

_XYZ_TO_SRGB = np.array([[3.2404542, -1.5371385, -0.4985314],
                         [-0.9692660, 1.8760108, 0.0415560],
                         [0.0556434, -0.2040259, 1.0572252]])


def _perez(cos_theta, gamma, coeffs):
    a, b, c, d, e = coeffs
    return (1.0 + a * np.exp(b / np.maximum(cos_theta, 0.01))) * (1.0 + c * np.exp(d * gamma) + e * np.cos(gamma) ** 2)


def _preetham_coefficients(t: float):
    y = (0.1787 * t - 1.4630, -0.3554 * t + 0.4275, -0.0227 * t + 5.3251, 0.1206 * t - 2.5771, -0.0670 * t + 0.3703)
    x = (-0.0193 * t - 0.2592, -0.0665 * t + 0.0008, -0.0004 * t + 0.2125, -0.0641 * t - 0.8989, -0.0033 * t + 0.0452)
    yy = (-0.0167 * t - 0.2608, -0.0950 * t + 0.0092, -0.0079 * t + 0.2102, -0.0441 * t - 1.6537, -0.0109 * t + 0.0529)
    return y, x, yy


def _zenith(t: float, theta_s: float) -> tuple[float, float, float]:
    """Zenith luminance (kcd/m^2) and chromaticity x, y of Preetham's model."""
    chi = (4.0 / 9.0 - t / 120.0) * (math.pi - 2.0 * theta_s)
    lum = (4.0453 * t - 4.9710) * math.tan(chi) - 0.2155 * t + 2.4192
    th = np.array([theta_s ** 3, theta_s ** 2, theta_s, 1.0])
    tt = np.array([t * t, t, 1.0])
    mx = np.array([[0.00166, -0.00375, 0.00209, 0.0], [-0.02903, 0.06377, -0.03202, 0.00394],
                   [0.11693, -0.21196, 0.06052, 0.25886]])
    my = np.array([[0.00275, -0.00610, 0.00317, 0.0], [-0.04214, 0.08970, -0.04153, 0.00516],
                   [0.15346, -0.26756, 0.06670, 0.26688]])
    return max(lum, 0.0), float(tt @ mx @ th), float(tt @ my @ th)


def sun_beam_illuminance(elevation: float, turbidity: float) -> float:
    """Direct-normal illuminance of the clear-sky sun in klx: 128 klx outside the atmosphere, attenuated by
    Kasten's Linke-turbidity formula with the Kasten-Young air mass (elevation clamped to >= 2 degrees)."""
    h = max(elevation, math.radians(2.0))
    m = 1.0 / (math.sin(h) + 0.50572 * (math.degrees(h) + 6.07995) ** -1.6364)
    delta_r = 1.0 / (6.6296 + 1.7513 * m - 0.1202 * m ** 2 + 0.0065 * m ** 3 - 0.00013 * m ** 4)
    return 128.0 * math.exp(-0.8662 * turbidity * m * delta_r)


def preetham_sky(directions: np.ndarray, to_sun: np.ndarray, turbidity: float) -> np.ndarray:
    """Linear sRGB sky radiance in kcd/m^2 (luminance units) toward ``directions`` (..., 3), for a sun toward
    ``to_sun`` (unit vector, elevation clamped to [2, 90] degrees). Directions below the horizon get the horizon's
    value (callers put the ground there)."""
    s = np.asarray(to_sun, np.float64)
    s = s / np.linalg.norm(s)
    min_up = math.sin(math.radians(2.0))
    if s[1] < min_up:
        flat = np.array([s[0], 0.0, s[2]])
        flat = flat / np.linalg.norm(flat) if np.linalg.norm(flat) > 1e-9 else np.array([0.0, 0.0, -1.0])
        s = flat * math.cos(math.asin(min_up)) + np.array([0.0, min_up, 0.0])
    theta_s = math.acos(min(1.0, s[1]))
    d = np.asarray(directions, np.float64)
    cos_theta = np.clip(d[..., 1], 0.0, 1.0)
    gamma = np.arccos(np.clip(d @ s, -1.0, 1.0))
    cy, cx, cyy = _preetham_coefficients(turbidity)
    zy, zx, zyy = _zenith(turbidity, theta_s)

    def channel(coeffs, zenith):
        return zenith * _perez(cos_theta, gamma, coeffs) / _perez(np.array(1.0), np.array(theta_s), coeffs)

    lum = channel(cy, zy)
    x = channel(cx, zx)
    y = np.maximum(channel(cyy, zyy), 1e-4)
    xyz = np.stack([x / y * lum, lum, (1.0 - x - y) / y * lum], axis=-1)
    return np.maximum(xyz @ _XYZ_TO_SRGB.T, 0.0)


# ---- the Environment ---------------------------------------------------------------------------------------


class Environment:
    """Light arriving from every direction around the scene; pass it as ``Renderer(environment=...)``.

    Make one with ``Environment.uniform``, ``Environment.sky``, ``Environment.load`` or
    ``Environment.from_equirect``; it is immutable (the renderer prefilters it once and keeps the result).
    ``intensity`` scales its radiance; ``rotation`` turns it about +Y (radians).
    """

    __slots__ = ("kind", "intensity", "rotation", "turbidity", "ground_albedo", "sun_disc", "specular_size",
                 "_map", "_lighting_map", "sun", "name", "_fixed_sun")

    def __init__(self, kind: str, *, intensity: float = 1.0, rotation: float = 0.0, turbidity: float = 2.5,
                 ground_albedo: float = 0.3, sun_disc: bool = True, specular_size: int = 64, equirect=None,
                 lighting=None, sun: DirectionalLight | None = None, name: str = "",
                 fixed_sun: np.ndarray | None = None) -> None:
        if kind not in ("uniform", "sky", "map"):
            raise ValueError(f"kind must be 'uniform', 'sky' or 'map', got {kind!r}")
        if isinstance(specular_size, bool) or specular_size not in (16, 32, 64, 128, 256, 512):
            raise ValueError(f"specular_size must be one of 16, 32, 64, 128, 256, 512, got {specular_size!r}")
        fields = {
            "kind": kind,
            "intensity": real(intensity, "intensity", 0.0, 1e6),
            "rotation": real(rotation, "rotation", -4 * math.pi, 4 * math.pi, unit="rad"),
            "turbidity": real(turbidity, "turbidity", 2.0, 10.0),
            "ground_albedo": real(ground_albedo, "ground_albedo", 0.0, 1.0),
            "sun_disc": boolean(sun_disc, "sun_disc"),
            "specular_size": int(specular_size),
            "_map": equirect,
            "_lighting_map": lighting if lighting is not None else equirect,
            "sun": sun,
            "name": name,
            "_fixed_sun": fixed_sun,
        }
        for key, value in fields.items():
            object.__setattr__(self, key, value)

    def __setattr__(self, name, value):
        raise AttributeError("an Environment is immutable; make a new one (Environment.sky(...), ...)")

    def __repr__(self) -> str:
        extra = f", {self.name!r}" if self.name else ""
        return f"Environment.{self.kind}(intensity={self.intensity:g}{extra})"

    # ---- constructors ----

    @classmethod
    def uniform(cls, rgb: Sequence[float] = (1.0, 1.0, 1.0), *, intensity: float = 1.0) -> Environment:
        """The same radiance ``rgb`` (linear) from every direction."""
        c = _rgb(rgb, "rgb").astype(np.float32)
        return cls("uniform", intensity=intensity, specular_size=16, equirect=np.broadcast_to(c, (8, 16, 3)).copy(),
                   name="uniform")

    @classmethod
    def sky(cls, *, sun_direction: Sequence[float] | None = None, turbidity: float = 2.5,
            ground_albedo: float = 0.3, intensity: float = 1.0, sun_disc: bool = True) -> Environment:
        """A clear daylight sky (Preetham) over a diffuse ground of ``ground_albedo``.

        Args:
            sun_direction: the sun's direction of travel (as a DirectionalLight's); None (the default) follows the
                frame's primary light, so the sky always agrees with the shadows.
            turbidity: haze, 2 (very clear) to 10 (hazy).
            ground_albedo: reflectance (0-1) of the ground below the horizon, lit by sun and sky.
            intensity: multiplies the sky (1 = physically scaled against the light's intensity).
            sun_disc: draw the sun's disc in the background (never in the lighting: the light is the sun).
        """
        fixed = None
        if sun_direction is not None:
            try:
                fixed = DirectionalLight(direction=sun_direction).direction
            except ValueError:
                raise ValueError(f"sun_direction must be None or 3 finite numbers, not all 0, got {sun_direction!r}"
                                 ) from None
        return cls("sky", intensity=intensity, turbidity=turbidity, ground_albedo=ground_albedo, sun_disc=sun_disc,
                   specular_size=64, name="sky", fixed_sun=fixed)

    @classmethod
    def from_equirect(cls, radiance, *, intensity: float = 1.0, rotation: float = 0.0, extract_sun: bool = False,
                      sun_cone: float = math.radians(6.0), specular_size: int = 256, name: str = "") -> Environment:
        """An environment from an equirectangular (rows, 2 * rows, 3 or 4) linear-radiance array (row 0 up).

        ``extract_sun=True`` gives the brightest region back as ``env.sun`` (a DirectionalLight with the region's
        direction, colour and illuminance, times ``intensity``) and lights with the map less that region, which
        the background still shows. ``sun_cone`` (radians, 0.5-30 degrees) bounds the region around the peak.
        """
        a = np.asarray(radiance)
        if a.dtype.kind not in "fiu":  # complex, bool, strings, objects: not radiance (complex lost its part)
            raise ValueError(f"radiance must be a real-valued array (float or integer), got dtype {a.dtype}")
        if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 2 or a.shape[1] < 4:
            raise ValueError(f"radiance must be an (H, W, 3 or 4) equirectangular array with H >= 2 and W >= 4, "
                             f"got shape {a.shape}")
        if a.shape[1] != 2 * a.shape[0]:
            _warn_caller(f"radiance is {a.shape[1]} x {a.shape[0]}, not 2:1: an equirectangular map spans 360 x 180 "
                         "degrees, so this one is stretched over the sphere")
        a = np.ascontiguousarray(a[..., :3], dtype=np.float32)
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError("radiance must hold finite values >= 0 (linear radiance)")
        extract_sun = boolean(extract_sun, "extract_sun")
        cone = real(sun_cone, "sun_cone", math.radians(0.5), math.radians(30.0), unit="rad")
        intensity_v = real(intensity, "intensity", 0.0, 1e6)
        rotation_v = real(rotation, "rotation", -4 * math.pi, 4 * math.pi, unit="rad")
        lighting, sun = a, None
        if extract_sun:
            lighting, direction, illuminance = _extract_sun(a, cone)
            direction = _rotate_y(direction, rotation_v)
            lum = float(_luminance(illuminance))
            if not lum > 0:
                _warn_caller("extract_sun: the map has no region 4x brighter than its surroundings (a uniform or "
                             "black map): env.sun is None and the whole map lights the scene")
            elif lum * intensity_v > MAX_INTENSITY:
                raise ValueError(f"extract_sun: the map's sun has an illuminance of {lum:.4g} (x intensity "
                                 f"{intensity_v:g}), more than a DirectionalLight's {MAX_INTENSITY:g}: pass intensity "
                                 f"<= {MAX_INTENSITY / lum:.4g} or scale the map's radiance down")
            else:
                sun = DirectionalLight(direction=-direction, color=illuminance / lum, intensity=lum * intensity_v)
        return cls("map", intensity=intensity_v, rotation=rotation_v, specular_size=specular_size, equirect=a,
                   lighting=lighting, sun=sun, name=name)

    @classmethod
    def load(cls, path: str | os.PathLike, *, intensity: float = 1.0, rotation: float = 0.0,
             extract_sun: bool = False, sun_cone: float = math.radians(6.0), specular_size: int = 256) -> Environment:
        """An equirectangular ``.hdr`` (Radiance RGBE, read by imagecodecs) or ``.exr`` (read by OpenEXR) map;
        see ``from_equirect`` for the options. Needs the ``environment`` extra (pip install wgpu-csm[environment])."""
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"environment map not found: {path}")
        ext = os.path.splitext(path)[1].lower()
        if ext in (".hdr", ".pic", ".rgbe"):
            try:
                import imagecodecs
            except ImportError:
                raise ImportError("reading .hdr needs imagecodecs: pip install 'wgpu-csm[environment]'") from None
            with open(path, "rb") as f:
                data = imagecodecs.rgbe_decode(f.read())
        elif ext == ".exr":
            try:
                import OpenEXR
            except ImportError:
                raise ImportError("reading .exr needs OpenEXR: pip install 'wgpu-csm[environment]'") from None
            with OpenEXR.File(path) as f:
                channels = f.channels()
                if "RGB" in channels:
                    data = channels["RGB"].pixels
                elif "RGBA" in channels:
                    data = channels["RGBA"].pixels
                elif all(k in channels for k in "RGB"):
                    data = np.stack([channels[k].pixels for k in "RGB"], axis=-1)
                else:
                    raise ValueError(f"{path}: no R, G, B channels (has {sorted(channels)})")
        else:
            raise ValueError(f"environment maps must be .hdr or .exr files, got {path!r}")
        return cls.from_equirect(np.asarray(data, np.float32), intensity=intensity, rotation=rotation,
                                 extract_sun=extract_sun, sun_cone=sun_cone, specular_size=specular_size,
                                 name=os.path.basename(path))

    # ---- what the renderer reads ----

    def follows_light(self) -> bool:
        """True for a sky whose sun is the frame's primary light."""
        return self.kind == "sky" and self._fixed_sun is None

    def sky_sun(self, lights: Sequence[DirectionalLight]) -> np.ndarray:
        """The sky's sun direction of travel for a frame with these lights (sky only)."""
        if self._fixed_sun is not None:
            return self._fixed_sun.copy()
        primary = primary_light(lights)
        return primary.direction if primary is not None else np.array(_DEFAULT_SUN)

    def sky_scale(self, lights: Sequence[DirectionalLight]) -> float:
        """The sky's multiplier for a frame: the primary light's intensity (3.0 without one)."""
        primary = primary_light(lights)
        return float(primary.intensity) if primary is not None else 3.0

    def lighting_map(self, sun_direction=None) -> np.ndarray:
        """The (H, W, 3) float32 map the lighting is computed from (unrotated, before ``intensity``). A sky's is
        for a light of intensity 1 travelling along ``sun_direction``."""
        if self.kind != "sky":
            return self._lighting_map
        return _sky_map(np.asarray(sun_direction, np.float64), self.turbidity, self.ground_albedo)

    def background_map(self, sun_direction=None) -> np.ndarray:
        """The map the background shows (the unmodified map: with its sun, if one was extracted)."""
        if self.kind != "sky":
            return self._map
        return self.lighting_map(sun_direction)

    def radiance(self, directions, sun_direction=None) -> np.ndarray:
        """Lighting radiance (times ``intensity``, rotation applied) toward world ``directions`` (..., 3),
        nearest texel: for tests and tools."""
        m = self.lighting_map(sun_direction if sun_direction is not None else self.sky_sun(()))
        d = _rotate_y(np.asarray(directions, np.float64), -self.rotation)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        u = (np.arctan2(d[..., 0], -d[..., 2]) / (2 * math.pi) + 0.5) % 1.0
        v = np.arccos(np.clip(d[..., 1], -1, 1)) / math.pi
        rows, cols = m.shape[:2]
        r = np.clip((v * rows).astype(int), 0, rows - 1)
        c = np.clip((u * cols).astype(int), 0, cols - 1)
        return m[r, c] * self.intensity

    def brightest_direction(self, sun_direction=None) -> np.ndarray:
        """World direction (toward it) of the brightest texel of the lighting map."""
        m = self.lighting_map(sun_direction if sun_direction is not None else self.sky_sun(()))
        r, c = np.unravel_index(np.argmax(_luminance(m)), m.shape[:2])
        return _rotate_y(equirect_directions(*m.shape[:2])[r, c], self.rotation)


def primary_light(lights: Sequence[DirectionalLight]) -> DirectionalLight | None:
    """The light a sky follows: the first shadow-casting light, else the first light, else None."""
    lights = list(lights)
    for light in lights:
        if light.cast_shadows:
            return light
    return lights[0] if lights else None


def _sky_map(travel: np.ndarray, turbidity: float, ground_albedo: float) -> np.ndarray:
    """Equirectangular sky for a sun travelling along ``travel`` of direct-normal illuminance 1: Preetham's sky
    in units of the sun's beam illuminance, the ground below the horizon a Lambertian reflector of sun and sky."""
    rows, cols = SKY_MAP_SIZE
    dirs = equirect_directions(rows, cols)
    to_sun = -travel / np.linalg.norm(travel)
    elevation = math.asin(max(-1.0, min(1.0, to_sun[1])))
    sky = preetham_sky(dirs, to_sun, turbidity) / sun_beam_illuminance(elevation, turbidity)
    up = dirs[..., 1] > 0
    omega = _texel_solid_angle(rows, cols)
    sky_irradiance = np.tensordot(np.where(up, omega * dirs[..., 1], 0.0), sky, axes=([0, 1], [0, 1]))
    ground = ground_albedo * (sky_irradiance + max(to_sun[1], 0.0)) / math.pi
    return np.where(up[..., None], sky, ground[None, None, :]).astype(np.float32)


def _warn_caller(message: str) -> None:
    """A UserWarning attributed to the first caller outside this module (from_equirect directly, or through load)."""
    import sys

    level, frame = 2, sys._getframe(1)
    while frame is not None and frame.f_code.co_filename == __file__:
        frame, level = frame.f_back, level + 1
    warnings.warn(message, stacklevel=level)


def _extract_sun(m: np.ndarray, cone: float):
    """(map with the sun region replaced by its surroundings, unit direction toward the sun, illuminance rgb)."""
    rows, cols = m.shape[:2]
    dirs = equirect_directions(rows, cols)
    omega = _texel_solid_angle(rows, cols)
    lum = _luminance(m)
    peak = dirs[np.unravel_index(np.argmax(lum), lum.shape)]
    cos_angle = dirs @ peak
    near = cos_angle >= math.cos(cone)
    ring = (cos_angle < math.cos(cone)) & (cos_angle >= math.cos(min(cone * 2.0, math.pi)))
    background = np.median(m[ring], axis=0) if np.any(ring) else np.zeros(3, np.float32)
    region = near & (lum > 4.0 * max(float(_luminance(background)), 1e-12))
    excess = np.maximum(m - background, 0.0) * region[..., None]
    illuminance = np.tensordot(omega, excess, axes=([0, 1], [0, 1]))
    weight = _luminance(excess) * omega
    direction = np.tensordot(weight, dirs, axes=([0, 1], [0, 1]))
    n = np.linalg.norm(direction)
    direction = direction / n if n > 0 else peak
    lighting = np.where(region[..., None], background.astype(np.float32), m).astype(np.float32)
    return lighting, direction, illuminance
