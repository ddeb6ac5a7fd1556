"""Cascades fitted to what the camera sees (``ShadowConfig(fit="depth")``, sample-distribution shadow maps after
Lauritzen et al. 2011) and shadow diagnostics: the CPU half, pure numpy (no wgpu).

The fit itself runs on the GPU (``wgsl/depth_fit.wgsl``, ``passes/depth_fit_pass.py``): from the depth prepass it
reduces the visible depth range, places PSSM splits over it, reduces each cascade's light-space box of the samples
it serves, widens that by the filter's reach, clamps it to the scene, quantises its width to a power of 2^(1/8),
snaps it to its texel grid and writes the matrices into the ``ShadowData`` the shadow and forward passes read.
This module plans what the CPU must know without waiting for the GPU (docs/design.md, "Depth fit"):

- caster culling: one box per shadow slot that holds every box the GPU can fit (the shadow range's frustum in light
  space, clipped to the scene, widened by the largest margin and the quantisation);
- the slope-bias clamp: fixed pipeline state, ``2**CLAMP_EXPONENT`` of NDC depth for every fitted layer; the GPU
  makes each cascade's depth range deep enough that this is ``SLOPE_BIAS_CLAMP_TEXELS`` texels of depth there;
- the fallback: the uploaded tight fit (``compute_shadow_cascades``), which the GPU leaves alone when no pixel of
  the view lies within the shadow range.

It also packs the fit's uniforms, decodes its small read-back into exact ``ShadowCascades`` and per-cascade
statistics (``Frame.shadow_stats``), and turns the ``texel_density`` output into a picture (``density_image``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .bounds import AABB
from .shadow import (
    SLOPE_BIAS_CLAMP_TEXELS,
    ShadowCascades,
    ShadowConfig,
    ShadowMode,
    _slice_corners,
    light_rotation,
)

__all__ = [
    "DepthFitPlan",
    "CascadeStats",
    "plan_depth_fit",
    "margin_texels",
    "caster_extents",
    "pack_fit_params",
    "decode_fit",
    "shadow_stats",
    "density_image",
    "density_colors",
    "FIT_PARAMS",
    "FIT_RESULT",
    "RESULT_HEADER_BYTES",
    "CLAMP_EXPONENT",
    "COVERAGE_CELLS",
]

# The depth-bias clamp of every fitted layer is 2**CLAMP_EXPONENT of NDC depth. The GPU sets a cascade's depth
# range to max(scene depth, 2 texels / 2**CLAMP_EXPONENT), so the clamp is exactly 2 texels of depth unless the
# cascade's texel is below 2**(CLAMP_EXPONENT - 1) of the scene's light-space depth (then it is a little more).
# Stored depths keep 2**(-23 - CLAMP_EXPONENT) = 1/128 texel of precision.
CLAMP_EXPONENT = -16
SIZE_STEPS = 8  # fitted widths are powers of 2^(1/SIZE_STEPS) (depth_fit.wgsl, SIZE_STEPS)
COVERAGE_CELLS = 128  # the statistics' coverage grid per layer (depth_fit.wgsl, CELLS)
_PCSS_MAX_TEXELS = 64.0


def _struct(fields, itemsize):
    return np.dtype({"names": [f[0] for f in fields], "formats": [f[1] for f in fields],
                     "offsets": [f[2] for f in fields], "itemsize": itemsize})


F4, U4, V4, MAT4 = "<f4", "<u4", ("<f4", 4), ("<f4", (4, 4))
# struct FitSlot / FitParams / FitResult of wgsl/depth_fit.wgsl (tests/test_depth_fit.py checks the offsets).
FIT_SLOT = _struct([("light_from_ndc", MAT4, 0), ("right", V4, 64), ("up", V4, 80), ("toward", V4, 96),
                    ("scene_z", V4, 112), ("scene_lo", (F4, 8), 128), ("scene_hi", (F4, 8), 160),
                    ("blend_lo", (F4, 8), 192), ("blend_hi", (F4, 8), 224), ("phase", (F4, (8, 8)), 256),
                    ("caster_lo", (F4, 8), 512), ("caster_hi", (F4, 8), 544)], 576)
FIT_PARAMS = _struct([("slots", (FIT_SLOT, 4), 0), ("near", F4, 2304), ("shadow_far", F4, 2308),
                      ("raw_far", F4, 2312), ("split_lambda", F4, 2316), ("cascade_count", U4, 2320),
                      ("slot_count", U4, 2324), ("resolution", F4, 2328), ("margin_texels", F4, 2332),
                      ("blend_width", F4, 2336), ("clamp_ndc", F4, 2340), ("bias_texels", F4, 2344),
                      ("pcss_k", F4, 2348), ("blend_near", F4, 2352), ("blend_far", F4, 2356), ("tiles_x", U4, 2360),
                      ("tiles_y", U4, 2364), ("min_width", F4, 2368), ("_pad0", F4, 2372), ("_pad1", F4, 2376),
                      ("_pad2", F4, 2380)], 2384)
FIT_RESULT = _struct([("range", V4, 0), ("splits", V4, 16), ("boxes", (F4, (48, 4)), 32), ("depth", (U4, 4), 800),
                      ("bounds", (U4, 320), 816), ("stat_count", (U4, 16), 2096), ("stat_depth", (U4, 32), 2160),
                      ("coverage", (U4, 8192), 2288)], 2288 + 4 * 8192)
RESULT_HEADER_BYTES = 816  # the fitted range, splits and boxes (read back without statistics)
TILE = 8  # pixels per tile side (depth_fit.wgsl, TILE)
# The 8 directions e_k = cos(k pi/8) right + sin(k pi/8) up along which the fit measures extents.
_ANGLES = np.arange(8) * math.pi / 8.0
DIRECTIONS_2D = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)


def margin_texels(config: ShadowConfig) -> float:
    """How far beyond a sample, in texels, the filter reads: the nearest texel (hard), r texels plus the bilinear
    quad (PCF), or the bilinear quad plus the blocker search's 2-texel minimum (PCSS; its radius in metres is added
    on the GPU). The GPU adds 2 texels for the snap and the depth reconstruction."""
    mode = config.shadow_mode
    if mode == ShadowMode.HARD:
        return 1.0
    if mode == ShadowMode.PCF:
        return float(config.pcf_radius + 1)
    return 3.0


@dataclass(frozen=True)
class DepthFitPlan:
    """What the CPU knows of a depth-fitted shadow frame before the GPU fits it (world space, float64)."""

    rotations: np.ndarray  # (slots, 3, 3) rows: light right, light up, toward the light
    scene_lo: np.ndarray  # (slots, 3) the scene's light-space box, padded
    scene_hi: np.ndarray
    cull_view_proj: np.ndarray  # (layers, 4, 4) caster culling boxes (one per slot, repeated per cascade)
    near: float
    shadow_far: float
    split_lambda: float
    blend_width: float
    cascade_count: int
    resolution: int
    margin_texels: float
    pcss_k: float  # 2 tan(angular diameter / 2)
    pcss_reach: float  # metres of blocker search per metre below the scene's top: k / 2 with PCSS, else 0
    clamp_exponent: int
    min_width: float  # smallest box width: 1 mm, or 1e-3 of the scene's light-space size when that is smaller
    key: bytes  # what the fitted matrices depend on beyond the scene, origin and culling boxes

    @property
    def slots(self) -> int:
        return len(self.rotations)


def _fit_width(span: float, a: float, b: float, res: float) -> float:
    """The larger axis' width W = span + 2 (a t + min(b, 64 t)), t = W / res (depth_fit.wgsl, build)."""
    cap = span / max(1.0 - (2.0 * a + 2.0 * _PCSS_MAX_TEXELS) / res, 0.25)
    search = (span + 2.0 * b) / max(1.0 - 2.0 * a / res, 0.25)
    return min(cap, search)


def _ortho(lo_xy, hi_xy, zmin, zmax, rotation, center=None) -> np.ndarray:
    view = np.eye(4)
    view[:3, :3] = rotation
    if center is not None:
        view[:3, 3] = -rotation @ center
    wx, wy = hi_xy - lo_xy
    dz = zmax - zmin
    proj = np.array([[2.0 / wx, 0, 0, -(hi_xy[0] + lo_xy[0]) / wx], [0, 2.0 / wy, 0, -(hi_xy[1] + lo_xy[1]) / wy],
                     [0, 0, 1.0 / dz, -zmin / dz], [0, 0, 0, 1.0]])
    return proj @ view


def plan_depth_fit(camera, directions, config: ShadowConfig, scene_aabb: AABB, shadow_far: float) -> DepthFitPlan:
    """The CPU side of a depth fit for shadow slots with these light ``directions`` (toward the scene)."""
    n, res = config.cascade_count, config.resolution
    k = 2.0 * math.tan(config.light_angular_diameter / 2.0)
    pcss_reach = 0.5 * k if config.shadow_mode == ShadowMode.PCSS else 0.0
    a = margin_texels(config) + 2.0
    corners = scene_aabb.corners()
    frustum = _slice_corners(camera, camera.near, shadow_far)
    rotations, los, his, culls = [], [], [], []
    min_width = 1e-3
    for d in np.asarray(directions, np.float64).reshape(-1, 3):
        rot = light_rotation(d)
        ls = corners @ rot.T
        lo, hi = ls.min(axis=0), ls.max(axis=0)
        extent = float(np.max(hi - lo))
        # A margin so that casters exactly on the boundary are kept (0.1 mm, relative for tiny scenes; 0.1 mm for a
        # scene of no size, whose box would otherwise divide by zero: a single degenerate triangle).
        pad = 1e-3 * (hi - lo) + (min(1e-4, 1e-4 * extent) if extent > 0.0 else 1e-4)
        lo, hi = lo - pad, hi + pad
        # The shadow maps are read only within a filter's reach of a visible sample, and the samples lie in the
        # shadow range's frustum: casters outside that region widened by the largest margin are never seen, and
        # only casters inside the scene exist.
        lf = frustum @ rot.T
        c_lo, c_hi = np.maximum(lf[:, :2].min(axis=0), lo[:2]), np.minimum(lf[:, :2].max(axis=0), hi[:2])
        if np.any(c_hi <= c_lo):
            c_lo, c_hi = lo[:2].copy(), hi[:2].copy()
        # A fitted box's larger side is at most this span, so its margin (filter reach) at most this one's.
        span = float(np.max(c_hi - c_lo))
        b = pcss_reach * float(hi[2] - lo[2])
        w = _fit_width(span, a, b, res / 2.0 ** (1.0 / SIZE_STEPS))
        grow = (w - span) / 2.0 + 4.0 * w / res
        c_lo, c_hi = np.maximum(c_lo - grow, lo[:2]), np.minimum(c_hi + grow, hi[:2])
        cull = _ortho(c_lo, c_hi, lo[2], hi[2], rot)
        min_width = min(min_width, 1e-3 * max(extent, 1e-30))
        rotations.append(rot)
        los.append(lo)
        his.append(hi)
        culls += [cull] * n
    key = np.concatenate([camera.view_projection.ravel(), [config.split_lambda, config.blend_width, res, a, k,
                                                          pcss_reach, shadow_far]]).tobytes()
    return DepthFitPlan(
        rotations=np.array(rotations), scene_lo=np.array(los), scene_hi=np.array(his),
        cull_view_proj=np.array(culls), near=float(camera.near), shadow_far=float(shadow_far),
        split_lambda=float(config.split_lambda), blend_width=float(config.blend_width), cascade_count=n,
        resolution=res, margin_texels=margin_texels(config), pcss_k=k, pcss_reach=pcss_reach,
        clamp_exponent=CLAMP_EXPONENT, min_width=min_width, key=key,
    )


def _translation(offset) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = offset
    return t


def _extents(points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of 2D light-space points along the 8 fit directions."""
    p = np.asarray(points_xy, np.float64) @ DIRECTIONS_2D.T
    return p.min(axis=0), p.max(axis=0)


def caster_extents(lo: np.ndarray, hi: np.ndarray, rotation: np.ndarray, origin) -> tuple[np.ndarray, np.ndarray]:
    """Min and max along the 8 fit directions of world boxes (``lo``, ``hi``: (K, 3)) in the light plane of
    ``rotation``, relative to the render ``origin``; lo > hi (+inf, -inf) when there is no box. Exact for each box:
    a box of centre m and half size h spans m.u +- |h|.|u| along a direction u."""
    if len(lo) == 0:
        return np.full(8, _BIG), np.full(8, -_BIG)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    axes = DIRECTIONS_2D @ rotation[:2]  # (8, 3) the directions e_k in world space
    # Twice the centre and the size along each direction (einsum: a (K, 3) x (3, 8) product without BLAS threads,
    # ~2x faster on a loaded machine), world-space, then the origin's offset along each direction.
    mid2 = np.einsum("ki,ji->kj", lo + hi, axes)
    size = np.einsum("ki,ji->kj", hi - lo, np.abs(axes))
    along = axes @ np.asarray(origin, np.float64)
    low = 0.5 * (mid2 - size).min(axis=0) - along
    high = 0.5 * (mid2 + size).max(axis=0) - along
    return _outward(low, -1.0), _outward(high, 1.0)


_BIG = 3.0e38  # depth_fit.wgsl's BIG: a finite "unbounded" (shaders may assume no infinities)


def _outward(x: np.ndarray, sign: float) -> np.ndarray:
    """float32 values no nearer the inside than ``x`` (rounded away by sign), within +-_BIG."""
    x = np.clip(x, -_BIG, _BIG)
    y = x.astype(np.float32)
    past = (y.astype(np.float64) - x) * sign < 0
    y[past] = np.nextafter(y[past], np.float32(sign * np.inf))
    return y


def pack_fit_params(out: np.ndarray, fit: DepthFitPlan | None, camera, origin, size, *,
                    cascade_count: int = 1, slot_count: int = 0, translucent: AABB | None = None,
                    casters=None) -> None:
    """Fill one FIT_PARAMS record for this view of ``size`` (width, height) pixels, positions relative to the
    render ``origin`` (float64 before the cast). ``translucent``: world box of the translucent surfaces in view
    (they are not in the prepass). ``casters``: per slot, the world boxes (lo, hi: (K, 3)) of the instances drawn
    into that slot's maps; the fit leaves out the samples none of them can shadow (None: every sample counts).
    Without a fit (the statistics of a tight or stable frame) only the view terms are filled."""
    out.view(np.uint8)[:] = 0
    rec = out[0]
    origin = np.asarray(origin, np.float64)
    w, h = size
    rec["tiles_x"], rec["tiles_y"] = -(-w // TILE), -(-h // TILE)
    rec["near"] = camera.near
    if fit is None:
        rec["slot_count"] = slot_count
        rec["cascade_count"] = cascade_count
        rec["shadow_far"] = camera.far
        return
    p = camera.projection
    rec["shadow_far"] = fit.shadow_far
    rec["raw_far"] = p[2, 3] / fit.shadow_far - p[2, 2]
    rec["split_lambda"] = fit.split_lambda
    rec["cascade_count"] = fit.cascade_count
    rec["slot_count"] = fit.slots
    rec["resolution"] = fit.resolution
    rec["margin_texels"] = fit.margin_texels
    rec["blend_width"] = fit.blend_width
    rec["clamp_ndc"] = 2.0 ** fit.clamp_exponent
    rec["bias_texels"] = SLOPE_BIAS_CLAMP_TEXELS
    rec["pcss_k"] = fit.pcss_k
    rec["min_width"] = fit.min_width
    rec["blend_near"], rec["blend_far"] = np.inf, -np.inf
    inv = _translation(-origin) @ camera.inv_view_projection
    blend = None
    if translucent is not None and not translucent.is_empty:
        depths = (translucent.corners() - camera.position) @ camera.forward()
        near, far = max(float(depths.min()), camera.near), min(float(depths.max()), fit.shadow_far)
        if near <= far:
            rec["blend_near"], rec["blend_far"] = near, far
            blend = translucent.corners() - origin
    for s in range(fit.slots):
        rot = fit.rotations[s]
        slot = rec["slots"][s]
        m = np.eye(4)
        m[:3, :3] = rot
        slot["light_from_ndc"] = (m @ inv).T.astype(np.float32)
        slot["right"][:3], slot["up"][:3], slot["toward"][:3] = rot
        o = rot @ origin
        lo, hi = fit.scene_lo[s] - o, fit.scene_hi[s] - o
        slot["scene_z"][:3] = lo[2], hi[2], fit.pcss_reach
        corners = np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
        slot["scene_lo"], slot["scene_hi"] = _extents(corners)
        # Snap phases: the origin along e_k modulo 2^(M + c/8), a multiple of every texel of width class c.
        extent = float(np.max(fit.scene_hi[s][:2] - fit.scene_lo[s][:2]))
        m_exp = math.ceil(math.log2(max(extent, 1e-30))) + 2
        along = DIRECTIONS_2D @ o[:2]
        for c in range(SIZE_STEPS):
            period = 2.0 ** (m_exp + c / SIZE_STEPS)
            slot["phase"][:, c] = along - np.floor(along / period) * period
        if blend is not None:
            slot["blend_lo"], slot["blend_hi"] = _extents((blend @ rot.T)[:, :2])
        if casters is None:
            slot["caster_lo"], slot["caster_hi"] = -_BIG, _BIG
        else:
            slot["caster_lo"], slot["caster_hi"] = caster_extents(*casters[s], rot, origin)


def _from_key(keys: np.ndarray) -> np.ndarray:
    k = np.asarray(keys, np.uint32)
    bits = np.where(k & 0x80000000, k & 0x7FFFFFFF, ~k).astype(np.uint32)
    return bits.view(np.float32).astype(np.float64)


def decode_fit(result: np.ndarray, fit: DepthFitPlan, origin) -> tuple[ShadowCascades, ...] | None:
    """Each slot's ShadowCascades as the GPU fitted them (None: the view was empty and the tight fit was kept).
    ``result`` is one FIT_RESULT record (its header at least)."""
    rng = result["range"].astype(np.float64)
    if rng[3] == 0.0:
        return None
    n, res = fit.cascade_count, fit.resolution
    origin = np.asarray(origin, np.float64)
    splits = result["splits"].astype(np.float64)[:n].copy()
    splits[-1] = fit.shadow_far
    nears = np.concatenate([[rng[0]], splits[:-1]])
    boxes = result["boxes"].astype(np.float64)
    out = []
    for s in range(fit.slots):
        views, projs, vps, wx, wy, dr = [], [], [], [], [], []
        for c in range(n):
            layer = s * n + c
            lo_x, lo_y, w_x, w_y = boxes[3 * layer]
            zmin, dz, _texel, axes = boxes[3 * layer + 1]
            # The box axes e_j, e_j+4 in the light plane, then toward the light.
            cj, sj = DIRECTIONS_2D[int(axes)]
            rot = np.array([[cj, sj, 0.0], [-sj, cj, 0.0], [0.0, 0.0, 1.0]]) @ fit.rotations[s]
            view = np.eye(4)
            view[:3, :3] = rot
            view[:3, 3] = -rot @ origin
            lo, hi = np.array([lo_x, lo_y]), np.array([lo_x + w_x, lo_y + w_y])
            proj = _ortho(lo, hi, zmin, zmin + dz, np.eye(3))
            views.append(view)
            projs.append(proj)
            vps.append(proj @ view)
            wx.append(w_x)
            wy.append(w_y)
            dr.append(dz)
        wx_a, wy_a, dr_a = np.array(wx), np.array(wy), np.array(dr)
        out.append(ShadowCascades(
            count=n, max_distance=fit.shadow_far, near=nears, splits=splits, view=np.array(views),
            projection=np.array(projs), view_proj=np.array(vps), width_x=wx_a, width_y=wy_a, depth_range=dr_a,
            texel_world_size=np.maximum(wx_a, wy_a) / res, light_size_uv=fit.pcss_k / wx_a,
            pcss_scale=dr_a * fit.pcss_k / wx_a, uv_scale_y=wx_a / wy_a,
        ))
    return tuple(out)


@dataclass(frozen=True)
class CascadeStats:
    """How one cascade of one light served the frame (``Frame.shadow_stats[light][cascade]``).

    ``pixels``: visible pixels (opaque and alpha-masked surfaces within max_distance) that select this cascade;
    ``depth_min`` / ``depth_max``: their planar view depths (nan when none); ``near`` / ``far``: the slice of view
    depth the cascade is selected for; ``texel_world_size``: metres per shadow texel; ``width_x`` / ``width_y``: the
    map's extent in metres; ``coverage``: the share of the map's area on which those pixels land, counted on a
    128 x 128 grid of cells (an upper bound: a cell is covered when any pixel falls in it).
    """

    light: int
    cascade: int
    pixels: int
    depth_min: float
    depth_max: float
    near: float
    far: float
    texel_world_size: float
    width_x: float
    width_y: float
    coverage: float

    def as_dict(self) -> dict:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


def shadow_stats(result: np.ndarray, cascades, slots, layer_count_per_slot: int) -> list:
    """Per light (``slots[i]`` is the light of slot i), a list of CascadeStats from a full FIT_RESULT record and
    each slot's ShadowCascades."""
    n = layer_count_per_slot
    counts = result["stat_count"].astype(np.int64)
    depth = result["stat_depth"]
    bits = np.unpackbits(np.ascontiguousarray(result["coverage"]).view(np.uint8)).reshape(16, -1).sum(axis=1)
    out = {}
    for s, light in enumerate(slots):
        sc = cascades[s]
        rows = []
        for c in range(n):
            layer = s * n + c
            have = counts[layer] > 0
            lo = float(_from_key(~depth[2 * layer])) if have else math.nan
            hi = float(_from_key(depth[2 * layer + 1])) if have else math.nan
            rows.append(CascadeStats(
                light=int(light), cascade=c, pixels=int(counts[layer]), depth_min=lo, depth_max=hi,
                near=float(sc.near[c]), far=float(sc.splits[c]), texel_world_size=float(sc.texel_world_size[c]),
                width_x=float(sc.width_x[c]), width_y=float(sc.width_y[c]),
                coverage=float(bits[layer]) / COVERAGE_CELLS ** 2,
            ))
        out[int(light)] = rows
    return out


def density_colors(density: np.ndarray, low: float = 0.25, high: float = 4.0) -> np.ndarray:
    """(H, W, 3) uint8 false colours of a texel-density image: red at ``low`` texels per pixel and below
    (under-sampled), green at 1, blue at ``high`` and above (over-sampled), on a log scale; dark grey where no
    cascade serves the pixel (density 0)."""
    d = np.asarray(density, np.float64)
    lo, hi = math.log2(low), math.log2(high)
    t = np.clip((np.log2(np.maximum(d, 1e-30)) - lo) / (hi - lo), 0.0, 1.0)
    stops = np.linspace(0.0, 1.0, 5)  # red, yellow, green, cyan, blue
    ramp = np.array([[1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]], np.float64)
    rgb = np.stack([np.interp(t, stops, ramp[:, i]) for i in range(3)], axis=-1)
    rgb[~(d > 0)] = 0.2
    return np.round(rgb * 255).astype(np.uint8)


def density_image(frame, low: float = 0.25, high: float = 4.0):
    """A PIL image of ``frame.texel_density`` in false colour (see ``density_colors``): render with
    ``outputs=(..., "texel_density")``. Red areas are under-sampled (a shadow texel spans several pixels)."""
    from PIL import Image

    if frame.texel_density is None:
        raise ValueError("this frame has no texel_density output; render with outputs including 'texel_density'")
    return Image.fromarray(density_colors(frame.texel_density, low, high))


_BLEND = 2  # layouts.ALPHA_MODE_CODES["BLEND"]


def translucent_bounds(scene, scene_gpu, draws) -> AABB | None:
    """World box of the translucent (BLEND) instances the camera draws, or None: they are shaded with shadows but
    are not in the depth prepass, so the fit covers them by this box."""
    ids = [draws.ids[d.first:d.first + d.count] for d in draws.camera if scene_gpu.group_alpha[d.group] == _BLEND]
    if not ids:
        return None
    lo, hi = scene.instance_aabbs()
    sel = np.concatenate(ids).astype(np.int64)
    return AABB(lo[sel].min(axis=0), hi[sel].max(axis=0))
