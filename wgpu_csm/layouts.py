"""numpy dtypes whose bytes are the WGSL structs in ``wgsl/bindings.wgsl`` (no wgpu here).

Matrices are stored column-major, as WGSL reads them: pack a numpy (row-major, column-vector) matrix ``M`` as
``M.T``. ``tests/test_layouts.py`` checks every size and offset against the WGSL source and naga's own layout.
"""

from __future__ import annotations

import numpy as np

from .light import GPU_DIRECTIONAL_LIGHT
from .shadow import MAX_CASCADES, MAX_SHADOW_LIGHTS

__all__ = ["FRAME_UNIFORMS", "SHADOW_UNIFORMS", "INSTANCE", "MATERIAL", "CASCADE_SLOT", "GPU_DIRECTIONAL_LIGHT",
           "CASCADE_SLOT_STRIDE", "MAX_LAYERS", "column_major"]

MAX_LAYERS = MAX_CASCADES * MAX_SHADOW_LIGHTS


def _struct(fields: list[tuple[str, object, int]], itemsize: int) -> np.dtype:
    return np.dtype(
        {"names": [f[0] for f in fields], "formats": [f[1] for f in fields],
         "offsets": [f[2] for f in fields], "itemsize": itemsize}
    )


F4, U4, MAT4 = "<f4", "<u4", ("<f4", (4, 4))

# struct Frame (uniform)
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
        ("debug_layer", U4, 344),
        ("flags", U4, 348),
    ],
    352,
)

# struct ShadowData (uniform). Per-slot arrays hold one vec4 per shadow-casting light, lanes = cascades.
SHADOW_UNIFORMS = _struct(
    [
        ("view_proj", (F4, (MAX_LAYERS, 4, 4)), 0),
        ("texel_world_size", (F4, (MAX_SHADOW_LIGHTS, 4)), 1024),
        ("light_size_uv", (F4, (MAX_SHADOW_LIGHTS, 4)), 1088),
        ("pcss_scale", (F4, (MAX_SHADOW_LIGHTS, 4)), 1152),
        ("uv_scale_y", (F4, (MAX_SHADOW_LIGHTS, 4)), 1216),
        ("slope_scale", (F4, (MAX_SHADOW_LIGHTS, 4)), 1280),
        ("light_dir", (F4, (MAX_SHADOW_LIGHTS, 4)), 1344),
        ("splits", (F4, 4), 1408),
        ("cascade_count", U4, 1424),
        ("mode", U4, 1428),
        ("pcf_radius", U4, 1432),
        ("resolution", U4, 1436),
        ("texel_size", F4, 1440),
        ("normal_offset", F4, 1444),
        ("blend_width", F4, 1448),
        ("fade_width", F4, 1452),
        ("max_distance", F4, 1456),
        ("blocker_samples", U4, 1460),
        ("pcf_samples", U4, 1464),
        ("flags", U4, 1468),
    ],
    1472,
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

# struct Material (storage)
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

# struct CascadeSlot (uniform, one per shadow layer at a 256-byte dynamic offset)
CASCADE_SLOT = _struct([("view_proj", MAT4, 0)], 64)
CASCADE_SLOT_STRIDE = 256

ALPHA_MODE_CODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}
SHADOW_MODE_CODES = {"hard": 0, "pcf": 1, "pcss": 2}
DEBUG_MODE_CODES = {None: 0, "cascades": 1, "visibility": 3, "normals": 4}


def column_major(m: np.ndarray) -> np.ndarray:
    """A (..., 4, 4) row-major matrix as WGSL's column-major storage."""
    return np.swapaxes(np.asarray(m, dtype=np.float32), -1, -2)
