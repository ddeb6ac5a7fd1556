"""Cascaded shadow map configuration and cascade math (spec "Cascade Computation" and "Configuration Parameters").

Pure numpy: this module never imports wgpu. ``compute_shadow_cascades`` follows himalaya's
``compute_shadow_cascades()`` step by step (PSSM splits, light view, tight XY fit, Z extended to the scene,
reverse-Z orthographic projection, texel snapping) with one change: the light view is the light's rotation about
the world origin rather than centred on each slice, and the boxes lie on a grid (``BOX_GRID_BITS``), so that a
small camera move leaves most cascades' matrices the same bit for bit and the shadow pass keeps their maps. It
adds options:

- ``fit="stable"``: a fixed-size square from the slice's bounding sphere, so camera rotation changes neither
  a cascade's texel size nor its grid alignment (no shimmer under rotation either);
- ``clip_to_scene`` (tight fit): the XY box is intersected with the light-space footprint of the light's
  casters (grown by the filter's reach), so a cascade never spends texels where no shadow can fall: beyond the
  scene (long streets, far cascades over a small model) or over a ground no caster stands over (a fence near the
  camera on a large terrain keeps its texels whatever the terrain's size);
- ``fit="depth"`` (opt-in): the GPU fits the cascades to the surfaces the camera sees (``shadow_fit.py``,
  ``wgsl/depth_fit.wgsl``); here it is the tight, clipped fit that the GPU starts from and keeps for an empty view.
"""

from __future__ import annotations

import enum
import math
import warnings
from dataclasses import dataclass, field, fields

import numpy as np

from ._validate import WrongTypeError, shown, vector
from .bounds import AABB

__all__ = [
    "ShadowMode",
    "PcssQuality",
    "CascadeFit",
    "ShadowConfig",
    "ShadowCascades",
    "compute_shadow_cascades",
    "pssm_splits",
    "light_basis",
    "light_rotation",
    "cascade_light_space",
    "select_cascade",
    "distance_fade",
    "frustum_planes",
    "aabbs_outside_planes",
    "ShadowFrame",
    "plan_shadows",
    "shadow_slots",
    "bias_clamp_exponent",
    "planes_casting_nothing",
    "caster_planes",
    "slice_planes",
    "shadow_volume_boxes",
    "cascade_depth_ranges",
    "slices_with_receivers",
    "MAX_CASCADES",
    "MAX_SHADOW_LIGHTS",
]

MAX_CASCADES = 4
MAX_SHADOW_LIGHTS = 4
DEFAULT_MAX_DISTANCE = 100.0
# forward.wgsl's EDGE_ON_N_DOT_L: a surface whose N.L is at most this is unlit (visibility 0), whatever the maps say.
EDGE_ON_N_DOT_L = 1e-4


class ShadowMode(str, enum.Enum):
    """Shadow filtering: one comparison tap, a (2r+1)^2 PCF grid, or PCSS (soft, contact-hardening)."""

    HARD = "hard"
    PCF = "pcf"
    PCSS = "pcss"


class PcssQuality(str, enum.Enum):
    """PCSS sample-count preset: blocker-search + filter samples = 16+16 / 16+25 / 32+49. The blocker search's
    samples are shared by each 2 x 2 quad of pixels (5 or 9 taps a pixel, shadow.wgsl); the filter's are per pixel,
    8 of them where the filter radius is at most 1.5 texels (poisson.SMALL_FILTER_TAPS)."""

    LOW = "low"
    MEDIUM = "medium"
    HIGH = "high"


class CascadeFit(str, enum.Enum):
    """How a cascade's orthographic box is fitted to its slice of the view frustum."""

    TIGHT = "tight"
    STABLE = "stable"
    DEPTH = "depth"


class CasterCull(str, enum.Enum):
    """Face culling of shadow casters.

    'auto' (default): back faces are culled for closed, consistently wound meshes (exact: light meets a front
    face of a closed surface first) and kept for open ones, so every surface blocks light as it does for a ray
    tracer. 'none': never cull. 'material': cull back faces unless the material is double-sided (the reference
    renderer's rule; open single-sided surfaces facing away from the light then cast nothing).
    """

    AUTO = "auto"
    NONE = "none"
    MATERIAL = "material"


def _enum(cls):
    def check(name, v):
        try:
            return cls(v.value if isinstance(v, enum.Enum) else v)
        except ValueError:
            choices = ", ".join(repr(m.value) for m in cls)
            raise ValueError(f"{name} must be one of {choices}, got {v!r}") from None

    return check


def _number(lo, hi, *, integer=False, lo_open=False, allow_none=False):
    def check(name, v):
        if v is None and allow_none:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a number in {_range_text(lo, hi, lo_open)}, got {shown(v)}")
        try:
            f = float(v)
        except OverflowError:  # an int past float's range: out of every field's range
            raise ValueError(f"{name} must be in {_range_text(lo, hi, lo_open)}, got {shown(v)}") from None
        # Finite first: int(inf) is an OverflowError and int(nan) a ValueError that names no field.
        if not math.isfinite(f):
            raise ValueError(f"{name} must be a finite number in {_range_text(lo, hi, lo_open)}, got {v!r}")
        if integer and f != int(v):
            raise ValueError(f"{name} must be an integer in {_range_text(lo, hi, lo_open)}, got {v!r}")
        x = int(v) if integer else f
        bad_lo = x <= lo if lo_open else x < lo
        if bad_lo or x > hi:
            raise ValueError(f"{name} must be in {_range_text(lo, hi, lo_open)}, got {shown(v)}")
        return x

    return check


def _range_text(lo, hi, lo_open):
    return f"{'(' if lo_open else '['}{lo}, {hi}]"


def _resolution(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 512 or v > 4096 or v & (v - 1):
        raise ValueError(f"{name} must be a power of two in [512, 4096], got {v!r}")
    return int(v)


def _bool(name, v):
    if not isinstance(v, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {v!r}")
    return bool(v)


_VALIDATORS = {
    "cascade_count": _number(1, MAX_CASCADES, integer=True),
    "split_lambda": _number(0.0, 1.0),
    "max_distance": _number(0.0, 1e7, lo_open=True, allow_none=True),
    "resolution": _resolution,
    "pcf_radius": _number(0, 5, integer=True),
    "shadow_mode": _enum(ShadowMode),
    "slope_bias": _number(0.0, 10.0),
    "normal_offset": _number(0.0, 5.0),
    "blend_width": _number(0.0, 0.5),
    "distance_fade_width": _number(0.0, 1.0),
    "light_angular_diameter": _number(0.0, 0.2, lo_open=True),
    "pcss_quality": _enum(PcssQuality),
    "fit": _enum(CascadeFit),
    "clip_to_scene": _bool,
    "caster_cull": _enum(CasterCull),
    "receiver_plane_bias": _bool,
    "pcss_blocker_early_out": _bool,
    "contact_shadows": _bool,
    "contact_steps": _number(2, 64, integer=True),
    "contact_distance": _number(0.0, 10.0, lo_open=True),
    "contact_thickness": _number(0.0, 1.0, lo_open=True),
}


@dataclass
class ShadowConfig:
    """Cascaded shadow settings, validated on construction and on every assignment.

    A bad value raises ``ValueError`` naming the field and its valid range, and leaves the config unchanged.

    Attributes:
        cascade_count: number of cascades, 1-4.
        split_lambda: PSSM blend, 0 = linear splits, 1 = logarithmic.
        max_distance: shadow coverage in metres of view depth; ``None`` = 1.5 x the scene's diagonal
            (100 m for an empty or zero-size scene), and no farther than the scene reaches in the view (the
            farthest view depth of its box, over 1 - distance_fade_width so that no point of it fades; rounded up
            to a step of 2**(1/4), so the splits hold while the camera moves); always capped by the camera's far
            plane.
        resolution: shadow map size per cascade layer, a power of two in [512, 4096].
        pcf_radius: PCF kernel radius r: a (2r+1)^2 grid of bilinear 2x2 taps, each texel compared with the
            receiver plane at that texel, 0-5.
        shadow_mode: 'hard', 'pcf' or 'pcss' (``ShadowMode``).
        slope_bias: slope-scaled depth bias of the caster pass, in the rasterizer's slope units, 0-10.
        normal_offset: receiver offset in cascade texels, 0-5 (default 0.5), applied as the light-depth part of
            a normal offset (d / N.L along the light). The reference's 1.0 is not needed here: the per-texel
            receiver plane removes planar acne, so the offset only covers curvature and depth precision; 0.5
            measured best on the stress scenes (mean IoU 0.9885 vs 0.9868 at 1.0).
        blend_width: fraction of each split distance over which a cascade blends into the next, 0-0.5.
        distance_fade_width: fraction of max_distance over which shadows fade out, 0-1.
        light_angular_diameter: angular size of the light in radians for PCSS, (0, 0.2]; the sun is 0.00925.
        pcss_quality: 'low', 'medium' or 'high' (``PcssQuality``).
        fit: 'tight' (default: the spec's fit of each frustum slice), 'depth' (splits and boxes fitted on the GPU
            to what the camera sees, docs/design.md "Depth fit") or 'stable' (rotation-invariant, see module docs).
        clip_to_scene: with the tight fit (and the depth fit's fallback), clip each cascade's XY box to the
            scene's light-space box and, in the renderer, to the light-space footprint of what casts a shadow
            under the light, grown by the filter's reach (``caster_footprint``): a receiver outside it has no
            caster between it and the light. (PCSS keeps its texels no smaller than the widest penumbra its
            cascade can show needs: from the highest caster over the cascade to the bottom of its slice.)
        caster_cull: 'auto' (default), 'none' or 'material' (``CasterCull``).
        receiver_plane_bias: compare each shadow texel with the receiver's plane at that texel (default on);
            off compares every texel with the receiver's own depth, as plain PCF does.
        pcss_blocker_early_out: PCSS returns 'fully shadowed' when every texel its pixel quad's blocker search
            read is a blocker.
        contact_shadows: screen-space contact shadows for the primary shadow-casting light (depth prepass +
            ray march), multiplied into its light; off by default. They do not change ``visibility``, which is
            the cascaded maps' answer; the mask is the 'contact' output.
        contact_steps: ray-march steps, 2-64.
        contact_distance: ray length in metres, (0, 10].
        contact_thickness: minimum occluder thickness tolerance in metres, (0, 1].
    """

    cascade_count: int = 4
    split_lambda: float = 0.75
    max_distance: float | None = None
    resolution: int = 2048
    pcf_radius: int = 1
    shadow_mode: ShadowMode = ShadowMode.PCF
    slope_bias: float = 1.5
    normal_offset: float = 0.5
    blend_width: float = 0.1
    distance_fade_width: float = 0.1
    light_angular_diameter: float = 0.00925
    pcss_quality: PcssQuality = PcssQuality.MEDIUM
    fit: CascadeFit = CascadeFit.TIGHT
    clip_to_scene: bool = True
    caster_cull: CasterCull = CasterCull.AUTO
    receiver_plane_bias: bool = True
    pcss_blocker_early_out: bool = True
    contact_shadows: bool = False
    contact_steps: int = 16
    contact_distance: float = 0.5
    contact_thickness: float = 0.01
    _version: int = field(default=0, init=False, repr=False, compare=False)

    def __setattr__(self, name: str, value) -> None:
        if name == "_version":
            object.__setattr__(self, name, value)
            return
        check = _VALIDATORS.get(name)
        if check is None:
            valid = ", ".join(_VALIDATORS)
            raise AttributeError(f"ShadowConfig has no field {name!r}; fields are: {valid}")
        object.__setattr__(self, name, check(name, value))
        object.__setattr__(self, "_version", getattr(self, "_version", 0) + 1)

    @property
    def version(self) -> int:
        """Counts assignments to fields, so caches keyed on a config see in-place edits."""
        return self._version

    def replace(self, **changes) -> ShadowConfig:
        """A validated copy with some fields changed."""
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        values.update(changes)
        return ShadowConfig(**values)

    def effective_max_distance(self, scene_aabb: AABB | None, camera_far: float, camera=None) -> float:
        """max_distance, or when unset 1.5 x the scene diagonal, no farther than the scene reaches in ``camera``'s
        view (``view_reach``); capped by the camera's far plane."""
        md = self.max_distance
        if md is None:
            diag = 0.0 if scene_aabb is None else scene_aabb.diagonal
            # Any scene with a size sets the distance (a micrometre scene gets micrometres); only a point or an
            # empty scene falls back to the default.
            sized = diag > 0.0 and math.isfinite(diag)
            md = 1.5 * diag if sized else DEFAULT_MAX_DISTANCE
            if camera is not None and sized:
                md = view_reach(camera, scene_aabb, self.distance_fade_width, md)
        return min(md, camera_far)

    @property
    def pcss_samples(self) -> tuple[int, int]:
        """(blocker-search samples, filter samples) for pcss_quality."""
        return {PcssQuality.LOW: (16, 16), PcssQuality.MEDIUM: (16, 25), PcssQuality.HIGH: (32, 49)}[
            self.pcss_quality
        ]

    @classmethod
    def field_range(cls, name: str) -> dict:
        """What field ``name`` accepts, read from its validator (the one source for UIs and docs):
        ``{"kind": "int" | "float", "min", "max", "min_open", "optional"}``, ``{"kind": "choice", "choices"}``
        or ``{"kind": "bool"}``."""
        check = _VALIDATORS.get(name)
        if check is None:
            raise ValueError(f"ShadowConfig has no field {name!r}; fields are: {', '.join(_VALIDATORS)}")
        if check is _bool:
            return {"kind": "bool"}
        if check is _resolution:
            choices = []
            for k in range(16):
                try:
                    choices.append(check(name, 1 << k))
                except ValueError:
                    pass
            return {"kind": "choice", "choices": choices}
        env = dict(zip(check.__code__.co_freevars, (c.cell_contents for c in check.__closure__ or ()), strict=True))
        if "cls" in env:
            return {"kind": "choice", "choices": [m.value for m in env["cls"]]}
        return {"kind": "int" if env["integer"] else "float", "min": env["lo"], "max": env["hi"],
                "min_open": env["lo_open"], "optional": env["allow_none"]}


@dataclass(frozen=True)
class ShadowCascades:
    """Per-cascade results for one light (arrays have one entry per active cascade)."""

    count: int
    max_distance: float
    near: np.ndarray  # (n,) near boundary of each slice (planar view depth)
    splits: np.ndarray  # (n,) far boundary of each slice; splits[-1] == max_distance
    view: np.ndarray  # (n, 4, 4) light view: the light's rotation about the world origin (the same for every cascade)
    projection: np.ndarray  # (n, 4, 4) reverse-Z orthographic, texel-snapped translation folded into view_proj
    view_proj: np.ndarray  # (n, 4, 4) snapped light view-projection (world -> NDC, depth 1 nearest the light)
    width_x: np.ndarray  # (n,) light-space extent in metres along light_right
    width_y: np.ndarray  # (n,) ... along light_up
    depth_range: np.ndarray  # (n,) metres between depth 1 and depth 0
    texel_world_size: np.ndarray  # (n,) max(width_x, width_y) / resolution
    light_size_uv: np.ndarray  # (n,) 2 tan(theta/2) / width_x (PCSS)
    pcss_scale: np.ndarray  # (n,) depth_range * 2 tan(theta/2) / width_x (PCSS, NDC depth -> U penumbra)
    uv_scale_y: np.ndarray  # (n,) width_x / width_y


def pssm_splits(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """Far boundary of each cascade: lambda * C_log + (1 - lambda) * C_lin, i = 1..count (PSSM's practical split
    scheme)."""
    t = np.arange(1, count + 1, dtype=np.float64) / count
    c_log = near * (far / near) ** t
    c_lin = near + (far - near) * t
    return lam * c_log + (1.0 - lam) * c_lin


def light_basis(light_dir) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, dir) for a light travelling along ``light_dir``; +X is the reference when nearly vertical."""
    d = np.asarray(light_dir, dtype=np.float64).reshape(3)
    n = np.linalg.norm(d)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"light_dir must be a finite non-zero vector, got {light_dir!r}")
    d = d / n
    ref = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.999 else np.array([1.0, 0.0, 0.0])
    r = np.cross(d, ref)
    r /= np.linalg.norm(r)
    u = np.cross(r, d)
    return r, u, d


def light_rotation(light_dir) -> np.ndarray:
    """(3, 3) rows: the light's right, up and toward-the-light axes (light_basis): the rotation of every cascade
    view of the light (compute_shadow_cascades, the depth fit); light space is right-handed, +z toward the light."""
    key = np.asarray(light_dir, np.float64).tobytes()
    rot = _ROTATIONS.get(key)
    if rot is None:  # light_basis is ~20 numpy calls: the same light is planned again every frame
        right, up, d = light_basis(light_dir)
        rot = np.stack([right, up, -d])
        rot.setflags(write=False)
        if len(_ROTATIONS) >= 64:
            _ROTATIONS.clear()
        _ROTATIONS[key] = rot
    return rot.view()  # a view of a read-only array cannot be made writeable: the kept one stays as it is


_ROTATIONS: dict[bytes, np.ndarray] = {}  # light_rotation's results (read-only) by the direction's bytes


def cascade_light_space(view_proj: np.ndarray, rotation: np.ndarray,
                        tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """A light's layer matrices ``view_proj`` (L, 4, 4) in light space: with ``q = rotation @ p``, ndc x is
    ``xy[0:2] . q.xy + offset[0]``, y is ``xy[2:4] . q.xy + offset[1]`` and z is ``offset[2] * q.z + offset[3]``;
    returns (xy, offset), each (L, 4).

    Raises ValueError naming the layer when a matrix has no such form within ``tol`` (relative to its rows'
    lengths): its depth row not along the light, its x or y row leaving the light's plane, x and y rows that are
    not orthogonal (the receiver plane of shadow.wgsl assumes they are), or a projective last row."""
    m = np.asarray(view_proj, np.float64)
    a = m[:, :3, :3] @ np.asarray(rotation, np.float64).T  # rows of each layer in light-space coordinates
    row_length = np.linalg.norm(m[:, :3, :3], axis=2)  # (L, 3)
    off_axis = np.abs(np.stack([a[:, 0, 2], a[:, 1, 2], a[:, 2, 0], a[:, 2, 1]], axis=1)) / row_length[:, [0, 1, 2, 2]]
    skew = np.abs(np.einsum("li,li->l", a[:, 0, :2], a[:, 1, :2])) / (row_length[:, 0] * row_length[:, 1])
    projective = np.abs(m[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1)
    bad = (off_axis.max(axis=1) > tol) | (skew > tol) | (projective > tol)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValueError(f"layer {k}'s matrix has no light-space form: it does not share its light's rotation "
                         f"(off-axis {off_axis[k].max():.3g}, x/y skew {skew[k]:.3g}, last row deviates by "
                         f"{projective[k]:.3g}; tolerance {tol:g})")
    xy = np.stack([a[:, 0, 0], a[:, 0, 1], a[:, 1, 0], a[:, 1, 1]], axis=1)
    offset = np.stack([m[:, 0, 3], m[:, 1, 3], a[:, 2, 2], m[:, 2, 3]], axis=1)
    return xy, offset


# Corner signs of a slice, in _slice_corners' order: index = far * 4 + (sx > 0) * 2 + (sy > 0).
_CORNER_FAR = np.repeat([0.0, 1.0], 4)
_CORNER_SX = np.tile(np.repeat([-1.0, 1.0], 2), 2)
_CORNER_SY = np.tile([-1.0, 1.0], 4)


def _view_basis(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) of the camera, for the _slice_corners of one plan (each direction is a few numpy calls,
    so a Camera keeps them until it changes)."""
    basis = getattr(camera, "basis", None)
    if basis is not None:
        fwd, rgt, up = basis()
        return fwd, rgt, up
    return camera.forward(), camera.right(), camera.up()


def _slice_corners(camera, c_near: float, c_far: float, tan_half: float | None = None) -> np.ndarray:
    """(8, 3) world corners of the view frustum between planar depths c_near and c_far."""
    return _slices_corners(camera, [c_near], [c_far], tan_half)[0]


def _slices_corners(camera, c_near: np.ndarray, c_far: np.ndarray, tan_half: float | None = None) -> np.ndarray:
    """(n, 8, 3) world corners of n slices of the view frustum (planar depths c_near[i] .. c_far[i]), as
    _slice_corners gives each."""
    fwd, rgt, up = _view_basis(camera)
    dist = np.where(_CORNER_FAR[None, :] > 0, np.asarray(c_far, np.float64)[:, None],
                    np.asarray(c_near, np.float64)[:, None])[..., None]  # (n, 8, 1)
    h = dist * (math.tan(camera.fov / 2.0) if tan_half is None else tan_half)
    return (camera.position + fwd * dist + rgt * (_CORNER_SX[None, :, None] * h * camera.aspect)
            + up * (_CORNER_SY[None, :, None] * h))


def _check_cascade_args(camera, light_dir, config, scene_aabb) -> np.ndarray:
    """compute_shadow_cascades' public arguments, named when wrong (they failed deep inside with numpy's words);
    returns the light direction (a DirectionalLight stands for its own)."""
    from .camera import Camera
    from .light import DirectionalLight

    if not isinstance(camera, Camera):
        raise WrongTypeError(f"camera must be a wgpu_csm.Camera, got {shown(camera)} ({type(camera).__name__})")
    if isinstance(light_dir, DirectionalLight):
        light_dir = light_dir.direction
    d = vector(light_dir, "light_dir", what="numbers, not all zero (the light's direction of travel)")
    if not np.any(d):
        raise ValueError(f"light_dir must be 3 finite numbers, not all zero, got {shown(light_dir)}")
    if not isinstance(config, ShadowConfig):
        raise WrongTypeError(f"config must be a wgpu_csm.ShadowConfig, got {shown(config)} ({type(config).__name__})")
    if scene_aabb is not None and not isinstance(scene_aabb, AABB):
        raise WrongTypeError(f"scene_aabb must be a wgpu_csm.AABB or None, got {shown(scene_aabb)} "
                             f"({type(scene_aabb).__name__})")
    return d


def compute_shadow_cascades(
    camera,
    light_dir,
    config: ShadowConfig,
    scene_aabb: AABB | None,
    casters: tuple[np.ndarray, np.ndarray] | None = None,
    receivers: tuple[np.ndarray, np.ndarray] | None = None,
    cascade_casters: np.ndarray | None = None,
) -> ShadowCascades:
    """Cascade view-projections for one directional light (spec "Cascade Computation"; steps in docs/design.md).

    ``light_dir`` is the light's direction of travel (toward the scene). An empty or zero-size ``scene_aabb``
    is fine: the cascades then cover only the frustum slices. ``casters``: the world boxes (``lo``, ``hi``: (K, 3))
    of everything that can cast a shadow under this light, and ``cascade_casters`` (n, K) optionally which of them
    can shadow each cascade's slice (``plan.slice_caster_masks``); with ``clip_to_scene`` the tight fit then clips each
    cascade's XY box to their light-space footprint grown by the filter's reach (``caster_footprint``) instead of
    the scene's light-space box: a receiver outside it has no caster between it and the light. ``receivers``
    (with ``casters``): the world boxes of every instance; then each cascade's depth range reaches the casters
    and receivers in its XY column (``column_depths``) rather than the whole scene's light-space box, so a far
    object beside the scene (not between it and the light) does not stretch the maps' depth precision.
    """
    light_dir = _check_cascade_args(camera, light_dir, config, scene_aabb)
    n = config.cascade_count
    res = config.resolution
    near = camera.near
    shadow_far = max(config.effective_max_distance(scene_aabb, camera.far, camera), near * 1.001)
    splits = pssm_splits(near, shadow_far, n, config.split_lambda)
    nears = np.concatenate([[near], splits[:-1]])
    rot = light_rotation(light_dir)  # light view rotation rows

    scene_ok = scene_aabb is not None and not scene_aabb.is_empty
    scene_corners = scene_aabb.corners() if scene_ok else np.zeros((0, 3))
    k = 2.0 * math.tan(config.light_angular_diameter / 2.0)

    # Every cascade's light view is the light's rotation about the world origin, and its box lies in that fixed
    # light space, with edges on a grid of powers of two (_grid_box): a small move of the camera then leaves a
    # cascade's matrix the same bit for bit until an edge of its slice crosses a grid line, so the shadow pass
    # keeps that layer's map instead of drawing it again (passes/shadow_pass.py), and the map does not shimmer.
    # (All cascades at once, as (n, ...) arrays: this runs every frame of a moving camera.)
    view = np.eye(4)
    view[:3, :3] = rot
    # Cascade c > 0 also serves the blend band before its slice (select_cascade), so it is fitted from the band's
    # start: blend_cascade_shadow may then take the next map in the band without testing that it covers the point.
    fit_near = np.where(np.arange(n) > 0, nears * (1.0 - config.blend_width), nears)
    corners = _slices_corners(camera, fit_near, splits)  # (n, 8, 3)
    ls = corners @ rot.T
    ls_lo, ls_hi = ls.min(axis=1), ls.max(axis=1)  # (n, 3)
    if config.fit == CascadeFit.STABLE:
        # Bounding sphere of the slice: rotation-invariant radius, rounded up so float noise never changes it.
        # Quantum: 1/64 m, or 1/64 of the largest power of two <= radius when that is finer, so a micrometre
        # scene's cascade is not rounded up to centimetres (same result as before for r >= 1 m).
        center = corners.mean(axis=1)
        radius = np.max(np.linalg.norm(corners - center[:, None, :], axis=2), axis=1)
        quantum = np.minimum(1.0 / 64.0, 2.0 ** (np.floor(np.log2(radius)) - 6))
        radius = (np.ceil(radius / quantum) * quantum)[:, None]
        mid = np.array([rot[:2] @ c for c in center])  # (as a matrix product it rounds differently)
        lo_xy, hi_xy = mid - radius, mid + radius
    else:
        lo_xy, hi_xy = ls_lo[:, :2], ls_hi[:, :2]
    zmin, zmax = ls_lo[:, 2], ls_hi[:, 2]
    if scene_ok:
        ls_scene = scene_corners @ rot.T
        s_lo, s_hi = ls_scene.min(axis=0), ls_scene.max(axis=0)
        if config.fit != CascadeFit.STABLE and config.clip_to_scene:
            lo_xy, hi_xy = _clip_boxes(lo_xy, hi_xy, (s_lo[:2], s_hi[:2]))  # the scene's box
            if casters is not None:
                reach = filter_reach_texels(config)
                least = None
                if config.shadow_mode == ShadowMode.PCSS:
                    least = _pcss_least_width(rot, lo_xy, hi_xy, res, reach, k, casters, receivers, zmin, zmax,
                                              s_lo[2], s_hi[2])
                # First the footprint of all the light's casters, then, inside that box (so that no texel grows:
                # the slice tests behind cascade_casters took their margins from the first box's texels), each
                # cascade's own.
                lo_xy, hi_xy = _clip_boxes(lo_xy, hi_xy, _cascade_footprints(rot, casters, None, n, res, reach), least)
                if cascade_casters is not None:
                    lo_xy, hi_xy = _clip_boxes(lo_xy, hi_xy,
                                               _cascade_footprints(rot, casters, cascade_casters, n, res, reach), least)
        if casters is not None and receivers is not None:
            zmin, zmax = column_depths(rot, lo_xy, hi_xy, res, filter_reach_texels(config), casters, receivers,
                                       zmin, zmax, cascade_casters)
        else:
            zmin, zmax = np.minimum(zmin, s_lo[2]), np.maximum(zmax, s_hi[2])
    # Never a zero-size box (zero-size scene, degenerate slice): keep at least a millimetre, or 1e-3 of the slice's
    # own light-space size when that is smaller, so the floors scale with the scene (a micrometre scene's cascade
    # is not inflated to a millimetre and its shadows kept) and are unchanged at metre scale. (Below a millimetre a
    # power of two, so that it does not change as the slice moves: the matrices stay the same, see above.)
    floor = np.minimum(1e-3, 2.0 ** np.floor(np.log2(np.maximum(1e-3 * np.max(ls_hi - ls_lo, axis=1), 1e-300))))
    span = np.maximum(hi_xy - lo_xy, floor[:, None])
    mid = (hi_xy + lo_xy) / 2.0
    lo_xy, hi_xy = mid - span / 2.0, mid + span / 2.0
    thin = zmax - zmin < floor
    zmid = (zmax + zmin) / 2.0
    zmin, zmax = np.where(thin, zmid - floor / 2.0, zmin), np.where(thin, zmid + floor / 2.0, zmax)
    if config.fit != CascadeFit.STABLE:
        lo_xy, hi_xy = _grid_box(lo_xy, hi_xy)
    zmin, zmax = _round_out(zmin[:, None], zmax[:, None])
    zmin, zmax = zmin[:, 0], zmax[:, 0]
    # A little margin toward the light so casters exactly on the boundary are not clipped (0.1 mm, or a tenth of
    # the floor when that is smaller: relative for tiny scenes, as above).
    zmax = zmax + (1e-3 * (zmax - zmin) + np.minimum(1e-4, 0.1 * floor))
    wx_a, wy_a = hi_xy[:, 0] - lo_xy[:, 0], hi_xy[:, 1] - lo_xy[:, 1]
    dr_a = zmax - zmin
    projs = np.zeros((n, 4, 4))
    projs[:, 0, 0], projs[:, 0, 3] = 2.0 / wx_a, -(hi_xy[:, 0] + lo_xy[:, 0]) / wx_a
    projs[:, 1, 1], projs[:, 1, 3] = 2.0 / wy_a, -(hi_xy[:, 1] + lo_xy[:, 1]) / wy_a
    projs[:, 2, 2], projs[:, 2, 3] = 1.0 / dr_a, -zmin / dr_a
    projs[:, 3, 3] = 1.0
    vps = projs @ view
    # Texel snapping: put the world origin on a texel corner so translation moves the grid by whole texels (set, not
    # nudged, so the same box gives the same bits).
    half = res / 2.0
    vps[:, :2, 3] = np.round(vps[:, :2, 3] * half) / half
    return ShadowCascades(
        count=n,
        max_distance=float(shadow_far),
        near=nears,
        splits=splits,
        view=np.repeat(view[None], n, axis=0),
        projection=projs,
        view_proj=vps,
        width_x=wx_a,
        width_y=wy_a,
        depth_range=dr_a,
        texel_world_size=np.maximum(wx_a, wy_a) / res,
        # wx, wy >= the floor above (> 0): plain divisions, no absolute 1e-6 m clamp.
        light_size_uv=k / wx_a,
        pcss_scale=dr_a * k / wx_a,
        uv_scale_y=wx_a / wy_a,
    )


def view_reach(camera, scene_aabb: AABB, fade_width: float, full: float) -> float:
    """The default shadow range ``full`` (1.5 x the scene's diagonal), cut to reach the scene's farthest point in
    the view: the largest view depth of the scene box's corners, over 1 - fade_width (no point of the scene lies
    in the distance fade), rounded up to a step of 2**(1/4) below ``full`` (a camera moving a little keeps the same
    splits and its maps, and a scaled scene the same splits scaled). ``full`` when the box is empty or behind the
    camera. Beyond that depth no receiver is drawn, so the full range spent the cascades on empty view depth: a
    lattice 1.5 m from the camera on a 300 m ground with buildings 120 m away had its first slice 40 m deep and 3 %
    of its pixels wrong under a 2.5 degree sun, 0.59 % with the range cut here (benchmarks/shadow_accuracy.py's
    close-up)."""
    if scene_aabb is None or scene_aabb.is_empty or not full > 0.0 or not fade_width <= 0.95:
        return full  # (a fade over nearly the whole range would start inside the scene at any cut)
    corners = np.hstack([scene_aabb.corners(), np.ones((8, 1))])
    depth = float(np.max(-(corners @ np.asarray(camera.view, np.float64).T)[:, 2]))
    # (1 + 1e-6): the shaders compare the view depth with the range in float32; the farthest corner stays inside.
    need = depth * (1.0 + 1e-6) / (1.0 - float(fade_width))
    if not (need > 0.0 and math.isfinite(need)) or need >= full:
        return full
    return float(full * 2.0 ** (-math.floor(4.0 * math.log2(full / need)) / 4.0))


# The widest PCSS filter and blocker-search radius in texels (MAX_PENUMBRA_TEXELS in shadow.wgsl).
MAX_PENUMBRA_TEXELS = 64.0


def _pcss_least_width(rot, lo_xy, hi_xy, res, reach, k, casters, receivers, slice_zmin, slice_zmax, scene_zmin,
                      scene_zmax) -> np.ndarray:
    """Per cascade, the narrowest map (metres) whose MAX_PENUMBRA_TEXELS texels hold the widest penumbra PCSS can
    meet in it: the sun's 2 tan(theta/2) (``k``) times the depth D from the highest caster over the cascade's column
    (``top``) down to the lowest point its slice can show (``slice_zmin``: the slice's box holds the blend band).

    Conservative: a caster that can shadow a receiver the cascade serves lies in its final column, which the
    column of the boxes before the clip to the casters (``lo_xy``/``hi_xy``) holds, so no blocker is above ``top``,
    and no receiver is below ``slice_zmin``. A blocker h above a receiver reaches it from k h / 2 away and the
    filter's radius is half the penumbra, so both fit in the 64 texels when k D does. The shader's blocker search
    takes its radius from the final depth range's top, which can lie higher (the range is rounded out on a grid of
    its whole span, _round_out); its clamp to 64 texels then cuts only reach no blocker needs. 5 % more for the
    rounding of the boxes. (The scene's whole light depth, used before, gave the first cascade of a fence 1-4 m
    from the camera on a 400 m ground under a 10 degree sun a box 26 m wide against the casters' 4.3 m:
    docs/design.md.)"""
    top = np.maximum(slice_zmax, scene_zmax)
    if receivers is not None:
        _, top = column_depths(rot, lo_xy, hi_xy, res, reach, casters, receivers, slice_zmin, slice_zmax)
    depth = np.minimum(top, scene_zmax) - np.maximum(slice_zmin, scene_zmin)
    return 1.05 * res * k * np.maximum(depth, 0.0) / MAX_PENUMBRA_TEXELS


def filter_reach_texels(config: ShadowConfig) -> float:
    """How many texels from a receiver's own texel the filter may read (PCF's kernel or PCSS's widest search and
    filter, plus the bilinear quad and a texel of slack)."""
    return 2.0 + (MAX_PENUMBRA_TEXELS if config.shadow_mode == ShadowMode.PCSS else float(config.pcf_radius))


def caster_footprint(rot: np.ndarray, lo: np.ndarray, hi: np.ndarray, resolution: int,
                     reach_texels: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The light-space XY box (``rot``: the light's rotation rows) holding every caster box (world ``lo``/``hi``,
    (K, 3)), grown on each side by ``reach_texels`` texels of any map no larger than it: (lo, hi) of (2,), or None
    when there is no caster or the reach takes most of the map (then nothing is clipped).

    A shadow falls along the light's rays, which keep their light-space XY, so a receiver outside the casters' box
    has nothing between it and the light; the filter reads up to ``reach_texels`` texels around a receiver, so the
    map must reach that far past the casters to read them the same. A box of extent C + 2g has texels of
    (C + 2g) / resolution, and g = reach (C + 2g) / resolution gives g = reach C / (resolution - 2 reach); a map
    clipped smaller than that has smaller texels, so the margin holds for it as well."""
    if len(lo) == 0 or resolution <= 4.0 * reach_texels:
        return None
    b_lo, b_hi = _light_boxes(rot[:2], lo, hi)  # (K, 2): XY only
    f_lo, f_hi = b_lo.min(axis=0), b_hi.max(axis=0)
    # By the longer side's texels along both axes: PCSS's disk is round in world units (its V radius is scaled by
    # the map's aspect), so on a long, thin box its reach across is the long side's texels.
    grow = reach_texels * np.max(f_hi - f_lo) / (resolution - 2.0 * reach_texels)
    return f_lo - grow, f_hi + grow


def _caster_masks(casters, cascade_casters, n: int) -> np.ndarray:
    """(n, K): which of the caster boxes ``casters`` (lo, hi) serve each of n cascades (``cascade_casters`` (n, K),
    or every one for every cascade when None)."""
    k = len(casters[0])
    return np.ones((n, k), bool) if cascade_casters is None else np.asarray(cascade_casters, bool).reshape(n, k)


def _clip_boxes(lo_xy, hi_xy, bound, least=None):
    """The boxes (n, 2) intersected with ``bound`` ((lo, hi), each (2,) or (n, 2); None: unchanged); with ``least``
    (a side, or (n,) of them) grown about their middle to at least that side, never past the boxes given; a box
    the clip would empty is left as given."""
    if bound is None:
        return lo_xy, hi_xy
    c_lo, c_hi = np.maximum(lo_xy, bound[0]), np.minimum(hi_xy, bound[1])
    if least is not None:
        least = np.broadcast_to(np.asarray(least, np.float64), (len(lo_xy),))[:, None]
        mid, half = (c_lo + c_hi) / 2.0, np.maximum((c_hi - c_lo) / 2.0, least / 2.0)
        c_lo, c_hi = np.maximum(lo_xy, mid - half), np.minimum(hi_xy, mid + half)
    sees = np.all(c_hi > c_lo, axis=1)[:, None]
    return np.where(sees, c_lo, lo_xy), np.where(sees, c_hi, hi_xy)


def _cascade_footprints(rot, casters, cascade_casters, n: int, resolution: int, reach_texels: float):
    """Per cascade, ``caster_footprint`` of its casters (``_caster_masks``) as (lo, hi) of (n, 2), infinities where
    a cascade has none or the reach takes the map; None when no cascade has a footprint. ``casters`` may carry a
    third item, (lo, hi, owner): the boxes that stand for the casters in the footprint, each standing for caster
    ``owner`` (a ground that something pierces: the boxes it can shadow, plan.caster_boxes)."""
    lo, hi = np.asarray(casters[0], np.float64), np.asarray(casters[1], np.float64)
    masks = _caster_masks(casters, cascade_casters, n)
    if len(casters) > 2 and casters[2] is not None:
        lo, hi, owner = casters[2]
        masks = masks[:, owner]
    f_lo, f_hi = np.full((n, 2), -np.inf), np.full((n, 2), np.inf)
    rows = {}
    for c in range(n):
        key = masks[c].tobytes()  # cascades often share their casters
        if key not in rows:
            rows[key] = caster_footprint(rot, lo[masks[c]], hi[masks[c]], resolution, reach_texels)
        if rows[key] is not None:
            f_lo[c], f_hi[c] = rows[key]
    return None if np.all(np.isinf(f_lo)) else (f_lo, f_hi)


def _light_boxes(rot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Light-space boxes (K, R) holding the world boxes ``lo``/``hi`` (K, 3) under the rotation rows ``rot`` (R, 3)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    centre, half = (lo + hi) @ rot.T / 2.0, (hi - lo) @ np.abs(rot).T / 2.0
    return centre - half, centre + half


def column_depths(rot, lo_xy, hi_xy, resolution, reach_texels, casters, receivers, zmin, zmax, cascade_casters=None):
    """Per cascade (XY boxes ``lo_xy``/``hi_xy`` (n, 2) in light space, grown by ``reach_texels`` of their own
    texels): the depth range ``zmin``/``zmax`` (n,) of its slice extended toward the light to the casters (world
    boxes ``casters``; with ``cascade_casters`` (n, K), only each cascade's) and away
    from it to the receivers (``receivers``, every instance) whose light-space boxes reach into that column. A caster
    outside the column shadows no point of the map (shadows keep their light-space XY), and no receiver outside it
    is drawn from the map, so the rest of the scene needs no depth."""
    grow = reach_texels * np.max(hi_xy - lo_xy, axis=1, keepdims=True) / resolution  # as caster_footprint
    col_lo, col_hi = lo_xy - grow, hi_xy + grow  # (n, 2)
    n = len(lo_xy)
    out = []
    for boxes, pick, bound, z in ((casters, np.max, -np.inf, zmax), (receivers, np.min, np.inf, zmin)):
        lo, hi = boxes[0], boxes[1]
        if len(lo) == 0:
            out.append(z)
            continue
        b_lo, b_hi = _light_boxes(rot, lo, hi)
        inside = np.all((b_lo[None, :, :2] <= col_hi[:, None]) & (b_hi[None, :, :2] >= col_lo[:, None]), axis=2)
        if pick is np.max:
            inside &= _caster_masks(boxes, cascade_casters, n)
        edge = b_hi[:, 2] if pick is np.max else b_lo[:, 2]
        reach = pick(np.where(inside, edge[None, :], bound), axis=1)
        out.append(np.maximum(z, reach) if pick is np.max else np.minimum(z, reach))
    return out[1], out[0]


# A tight box lies on a grid of 2**-BOX_GRID_BITS of its size, rounded down to a power of two (_grid_box), and every
# box's depth range is rounded out to such a grid (_round_out): at most 2 / 64 of the box more along each axis
# (about 1.5 % on average), and a small camera move changes a cascade's matrix only when its slice crosses a grid
# line (a 10 m box: every 12.5 cm of an edge's travel).
BOX_GRID_BITS = 6


def _grid_quantum(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, 1) per box (rows of ``lo``/``hi``): 2**(floor(log2(its largest side)) - BOX_GRID_BITS), 0 if it has none."""
    span = np.max(hi - lo, axis=1, keepdims=True)
    return np.where(span > 0.0, 2.0 ** (np.floor(np.log2(np.where(span > 0.0, span, 1.0))) - BOX_GRID_BITS), 0.0)


def _round_out(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (rows of ``lo``/``hi``) rounded outward to multiples of their grid quantum."""
    q = _grid_quantum(lo, hi)
    ok = q > 0.0
    qs = np.where(ok, q, 1.0)
    return np.where(ok, np.floor(lo / qs) * qs, lo), np.where(ok, np.ceil(hi / qs) * qs, hi)


def _grid_box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (rows) holding ``lo`` .. ``hi`` whose corner lies on the grid and whose size is a whole number of quanta
    plus one, a function of the size alone: a translated slice gets a box of the same size (the same texels), and
    with the texel snapping its texel grid stays where it was in the world (no shimmer while the camera translates).
    (The snapping then moves the box by up to half a texel, as it did the ungridded box: tests allow that slack.)"""
    q = _grid_quantum(lo, hi)
    ok = q > 0.0
    qs = np.where(ok, q, 1.0)
    corner = np.floor(lo / qs) * qs
    return np.where(ok, corner, lo), np.where(ok, corner + (np.ceil((hi - lo) / qs) + 1.0) * qs, hi)


def select_cascade(view_depth, splits, count: int, blend_width: float) -> tuple[np.ndarray, np.ndarray]:
    """CPU mirror of WGSL ``select_cascade``: (cascade index, blend factor toward the next cascade).

    The index is the first i < count-1 with view_depth < splits[i], else count-1. In the band
    [splits[i] * (1 - blend_width), splits[i]) the blend ramps linearly 0 -> 1; the last cascade never blends.
    """
    d = np.asarray(view_depth, dtype=np.float64)
    s = np.asarray(splits, dtype=np.float64)[:count]
    idx = np.full(d.shape, count - 1, dtype=np.int64)
    for i in range(count - 2, -1, -1):
        idx = np.where(d < s[i], i, idx)
    blend = np.zeros(d.shape)
    if count > 1 and blend_width > 0:
        split = s[np.minimum(idx, count - 1)]
        start = split * (1.0 - blend_width)
        ramp = np.clip((d - start) / np.maximum(split - start, 1e-12), 0.0, 1.0)
        blend = np.where((idx < count - 1) & (d > start), ramp, 0.0)
    return idx, blend


def distance_fade(view_depth, max_distance: float, fade_width: float) -> np.ndarray:
    """1 - smoothstep(max_distance (1 - fade_width), max_distance, view_depth): 1 = full shadow strength."""
    d = np.asarray(view_depth, dtype=np.float64)
    e0 = max_distance * (1.0 - fade_width)
    t = np.clip((d - e0) / max(max_distance - e0, 1e-12), 0.0, 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


def frustum_planes(view_proj: np.ndarray) -> np.ndarray:
    """Gribb-Hartmann planes (6, 4) of a clip volume with z in [0, 1]; inside means n.p + d >= 0. For a stack of
    matrices (..., 4, 4), the planes of each (..., 6, 4)."""
    m = np.asarray(view_proj, dtype=np.float64)
    r0, r1, r2, r3 = m[..., 0, :], m[..., 1, :], m[..., 2, :], m[..., 3, :]
    return np.stack([r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2], axis=-2)


def aabbs_outside_planes(planes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For boxes (K, 3) lo/hi: True where a box lies fully outside any plane (p-vertex test)."""
    return np.any(box_plane_distances(planes, lo, hi) < 0, axis=1)


def box_plane_distances(planes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(K, P): the signed distance n.p + d of each box's (``lo``/``hi`` (K, 3)) corner farthest along each plane's
    normal (its p-vertex): below 0 where the whole box lies outside the plane. As two matrix products, the
    positive and negative parts of the normals against hi and lo (no (K, P, 3) temporaries: this runs every
    frame)."""
    planes = np.asarray(planes, np.float64)
    n = planes[:, :3]
    return (np.asarray(hi, np.float64) @ np.maximum(n, 0.0).T + np.asarray(lo, np.float64) @ np.minimum(n, 0.0).T
            + planes[:, 3])


# A slice's frustum is widened by this share of its half-extent before the receiver test: a sub-pixel jitter of the
# image (accumulation) shows a sliver beyond the unjittered frustum, and the test must stay conservative.
SLICE_TEST_MARGIN = 0.01


def cascade_depth_ranges(near: float, splits, blend_width: float) -> np.ndarray:
    """(n, 2) planar view depths whose pixels may read cascade c (``select_cascade``): from the previous split's
    blend band (``splits[c-1] * (1 - blend_width)``; the camera's near plane for c = 0) to ``splits[c]``."""
    s = np.asarray(splits, dtype=np.float64)
    starts = np.concatenate([[near], s[:-1] * (1.0 - blend_width)])
    return np.stack([starts, s], axis=1)


def slices_with_receivers(camera, depth_ranges: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n,) bool: whether any box (``lo``, ``hi``: (K, 3) world, the surfaces the camera draws) may hold a visible
    point whose view depth lies in each cascade's range (``cascade_depth_ranges``). A cascade that holds none
    serves no pixel: its map need not be drawn. Conservative (a separating-axis test on the box's axes and the
    slice frustum's six planes, the frustum widened by SLICE_TEST_MARGIN): False only where no pixel can read it."""
    if len(lo) == 0:
        return np.zeros(len(depth_ranges), dtype=bool)
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    pos = camera.position
    fwd, rgt, up = _view_basis(camera)
    axes = np.stack([rgt, up])  # frustum side planes through the eye
    tan_half = math.tan(camera.fov / 2.0) * (1.0 + SLICE_TEST_MARGIN)
    half = np.array([tan_half * camera.aspect, tan_half])
    side = [np.concatenate([fwd * half[i] - sign * axes[i], [0.0]]) for i in range(2) for sign in (-1.0, 1.0)]
    side = np.array([[*n[:3], -np.dot(n[:3], pos)] for n in side])  # n.p + d >= 0 inside, d through the eye
    apart_side = aabbs_outside_planes(side, lo, hi)  # (K,), the same for every slice
    # The depth planes of all slices at once: a box lies before slice c when the farthest point of it along fwd
    # is nearer than the slice's start, beyond it when its nearest point is farther than its end.
    ranges = np.asarray(depth_ranges, np.float64)
    eye = float(np.dot(fwd, pos))
    farthest = np.where(fwd >= 0, hi, lo) @ fwd - eye  # (K,) planar depths
    nearest = np.where(fwd >= 0, lo, hi) @ fwd - eye
    apart = apart_side[None, :] | (farthest[None, :] < ranges[:, :1]) | (nearest[None, :] > ranges[:, 1:])
    corners = _slices_corners(camera, ranges[:, 0], ranges[:, 1], tan_half)  # (n, 8, 3)
    c_lo, c_hi = corners.min(axis=1)[:, None, :], corners.max(axis=1)[:, None, :]
    boxed = np.any((lo[None] > c_hi) | (hi[None] < c_lo), axis=2)  # (n, K): apart on a world axis
    return ~np.all(apart | boxed, axis=1)


# ---- the shadow frame: everything the passes need about shadows for one view ------------------------------

# The caster slope-scaled depth bias is capped per cascade at this many texels' world size of depth. The
# reference caps it at 0.005 in NDC depth, which is 0.5 m for a 100 m deep cascade: enough peter-panning to lose
# the contact shadows of small features. Receivers at grazing angles get their margin from the receiver offset
# instead (an offset of d along the normal is d / (N.L) of light depth), so a small cap costs no acne.
SLOPE_BIAS_CLAMP_TEXELS = 2.0


def bias_clamp_exponent(texel_world_size: float, depth_range: float) -> int:
    """log2 of a cascade's depth-bias clamp (in NDC depth), rounded down to a power of two so that pipelines
    (which hold the clamp as fixed state) come from a small cache instead of being rebuilt as cascades move."""
    clamp = SLOPE_BIAS_CLAMP_TEXELS * texel_world_size / max(depth_range, 1e-9)
    return int(np.clip(np.floor(np.log2(max(clamp, 2.0**-40))), -40, -1))


@dataclass(frozen=True)
class ShadowFrame:
    """The shadows of one view: which lights get a shadow slot, their cascades, and the shadow-map layers.

    Layer ``slot * cascade_count + c`` of the shadow map holds cascade ``c`` of slot ``slot``; that one index
    addresses ``layer_view_proj``, the texture layers and the caster pass's views alike.
    """

    config: ShadowConfig
    slots: tuple[int, ...]  # light index of each shadow slot, at most MAX_SHADOW_LIGHTS
    cascades: tuple[ShadowCascades, ...]  # per slot
    directions: np.ndarray  # (slots, 3) each slot's light direction (toward the scene)
    layer_view_proj: np.ndarray  # (layers, 4, 4) world -> shadow NDC
    bias_clamp_exponents: tuple[int, ...]  # per layer, see bias_clamp_exponent
    # fit="depth": the GPU fit's inputs (shadow_fit.DepthFitPlan). The cascades above are then the tight fit the
    # GPU keeps when the view is empty; the GPU overwrites the uploaded matrices otherwise.
    depth_fit: object | None = None

    @property
    def cull_view_proj(self) -> np.ndarray:
        """(layers, 4, 4) boxes the casters of each layer are culled against: the layer matrices, or with the depth
        fit, boxes that hold every box the GPU can fit (docs/design.md, "Depth fit")."""
        return self.layer_view_proj if self.depth_fit is None else self.depth_fit.cull_view_proj

    @property
    def cascade_count(self) -> int:
        return self.config.cascade_count

    @property
    def layers(self) -> int:
        return len(self.slots) * self.config.cascade_count

    @property
    def shadow_mode(self) -> str:
        """The filter: 'hard', 'pcf' or 'pcss' (the forward pass's WGSL override SHADOW_FILTER)."""
        return self.config.shadow_mode.value


def shadow_slots(lights, warn: bool = False) -> tuple[int, ...]:
    """Indices of the lights that get a shadow slot: the first MAX_SHADOW_LIGHTS with cast_shadows. With ``warn``,
    more casters than that is a warning (the frame's plan asks; Python shows it once): the others light without
    shadows."""
    casting = tuple(i for i, light in enumerate(lights) if light.cast_shadows)
    if warn and len(casting) > MAX_SHADOW_LIGHTS:
        warnings.warn(f"{len(casting)} lights have cast_shadows=True; the first {MAX_SHADOW_LIGHTS} get shadows, "
                      f"lights {list(casting[MAX_SHADOW_LIGHTS:])} light the scene without them", stacklevel=2)
    return casting[:MAX_SHADOW_LIGHTS]


def plan_shadows(camera, lights, config: ShadowConfig | None, scene_aabb: AABB | None,
                 casters: list[tuple[np.ndarray, np.ndarray]] | None = None,
                 receivers: tuple[np.ndarray, np.ndarray] | None = None,
                 cascade_casters: list[np.ndarray] | None = None) -> ShadowFrame | None:
    """The shadow frame for a view, or None when nothing casts a shadow (no config, no shadow-casting light,
    or an empty scene). ``casters``: per shadow slot, the world boxes of what can cast a shadow under its light;
    ``receivers``: the world boxes of every instance; ``cascade_casters``: per slot, (cascades, K) which of its
    casters can shadow each cascade's slice (``compute_shadow_cascades``)."""
    if config is None or scene_aabb is None or scene_aabb.is_empty:
        return None
    slots = shadow_slots(lights)
    if not slots:
        return None
    cascades = tuple(compute_shadow_cascades(camera, lights[i].direction, config, scene_aabb,
                                             None if casters is None else casters[slot], receivers,
                                             None if cascade_casters is None else cascade_casters[slot])
                     for slot, i in enumerate(slots))
    directions = np.array([lights[i].direction for i in slots], dtype=np.float64)
    depth_fit = None
    if config.fit == CascadeFit.DEPTH:
        from .shadow_fit import plan_depth_fit  # shadow_fit builds on this module

        depth_fit = plan_depth_fit(camera, directions, config, scene_aabb, cascades[0].max_distance)
        exponents = (depth_fit.clamp_exponent,) * (len(slots) * config.cascade_count)
    else:
        exponents = tuple(
            bias_clamp_exponent(float(tw), float(dr))
            for sc in cascades for tw, dr in zip(sc.texel_world_size, sc.depth_range, strict=True)
        )
    return ShadowFrame(
        config=config,
        slots=slots,
        cascades=cascades,
        directions=directions,
        layer_view_proj=np.concatenate([sc.view_proj for sc in cascades]),
        bias_clamp_exponents=exponents,
        depth_fit=depth_fit,
    )


def planes_casting_nothing(points: np.ndarray, normals: np.ndarray, owners: np.ndarray, lo: np.ndarray,
                           hi: np.ndarray, light_dir, tol: float) -> np.ndarray:
    """For planar instances (world plane ``points`` / ``normals`` (P, 3), instance ids ``owners`` (P,)): True
    where the plane can shadow nothing under a light travelling along ``light_dir``, because every other
    instance's box (``lo``/``hi`` (K, 3)) lies on the light's side of it (within ``tol``).

    Exact: a point on the light's side (or on the plane) moves away from the plane toward the light, so its ray
    never meets it, and a plane never shadows itself. Such planes need not be drawn into the shadow maps; a
    ground under the objects standing on it is the usual case. A plane nearly parallel to the light is kept.
    """
    if len(points) == 0:
        return np.zeros(0, bool)
    facing, behind = planes_behind(points, normals, owners, lo, hi, light_dir, tol)
    return facing & ~np.any(behind, axis=1)


def planes_behind(points: np.ndarray, normals: np.ndarray, owners: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  light_dir, tol: float, others=None) -> tuple[np.ndarray, np.ndarray]:
    """For planar instances (as ``planes_casting_nothing``): (P,) whether each plane faces the light by more than
    EDGE_ON_N_DOT_L (lighting's own cut: a plane nearer the light's rays is unlit whatever its maps say, and one
    farther from them must not be drawn into them when it casts nothing, or it shadows itself), and (P, K) which
    other instance boxes reach behind it, away from the light, by more than ``tol``: the only places its shadow
    can fall. ``others``: the instance ids of the boxes given, where they are not all K instances in order."""
    to_light = -np.asarray(light_dir, np.float64)
    to_light = to_light / np.linalg.norm(to_light)
    n = np.asarray(normals, np.float64)
    facing = n @ to_light  # (P,)
    n = np.where(facing[:, None] < 0, -n, n)  # orient each normal toward the light
    # The corner of each box farthest behind each plane: per axis, lo where the normal is positive.
    low = np.where(n[:, None, :] >= 0, lo[None, :, :], hi[None, :, :])  # (P, K, 3)
    dist = np.einsum("pkj,pj->pk", low, n) - np.einsum("pj,pj->p", np.asarray(points, np.float64), n)[:, None]
    if others is None:
        dist[np.arange(len(owners)), owners] = np.inf  # not itself
    else:
        dist[np.asarray(owners)[:, None] == np.asarray(others)[None, :]] = np.inf
    return np.abs(facing) > EDGE_ON_N_DOT_L, dist < -tol


# Corner indices (see _slice_corners: index = far * 4 + (sx > 0) * 2 + (sy > 0)) of each face of a slice.
_SLICE_FACES = ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 4, 5), (2, 3, 6, 7), (0, 2, 4, 6), (1, 3, 5, 7))


def slice_planes(camera, cascades: ShadowCascades, light_dir, margin_texels: float,
                 blend_width: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per cascade, the inward planes (P, 4) of its slice's faces (n.p + d >= 0 inside) as (leaving, entering):
    the faces the light leaves the slice through (n.L <= 0 for the inward normal n) and those it enters through.
    Each face is pushed out by ``margin_texels`` of the cascade's texels (filter footprint), and the near face of
    cascade c > 0 lies at the start of the blend band that samples it; the side faces are widened by
    SLICE_TEST_MARGIN as in ``slices_with_receivers`` (a jittered sub-frame sees a sliver beyond them). (All
    cascades at once: this runs every frame of a moving camera.)"""
    to_scene = np.asarray(light_dir, np.float64)
    to_scene = to_scene / np.linalg.norm(to_scene)
    n_c = cascades.count
    near = np.asarray(cascades.near[:n_c], np.float64) * np.where(np.arange(n_c) > 0, 1.0 - blend_width, 1.0)
    corners = _slices_corners(camera, near, cascades.splits[:n_c],
                              math.tan(camera.fov / 2.0) * (1.0 + SLICE_TEST_MARGIN))  # (C, 8, 3)
    centre = corners.mean(axis=1, keepdims=True)
    faces = np.array(_SLICE_FACES)
    a, b, e = corners[:, faces[:, 0]], corners[:, faces[:, 1]], corners[:, faces[:, 2]]  # (C, 6, 3) each
    n = np.cross(b - a, e - a)
    length = np.linalg.norm(n, axis=2)
    keep = length >= 1e-12
    n = n / np.where(keep, length, 1.0)[..., None]
    n = np.where(((n * (centre - a)).sum(axis=2) < 0)[..., None], -n, n)  # inward
    margin = margin_texels * np.asarray(cascades.texel_world_size[:n_c], np.float64)[:, None]
    planes = np.concatenate([n, (margin - (n * a).sum(axis=2))[..., None]], axis=2)  # (C, 6, 4)
    leaving = n @ to_scene <= 0.0
    return [(planes[c][keep[c] & leaving[c]], planes[c][keep[c] & ~leaving[c]]) for c in range(n_c)]


def caster_planes(camera, cascades: ShadowCascades, light_dir, margin_texels: float,
                  blend_width: float) -> list[np.ndarray]:
    """Per cascade, planes (P, 4) that every caster able to shadow the cascade's slice is inside of
    (n.p + d >= 0): the slice faces that the light leaves through (``slice_planes``).

    A caster point x shadows a receiver y = x + t L (t > 0) of the slice; for a face with n.L <= 0 moving along
    L never re-enters it, so x must already be inside it. The cascade box (frustum_planes of its view_proj)
    keeps casters in the map's rectangle; these planes also drop the casters beyond the slice on the far side
    of the light's travel (with the sun behind the camera: everything farther than the slice). The faces the
    light enters through bound the caster's shadow volume instead (``shadow_volume_boxes``).
    """
    return [leaving for leaving, _ in slice_planes(camera, cascades, light_dir, margin_texels, blend_width)]


def shadow_volume_boxes(lo: np.ndarray, hi: np.ndarray, light_dir, scene_lo, scene_hi,
                        reach=0.0) -> tuple[np.ndarray, np.ndarray]:
    """World boxes (K, 3) holding every receiver that the caster boxes ``lo``/``hi`` (K, 3) can shadow under a
    light travelling along ``light_dir``: each box swept along the light until its rays have all left the scene
    box (``scene_lo``/``scene_hi``) grown by ``reach`` on every side, where no receiver (or filter tap) is.
    ``reach`` may be an array (C,): then the boxes are (C, K, 3), one set per reach.

    A receiver y = x + t L of a caster point x lies in the box, so t is at most the ray's exit distance, and
    along each axis i with L_i != 0 that distance is at most (bound_i - lo_i) / L_i (L_i > 0; hi_i and the lower
    bound for L_i < 0) for every x of the box; T is the least of these. The box and its copy moved by T L bound
    the swept volume (convex). A caster whose volume box lies outside a face the light enters its slice through
    cannot shadow the slice: with the caster planes (leaving faces) this drops casters whose shadows end before
    the slice, e.g. near the camera when the light travels away from it."""
    d = np.asarray(light_dir, np.float64)
    d = d / np.linalg.norm(d)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    slo, shi = np.asarray(scene_lo, np.float64), np.asarray(scene_hi, np.float64)
    r = np.asarray(reach, np.float64)
    moving = d != 0.0
    inv = 1.0 / np.abs(np.where(moving, d, 1.0))
    # Exit distance bound per axis from the ungrown box, plus reach / |L_i| for the growth; no bound where L_i = 0.
    base = np.where(d > 0, shi - lo, hi - slo) * inv  # (K, 3); for L_i < 0: (hi_i - lo_scene) / |L_i|
    base = np.where(moving, base, np.inf)
    t = np.min(base[None, :, :] + (r.reshape(-1, 1, 1) * np.where(moving, inv, 0.0)), axis=2)  # (C, K)
    t = np.clip(t, 0.0, None)[..., None]
    moved_lo, moved_hi = lo + t * d, hi + t * d
    vlo, vhi = np.minimum(lo, moved_lo), np.maximum(hi, moved_hi)
    return (vlo, vhi) if r.ndim else (vlo[0], vhi[0])
