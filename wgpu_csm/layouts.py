"""numpy dtypes whose bytes are the WGSL structs in ``wgsl/structs.wgsl``, and the pure functions that fill
them (no wgpu here).

Matrices are stored column-major, as WGSL reads them: pack a numpy (row-major, column-vector) matrix ``M`` as
``M.T``. ``tests/test_layouts.py`` checks every size and offset against the WGSL source and naga's own layout.
"""

from __future__ import annotations

import numpy as np

from .light import GPU_DIRECTIONAL_LIGHT
from .shadow import MAX_CASCADES, MAX_SHADOW_LIGHTS, cascade_light_space

__all__ = ["FRAME_UNIFORMS", "SHADOW_UNIFORMS", "INSTANCE", "MATERIAL", "CASTER_VIEW", "CONTACT_PARAMS",
           "ACCUM_PARAMS", "IMAGING_PARAMS", "ENV_PRECOMPUTE_PARAMS", "GPU_DIRECTIONAL_LIGHT",
           "CASTER_VIEW_STRIDE", "MATERIAL_STRIDE", "CAMERA_VIEW", "MAX_LAYERS",
           "column_major", "translation", "pack_frame_uniforms", "pack_shadow_data"]

MAX_LAYERS = MAX_CASCADES * MAX_SHADOW_LIGHTS


def _struct(fields: list[tuple[str, object, int]], itemsize: int) -> np.dtype:
    return np.dtype(
        {"names": [f[0] for f in fields], "formats": [f[1] for f in fields],
         "offsets": [f[2] for f in fields], "itemsize": itemsize}
    )


F4, U4, MAT4 = "<f4", "<u4", ("<f4", (4, 4))

# struct FrameUniforms (uniform)
FRAME_UNIFORMS = _struct(
    [
        ("view", MAT4, 0),
        ("proj", MAT4, 64),
        ("view_proj", MAT4, 128),
        ("inv_view_proj", MAT4, 192),
        ("camera_pos_exposure", (F4, 4), 256),
        ("ambient_sky", (F4, 4), 272),
        ("ambient_ground", (F4, 4), 288),
        ("screen", (F4, 4), 304),
        ("light_count", U4, 320),
        ("frame_index", U4, 324),
        ("debug_mode", U4, 328),
        ("shadow_light_count", U4, 332),
        ("near", F4, 336),
        ("far", F4, 340),
        ("flags", U4, 344),
        ("_pad0", U4, 348),
    ],
    352,
)

# struct ShadowData (uniform). view_proj, cascade_params, cascade_xy and cascade_offset are indexed by shadow-map
# layer (slot * cascade_count + cascade); light_rotation holds one entry per shadow-casting light.
# The forward pass projects with the light-space form of view_proj (shadow.cascade_light_space): every layer of a
# slot shares the slot's light rotation, so the vertex stage rotates once and a pixel's cascade applies 8 numbers.
# A layer's numbers sit in three vec4s (cascade_params, whose lanes CASCADE_PARAM_* name; cascade_xy;
# cascade_offset) because every uniform component a shader reads costs on lavapipe (a dynamically indexed one is
# loaded lane by lane): the shadow lookup then reads the lanes it needs for its pixel's cascade, not a vec4 per
# quantity to select from.
CASCADE_PARAM_TEXEL_WORLD_SIZE = 0  # metres per shadow texel: max(width_x, width_y) / resolution
CASCADE_PARAM_PCSS_SCALE = 1        # PCSS: depth_range * 2 tan(theta/2) / width_x
CASCADE_PARAM_UV_SCALE_Y = 2        # width_x / width_y
CASCADE_PARAM_SLOPE_SCALE = 3       # width_x / depth_range (metres of u per metre of depth)
SHADOW_UNIFORMS = _struct(
    [
        ("view_proj", (F4, (MAX_LAYERS, 4, 4)), 0),
        ("cascade_params", (F4, (MAX_LAYERS, 4)), 1024),
        ("cascade_xy", (F4, (MAX_LAYERS, 4)), 1280),
        ("cascade_offset", (F4, (MAX_LAYERS, 4)), 1536),
        ("light_rotation", (F4, (MAX_SHADOW_LIGHTS, 3, 4)), 1792),
        ("splits", (F4, 4), 1984),
        ("cascade_count", U4, 2000),
        ("pcf_radius", U4, 2004),
        ("resolution", U4, 2008),
        ("texel_size", F4, 2012),
        ("normal_offset", F4, 2016),
        ("blend_width", F4, 2020),
        ("fade_width", F4, 2024),
        ("max_distance", F4, 2028),
        ("blocker_samples", U4, 2032),
        ("pcf_samples", U4, 2036),
        ("flags", U4, 2040),
        ("layer_depth_scale", (F4, (MAX_LAYERS, 4)), 2048),
    ],
    2304,
)

# struct Instance (storage): model, normal matrix (mat3x3f = 3 padded columns), material index.
INSTANCE = _struct(
    [
        ("model", MAT4, 0),
        ("normal_matrix", (F4, (3, 4)), 64),
        ("material", U4, 112),
    ],
    128,
)

# struct Material (uniform, one per material at MATERIAL_STRIDE: group 1 of the passes that read a material binds
# its own record, so a draw's material is uniform for the draw)
MATERIAL = _struct(
    [
        ("base_color", (F4, 4), 0),
        ("emissive", (F4, 3), 16),
        ("alpha_cutoff", F4, 28),
        ("metallic", F4, 32),
        ("roughness", F4, 36),
        ("alpha_mode", U4, 40),
        ("double_sided", U4, 44),
    ],
    48,
)

# struct CasterView (uniform, one per caster view at a 256-byte dynamic offset): which matrix the caster
# vertex shader projects with, a shadow-map layer of ShadowData.view_proj or CAMERA_VIEW (FrameUniforms.view_proj).
CASTER_VIEW = _struct([("layer", U4, 0)], 16)
CASTER_VIEW_STRIDE = 256
MATERIAL_STRIDE = 256  # WebGPU's default minUniformBufferOffsetAlignment; the renderer asks the device for it
CAMERA_VIEW = 0xFFFFFFFF

# struct ContactParams (uniform), contact_shadows.wgsl
CONTACT_PARAMS = _struct(
    [("light_dir", (F4, 4), 0), ("steps", U4, 16), ("max_distance", F4, 20), ("thickness", F4, 24),
     ("frame_index", U4, 28)],
    32,
)

# struct AccumParams (uniform), accumulate.wgsl
ACCUM_PARAMS = _struct(
    [("size", (U4, 2), 0), ("weight", F4, 8), ("first", U4, 12), ("background", (F4, 4), 16),
     ("exposure", F4, 32), ("tonemap", U4, 36), ("dither", U4, 40), ("frame_index", U4, 44)],
    48,
)

# struct ImagingParams (uniform), group 2 of the forward pass (environment.wgsl, imaging.py)
IMAGING_PARAMS = _struct(
    [("jitter", (F4, 4), 0), ("env_intensity", (F4, 4), 16), ("sun_dir", (F4, 4), 32),
     ("sun_radiance", (F4, 4), 48), ("rotation", (F4, 2), 64), ("mode", U4, 72), ("background", U4, 76),
     ("tonemap", U4, 80), ("dither", U4, 84), ("background_scale", F4, 88),
     ("_pad0", U4, 92)],
    96,
)

# struct EnvPrecomputeParams (uniform), environment_precompute.wgsl: one per dispatch at a 256-byte offset
ENV_PRECOMPUTE_PARAMS = _struct(
    [("size", U4, 0), ("samples", U4, 4), ("roughness", F4, 8), ("src_size", F4, 12), ("src_lods", F4, 16),
     ("_pad0", U4, 20), ("_pad1", U4, 24), ("_pad2", U4, 28)],
    32,
)

ALPHA_MODE_CODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}
# ShadowConfig.shadow_mode -> the value of the forward pass's WGSL override SHADOW_FILTER (SHADOW_MODE_* there).
SHADOW_FILTER = {"hard": 0, "pcf": 1, "pcss": 2, "none": 3}  # none: frames without shadows
# Renderer.render(debug_view=...) -> FrameUniforms.debug_mode (DEBUG_* in forward.wgsl).
DEBUG_MODE_CODES = {None: 0, "cascades": 1, "visibility": 2, "normals": 3, "texel_density": 4}
FRAME_FLAG_CONTACT = 1
SHADOW_FLAG_BLOCKER_EARLY_OUT = 1
SHADOW_FLAG_RECEIVER_PLANE_OFF = 2


def column_major(m: np.ndarray) -> np.ndarray:
    """A (..., 4, 4) row-major matrix as WGSL's column-major storage."""
    return np.swapaxes(np.asarray(m, dtype=np.float32), -1, -2)


def translation(offset) -> np.ndarray:
    """4x4 float64 matrix translating by ``offset``."""
    t = np.eye(4)
    t[:3, 3] = offset
    return t


def pack_frame_uniforms(out: np.ndarray, camera, origin: np.ndarray, *, exposure: float, ambient_sky,
                        ambient_ground, size: tuple[int, int], light_count: int, shadow_light_count: int,
                        debug_view: str | None, frame_index: int, contact: bool) -> None:
    """Fill one FRAME_UNIFORMS record. Matrices map positions relative to ``origin`` (the render origin the
    instance transforms were shifted by), computed in float64 before the cast to float32."""
    fr = out[0]
    to_world = translation(origin)
    view = camera.view @ to_world
    view_proj = camera.projection @ view
    fr["view"] = column_major(view)
    fr["proj"] = column_major(camera.projection)
    fr["view_proj"] = column_major(view_proj)
    fr["inv_view_proj"] = column_major(translation(-np.asarray(origin)) @ camera.inv_view_projection)
    fr["camera_pos_exposure"][:3] = camera.position - origin
    fr["camera_pos_exposure"][3] = exposure
    fr["ambient_sky"][:3] = ambient_sky
    fr["ambient_ground"][:3] = ambient_ground
    w, h = size
    fr["screen"] = (w, h, 1.0 / w, 1.0 / h)
    fr["light_count"] = light_count
    fr["frame_index"] = frame_index & 0xFFFFFFFF
    fr["debug_mode"] = DEBUG_MODE_CODES[debug_view]
    fr["shadow_light_count"] = shadow_light_count
    fr["near"], fr["far"] = camera.near, camera.far
    fr["flags"] = FRAME_FLAG_CONTACT if contact else 0


def pack_shadow_data(out: np.ndarray, shadow, origin: np.ndarray, layer_depth_scales=()) -> None:
    """Fill one SHADOW_UNIFORMS record from a ``ShadowFrame`` (or None: no shadows). Layer matrices map
    positions relative to ``origin``, like the frame's. ``layer_depth_scales``: per layer, the factor its stored
    depths are taken back with (the depth epoch it was drawn in, ``ShadowPass.prepare``), and its inverse; 1 where
    not given."""
    out[0] = 0  # no layer or slot of an earlier frame stays behind
    sd = out[0]
    if shadow is None:
        sd["cascade_count"] = 1
        sd["max_distance"] = 0.0
        return
    config = shadow.config
    n = config.cascade_count
    view_proj = shadow.layer_view_proj @ translation(origin)
    sd["view_proj"][: shadow.layers] = column_major(view_proj)
    for slot, sc in enumerate(shadow.cascades):
        rotation = sc.view[0][:3, :3]  # shadow.light_rotation, shared by the light's cascade views
        sd["light_rotation"][slot, :, :3] = rotation.T  # columns, as WGSL's mat3x3f
        xy, offset = cascade_light_space(view_proj[slot * n:(slot + 1) * n], rotation)
        sd["cascade_xy"][slot * n:(slot + 1) * n] = xy
        sd["cascade_offset"][slot * n:(slot + 1) * n] = offset
        params = sd["cascade_params"][slot * n:(slot + 1) * n]
        params[:, CASCADE_PARAM_TEXEL_WORLD_SIZE] = sc.texel_world_size
        params[:, CASCADE_PARAM_PCSS_SCALE] = sc.pcss_scale
        params[:, CASCADE_PARAM_UV_SCALE_Y] = sc.uv_scale_y
        params[:, CASCADE_PARAM_SLOPE_SCALE] = sc.width_x / sc.depth_range
    first = shadow.cascades[0]
    sd["splits"][:] = 0
    sd["splits"][:n] = first.splits
    sd["cascade_count"] = n
    sd["pcf_radius"] = config.pcf_radius
    sd["resolution"] = config.resolution
    sd["texel_size"] = 1.0 / config.resolution
    sd["normal_offset"] = config.normal_offset
    sd["blend_width"] = config.blend_width
    sd["fade_width"] = config.distance_fade_width
    sd["max_distance"] = first.max_distance
    sd["blocker_samples"], sd["pcf_samples"] = config.pcss_samples
    sd["layer_depth_scale"][:, :2] = 1.0
    scales = np.asarray(layer_depth_scales, np.float64).reshape(-1)
    if np.any(scales <= 0) or not np.all(np.isfinite(scales)):
        raise ValueError(f"layer_depth_scales must be positive and finite, got {scales}")
    sd["layer_depth_scale"][:len(scales), 0] = scales
    sd["layer_depth_scale"][:len(scales), 1] = 1.0 / scales  # powers of two: exact (shadow.wgsl, stored_depth)
    sd["flags"] = (SHADOW_FLAG_BLOCKER_EARLY_OUT if config.pcss_blocker_early_out else 0) | (
        0 if config.receiver_plane_bias else SHADOW_FLAG_RECEIVER_PLANE_OFF)
