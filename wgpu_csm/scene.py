"""Scene description: meshes, PBR metallic-roughness materials, instances, world bounds; loading via trimesh.

No wgpu here. The renderer uploads a Scene once (meshes, textures) and re-uploads instance transforms only
when ``Scene.version`` changes. Change transforms with ``Scene.set_transform`` so the change is seen.
"""

from __future__ import annotations

import enum
import hashlib
import json
import math
import os
import struct
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ._validate import WrongTypeError, boolean, real, vector
from .bounds import AABB
from .camera import MAX_COORD

__all__ = [
    "Mesh",
    "Material",
    "Scene",
    "SceneLoadError",
    "SceneFileNotFoundError",
    "load",
    "plane",
    "box",
    "sphere",
    "demo_scene",
    "ALPHA_MODES",
]

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")


class SceneLoadError(ValueError):
    """A model file could not be read or holds data the renderer cannot draw."""


# ---- meshes ---------------------------------------------------------------------------------------------------


def compute_vertex_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (a one-off at load time, vectorised).

    Computed on positions centred and scaled to unit size (float64), so the result does not depend on the
    mesh's scale: a micrometre mesh gets the same normals as the metre one (no absolute area floor)."""
    pos = np.asarray(positions, dtype=np.float64)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    scale = float(np.max(hi - lo))
    pos = (pos - (lo + hi) / 2.0) / (scale if scale > 0.0 else 1.0)
    tri = indices.reshape(-1, 3)
    p0, p1, p2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    face_n = np.cross(p1 - p0, p2 - p0)
    n = np.zeros_like(pos)
    for k in range(3):
        np.add.at(n, tri[:, k], face_n)
    return _unit_rows(n)


def _unit_rows(v: np.ndarray, float32_when_safe: bool = False) -> np.ndarray:
    """Rows scaled to unit length (float32) without overflow or underflow; all-zero rows become +Y.

    With ``float32_when_safe`` (normals given by the caller), rows of ordinary magnitude are normalised in float32
    as they always were, so they keep their bits; the rest, and every row without it, in float64."""
    v64 = np.asarray(v, dtype=np.float64)
    m = np.max(np.abs(v64), axis=1, keepdims=True)
    ok = m[:, 0] > 0.0
    scaled = v64 / np.where(ok[:, None], m, 1.0)
    length = np.linalg.norm(scaled, axis=1, keepdims=True)
    out = np.where(ok[:, None], scaled / np.where(ok[:, None], length, 1.0), np.array([0.0, 1.0, 0.0]))
    out = out.astype(np.float32)
    plain = (m[:, 0] > 1e-15) & (m[:, 0] < 1e15) & float32_when_safe
    if plain.any():
        v32 = v64[plain].astype(np.float32)
        out[plain] = v32 / np.linalg.norm(v32, axis=1, keepdims=True)
    return out


_F32_MAX = float(np.finfo(np.float32).max)


def _float_rows(value, what: str, mesh: str, cols: int) -> np.ndarray:
    """(N, cols) float64 from ``value``, finite and within float32's range (the GPU stores float32)."""
    if isinstance(value, (str, bytes)):
        raise WrongTypeError(f"mesh {mesh!r}: {what} must be an (N, {cols}) array of numbers, got a string")
    try:
        arr = np.asarray(value)
        if arr.dtype == object or arr.dtype.kind in "USVbcmM":
            raise TypeError(arr.dtype)
        arr = arr.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        raise WrongTypeError(f"mesh {mesh!r}: {what} must be an (N, {cols}) array of numbers, "
                             f"got {type(value).__name__}") from None
    if arr.size % cols or (arr.ndim > 1 and arr.shape[-1] != cols):
        raise ValueError(f"mesh {mesh!r}: {what} must be an (N, {cols}) array, got shape {arr.shape}")
    arr = arr.reshape(-1, cols)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"mesh {mesh!r} has non-finite (NaN or inf) {what}")
    if np.any(np.abs(arr) > _F32_MAX):
        raise ValueError(f"mesh {mesh!r} has {what} beyond float32's range (|x| <= {_F32_MAX:.3g})")
    return arr


def _index_array(value, mesh: str) -> np.ndarray:
    """Flat int64 indices; floats are accepted only when they hold whole numbers (no silent truncation)."""
    if isinstance(value, (str, bytes)):
        raise WrongTypeError(f"mesh {mesh!r}: indices must be integers, got a string")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise WrongTypeError(f"mesh {mesh!r}: indices must be an array of integers") from None
    if arr.dtype.kind in "iu":
        if arr.dtype == np.uint64 and arr.size and int(arr.max()) > np.iinfo(np.int64).max:
            raise ValueError(f"mesh {mesh!r}: indices must be in [0, 2**32 - 1], got up to {int(arr.max())}")
        return arr.astype(np.int64).reshape(-1)
    if arr.dtype.kind == "f":
        flat = arr.reshape(-1).astype(np.float64)
        if not np.all(np.isfinite(flat)) or np.any(flat != np.round(flat)):
            raise ValueError(f"mesh {mesh!r}: indices must be whole numbers (got non-integer or non-finite floats)")
        if flat.size and np.max(np.abs(flat)) > 2**32:
            raise ValueError(f"mesh {mesh!r}: indices must be in [0, 2**32 - 1]")
        return flat.astype(np.int64)
    if arr.size == 0 and arr.dtype.kind != "b":
        return np.zeros(0, np.int64)
    raise WrongTypeError(f"mesh {mesh!r}: indices must be integers, got dtype {arr.dtype}")


_MESH_GEOMETRY = frozenset({"positions", "normals", "uvs", "indices", "aabb"})


class Mesh:
    """Triangle mesh: positions (N, 3), normals (N, 3), uvs (N, 2), indices (M*3,) uint32.

    UVs follow WebGPU's (and glTF's) convention: (0, 0) is the top-left corner of the texture image (row 0 of
    the array), v grows downward. The loader converts from trimesh's bottom-up convention (see ``load``).

    Missing normals are computed (area-weighted); missing uvs are zero. Non-finite values, values beyond
    float32's range, out-of-range or fractional indices or an index count that is not a multiple of 3 raise
    ``ValueError`` naming the mesh and the array. A renderer uploads a mesh once and ``aabb`` is computed here, so
    the arrays are the mesh's own copies and read-only (writing into one raises ``ValueError``, replacing one
    ``AttributeError``): edit a copy of the arrays and build a new Mesh.
    """

    def __init__(
        self,
        positions: np.ndarray,
        indices: np.ndarray,
        normals: np.ndarray | None = None,
        uvs: np.ndarray | None = None,
        name: str = "mesh",
    ) -> None:
        name = str(name)
        self.name = name
        pos64 = _float_rows(positions, "positions", name, 3)
        idx = _index_array(indices, name)
        if len(pos64) == 0 or len(idx) == 0:
            raise ValueError(f"mesh {name!r} has no vertices or no triangles")
        if len(idx) % 3:
            raise ValueError(f"mesh {name!r}: index count {len(idx)} is not a multiple of 3")
        if idx.min() < 0 or idx.max() >= len(pos64):
            raise ValueError(f"mesh {name!r}: indices must be in [0, {len(pos64) - 1}], "
                             f"got [{idx.min()}, {idx.max()}]")
        pos = pos64.astype(np.float32)
        idx = idx.astype(np.uint32)
        if normals is None:
            nrm = compute_vertex_normals(pos, idx)
        else:
            nrm64 = _float_rows(normals, "normals", name, 3)
            if nrm64.shape != pos.shape:
                raise ValueError(f"mesh {name!r}: normals shape {nrm64.shape} != positions shape {pos.shape}")
            # Zero normals from a file are recomputed from the faces; the rest are scaled to unit length.
            bad = np.max(np.abs(nrm64), axis=1) == 0.0
            nrm = _unit_rows(nrm64, float32_when_safe=True)
            if bad.any():
                nrm[bad] = compute_vertex_normals(pos, idx)[bad]
        if uvs is None:
            uv = np.zeros((len(pos), 2), np.float32)
        else:
            uv = _float_rows(uvs, "uvs", name, 2).astype(np.float32)
            if len(uv) != len(pos):
                raise ValueError(f"mesh {name!r}: {len(uv)} uvs for {len(pos)} vertices")
        # The mesh owns its arrays (copies of the caller's), read-only: a renderer uploads a mesh once and caches
        # its bounds, closedness and plane, so an edit in place would leave the image silently stale.
        arrays = {"positions": pos, "normals": nrm, "uvs": uv, "indices": idx}
        for key, arr in arrays.items():
            arr = np.ascontiguousarray(arr, dtype=np.uint32 if key == "indices" else np.float32)
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)
        # The box of the vertices the triangles use: a stray unused vertex 5e5 m away stretched the shadow range
        # (its default follows the boxes in view) until the mesh's own shadow was under a texel.
        used = np.zeros(len(pos), bool)
        used[idx] = True
        object.__setattr__(self, "aabb", AABB.from_points(pos[used]))

    def __setstate__(self, state: dict) -> None:  # a pickled or copied mesh (a Dask worker's) stays read-only
        for key in ("positions", "normals", "uvs", "indices", "_used_positions"):
            arr = state.get(key)
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)
        self.__dict__.update(state)

    def __setattr__(self, name: str, value) -> None:
        if name in _MESH_GEOMETRY:
            raise AttributeError(f"Mesh.{name} cannot be replaced (a renderer uploads a mesh once): build a new "
                                 f"Mesh from edited copies of the arrays")
        object.__setattr__(self, name, value)

    @property
    def is_closed(self) -> bool:
        """True if the surface is closed and consistently wound once vertices at equal positions are merged:
        every directed edge a->b is matched by exactly one b->a. Light then always meets a front face of a
        closed mesh first, so its back faces can be culled from the shadow pass without changing a shadow."""
        cached = getattr(self, "_is_closed", None)
        if cached is None:
            scale = max(float(np.max(self.aabb.size)), 1e-12)
            used, local = np.unique(self.indices, return_inverse=True)  # the vertices the triangles use
            key = np.round((self.positions[used] - self.aabb.min) / (scale * 1e-6)).astype(np.int64)
            _, remap = np.unique(key, axis=0, return_inverse=True)
            tri = remap.reshape(-1)[local.reshape(-1)].reshape(-1, 3)
            a = tri.reshape(-1)
            b = tri[:, [1, 2, 0]].reshape(-1)
            nondegenerate = a != b
            edges = np.stack([a, b], axis=1)[nondegenerate]
            n = int(remap.max()) + 1
            fwd = edges[:, 0] * n + edges[:, 1]
            rev = edges[:, 1] * n + edges[:, 0]
            fwd_sorted = np.sort(fwd)
            unique_fwd = len(np.unique(fwd_sorted)) == len(fwd_sorted)
            cached = bool(unique_fwd and np.array_equal(fwd_sorted, np.sort(rev)))
            self._is_closed = cached
        return cached

    @property
    def plane(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(point, unit normal) of the plane holding every vertex the triangles use (within 1e-6 of the mesh size),
        else None. A planar mesh cannot shadow itself, nor anything on the light's side of its plane."""
        cached = getattr(self, "_plane", False)
        if cached is False:
            cached = None
            p = self.used_positions()
            centre = p.mean(axis=0)
            scale = float(np.max(self.aabb.size))
            if len(p) >= 3 and scale > 0:
                _, sv, vt = np.linalg.svd(p - centre, full_matrices=False)
                if len(sv) == 3 and sv[1] > 1e-9 * scale:
                    normal = vt[2]
                    if float(np.max(np.abs((p - centre) @ normal))) <= 1e-6 * scale:
                        cached = (centre, normal / np.linalg.norm(normal))
            self._plane = cached
        return cached

    def used_positions(self) -> np.ndarray:
        """(U, 3) float64 positions of the vertices the triangles use (cached; read-only)."""
        cached = getattr(self, "_used_positions", None)
        if cached is None:
            cached = self.positions[np.unique(self.indices)].astype(np.float64)
            cached.setflags(write=False)
            self._used_positions = cached
        return cached

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def triangle_count(self) -> int:
        return len(self.indices) // 3

    def interleaved(self) -> np.ndarray:
        """Vertex buffer contents: position, normal, uv per vertex (32-byte stride, float32)."""
        return np.ascontiguousarray(np.hstack([self.positions, self.normals, self.uvs]), dtype=np.float32)

    def __repr__(self) -> str:
        return f"Mesh({self.name!r}, vertices={self.vertex_count}, triangles={self.triangle_count})"


MAX_EMISSIVE = 1e6  # linear radiance; the same float32 headroom as light.MAX_INTENSITY


def _check_base_color(v):
    bc = vector(v, "base_color", sizes=(3, 4), lo=0.0, hi=1.0, what="linear values (RGB or RGBA)")
    return tuple(float(x) for x in (np.append(bc, 1.0) if len(bc) == 3 else bc))


def _check_alpha_mode(v):
    if isinstance(v, enum.Enum):
        v = v.value
    if not isinstance(v, str):
        raise WrongTypeError(f"alpha_mode must be one of {ALPHA_MODES}, got {v!r}")
    mode = v.upper()
    if mode not in ALPHA_MODES:
        raise ValueError(f"alpha_mode must be one of {ALPHA_MODES}, got {v!r}")
    return mode


def _check_texture(v):
    if v is None:
        return None
    arr = _as_rgba8(v, "base_color_texture")
    if isinstance(v, np.ndarray) and np.may_share_memory(arr, v):
        arr = arr.copy()  # the material owns its pixels: the caller's array stays writable and unshared
    arr.setflags(write=False)
    return arr


_MATERIAL_CHECKS = {
    "base_color": _check_base_color,
    "metallic": lambda v: real(v, "metallic", 0.0, 1.0),
    "roughness": lambda v: real(v, "roughness", 0.0, 1.0),
    "base_color_texture": _check_texture,
    "alpha_mode": _check_alpha_mode,
    "alpha_cutoff": lambda v: real(v, "alpha_cutoff", 0.0, 1.0),
    "double_sided": lambda v: boolean(v, "double_sided"),
    "emissive": lambda v: tuple(float(x) for x in vector(v, "emissive", lo=0.0, hi=MAX_EMISSIVE,
                                                        what="linear radiance values")),
    "name": str,
}


@dataclass
class Material:
    """PBR metallic-roughness material (glTF 2.0 subset).

    ``base_color`` is a linear RGB or RGBA factor, each in [0, 1] (glTF's baseColorFactor; 8-bit colours must be
    divided by 255). ``base_color_texture`` is an (H, W, 4) uint8 sRGB image (alpha in channel 3; 3-channel,
    grey, float [0, 1] (clamped; NaN or inf refused) and 16-bit images are converted) or None; the final base
    colour is texture x ``base_color``. ``alpha_mode`` is 'OPAQUE', 'MASK' (alpha test at ``alpha_cutoff``) or
    'BLEND' (alpha-blended over opaque surfaces, drawn last; casts no shadow). ``metallic``, ``roughness`` and
    ``alpha_cutoff`` are in [0, 1], ``emissive`` is linear RGB radiance in [0, 1e6], ``double_sided`` is True or
    False.

    Every field is validated on construction and on assignment (a bad value raises ``ValueError`` naming the
    field, the material unchanged) and bumps ``version``, so a renderer that already drew the material uploads
    the change. The texture array is read-only: assign a new image to change it.
    """

    base_color: Sequence[float] = (0.8, 0.8, 0.8, 1.0)
    metallic: float = 0.0
    roughness: float = 0.6
    base_color_texture: np.ndarray | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    emissive: Sequence[float] = (0.0, 0.0, 0.0)
    name: str = "material"

    def __setattr__(self, name: str, value) -> None:
        check = _MATERIAL_CHECKS.get(name)
        if check is None:
            if name.startswith("_"):
                object.__setattr__(self, name, value)
                return
            raise AttributeError(f"Material has no field {name!r}; fields are: {', '.join(_MATERIAL_CHECKS)}")
        object.__setattr__(self, name, check(value))
        d = self.__dict__
        d["_version"] = d.get("_version", 0) + 1
        if name == "base_color_texture":
            d["_texture_version"] = d.get("_texture_version", 0) + 1

    @property
    def version(self) -> int:
        """Counts assignments to fields (the renderer re-uploads a material whose version changed)."""
        return self.__dict__.get("_version", 0)

    @property
    def texture_version(self) -> int:
        """Counts assignments to ``base_color_texture`` (the renderer re-creates the texture then)."""
        return self.__dict__.get("_texture_version", 0)


def _as_rgba8(image, name: str) -> np.ndarray:
    """An (H, W, 4) uint8 copy or view of ``image``: a PIL image, or an (H, W) / (H, W, 1-4) array of uint8,
    uint16 (65535 = white), float in [0, 1] or bool."""
    if hasattr(image, "convert"):  # a PIL image
        image = np.asarray(image.convert("RGBA"))
    if isinstance(image, (str, bytes)) or image is None:
        raise WrongTypeError(f"{name} must be an (H, W, 3|4) image array or a PIL image, got {image!r:.60}")
    try:
        arr = np.asarray(image)
    except (TypeError, ValueError):
        raise WrongTypeError(f"{name} must be an (H, W, 3|4) image array, got {type(image).__name__}") from None
    if arr.ndim == 3 and arr.shape[2] in (1, 2):  # grey, grey + alpha
        grey = arr[..., :1]
        alpha = arr[..., 1:2] if arr.shape[2] == 2 else None
        arr = np.concatenate([grey, grey, grey] + ([alpha] if alpha is not None else []), axis=2)
    if arr.ndim == 2:
        arr = np.stack([arr] * 3, axis=-1)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must be an (H, W) or (H, W, 1-4) image of at least 1 x 1 pixels, got shape "
                         f"{np.shape(image)}")
    if arr.dtype != np.uint8:
        if arr.dtype == np.bool_:
            arr = arr.astype(np.uint8) * np.uint8(255)
        elif np.issubdtype(arr.dtype, np.floating):
            if not np.all(np.isfinite(arr)):  # was turned black in silence
                raise ValueError(f"{name}: a float image must hold finite values (0 to 1), got NaN or inf")
            arr = np.clip(arr.astype(np.float64) * 255.0 + 0.5, 0, 255).astype(np.uint8)  # [0, 1], clamped
        elif arr.dtype == np.uint16:  # a 16-bit image: 65535 is white, not 255
            arr = ((arr.astype(np.uint32) + 128) // 257).astype(np.uint8)
        elif arr.dtype.kind in "iu":
            arr = np.clip(arr, 0, 255).astype(np.uint8)
        else:
            raise WrongTypeError(f"{name} must hold numbers (uint8, uint16, float or bool), got dtype {arr.dtype}")
    if arr.shape[2] == 3:
        arr = np.concatenate([arr, np.full(arr.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(arr)


# ---- scene ----------------------------------------------------------------------------------------------------


def _as_matrix(m, what: str) -> np.ndarray:
    if isinstance(m, (str, bytes)) or m is None:
        raise WrongTypeError(f"{what} must be a 4x4 matrix of numbers, got {m!r:.60}")
    try:
        t = np.asarray(m)
        if t.dtype == object or t.dtype.kind in "USVbcmM":
            raise TypeError(t.dtype)
        t = t.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        raise WrongTypeError(f"{what} must be a 4x4 matrix of numbers, got {type(m).__name__}") from None
    if t.shape != (4, 4):
        raise ValueError(f"{what} must be a 4x4 matrix, got shape {t.shape}")
    return t


def axis_aligned(linear: np.ndarray) -> np.ndarray:
    """(K,) whether each (K, 3, 3) linear part maps the axes onto axes (one non-zero per row: scales, mirrors,
    axis swaps): then a transformed box is the transformed mesh's own box."""
    return np.all(np.count_nonzero(linear, axis=2) <= 1, axis=1)


def _is_degenerate(linear: np.ndarray) -> bool:
    """True when the 3x3 part squashes some direction to (nearly) nothing, relative to its largest scale:
    a zero-scale (hidden) node, or a singular matrix. Relative, so a 1e-6 uniform scale is fine."""
    sv = np.linalg.svd(linear, compute_uv=False)
    return bool(sv[0] == 0.0 or sv[-1] <= sv[0] * 1e-12)


def _check_transform(m, what: str) -> np.ndarray:
    """A finite, affine, non-singular 4x4 world transform (float64 copy)."""
    t = _as_matrix(m, what)
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{what} must be finite (it holds NaN or inf)")
    if np.any(np.abs(t) > _F32_MAX):
        raise ValueError(f"{what} has entries beyond float32's range (|x| <= {_F32_MAX:.3g}); the GPU stores float32")
    if np.max(np.abs(t[3] - (0.0, 0.0, 0.0, 1.0))) > 1e-9:
        raise ValueError(f"{what} must be affine: its last row must be (0, 0, 0, 1), got {tuple(t[3])} "
                         "(a transposed, column-major matrix has its translation there)")
    if _is_degenerate(t[:3, :3]):
        raise ValueError(f"{what} is singular (zero scale along some axis, relative to its largest scale)")
    t = t.copy()
    t[3] = (0.0, 0.0, 0.0, 1.0)
    return t


class _SceneItems(list):
    """Scene.meshes / Scene.materials: a list that refuses changes in place. A renderer uploads the meshes and
    materials once and follows a scene by its ``version``; an entry replaced or removed behind its back left the
    image stale (found by an outside robustness check)."""

    _name = "items"

    def _refuse(self, *args, **kwargs):
        raise TypeError(f"Scene.{self._name} cannot be changed in place (a renderer uploads them once): add meshes "
                        "and materials with Scene.add, change a material through its fields, or build a new Scene")

    __setitem__ = __delitem__ = __iadd__ = __imul__ = _refuse
    append = extend = insert = pop = remove = clear = sort = reverse = _refuse

    def __reduce__(self):  # pickled (Dask workers) as a plain copy of the entries
        return (_scene_items, (list(self), self._name))


def _scene_items(items, name: str) -> _SceneItems:
    out = _SceneItems(items)
    out._name = name
    return out


@dataclass(eq=False)
class Scene:
    """Meshes, materials and instances. One mesh drawn many times is one instanced draw.

    ``version`` changes whenever an instance is added or moved (``add``, ``set_transform``) or a material's field
    is assigned, so renderers know what to upload again.
    """

    meshes: list[Mesh] = field(default_factory=list)
    materials: list[Material] = field(default_factory=list)
    name: str = "scene"

    def __post_init__(self) -> None:
        for what, items, cls in (("meshes", self.meshes, Mesh), ("materials", self.materials, Material)):
            if isinstance(items, (str, bytes)) or not hasattr(items, "__iter__"):
                raise WrongTypeError(f"{what} must be a list of wgpu_csm.{cls.__name__}, got {type(items).__name__}")
            for i, item in enumerate(items):
                if not isinstance(item, cls):
                    raise WrongTypeError(f"{what}[{i}] must be a wgpu_csm.{cls.__name__}, got {type(item).__name__}")
        object.__setattr__(self, "meshes", _scene_items(self.meshes, "meshes"))
        object.__setattr__(self, "materials", _scene_items(self.materials, "materials"))
        self.name = str(self.name)
        self._mesh_ids: list[int] = []
        self._material_ids: list[int] = []
        self._transforms: list[np.ndarray] = []
        self._mesh_index: dict[int, int] = {id(m): i for i, m in enumerate(self.meshes)}
        self._material_index: dict[int, int] = {id(m): i for i, m in enumerate(self.materials)}
        self._version = 0
        self._cache: dict[str, object] = {}

    def __setstate__(self, state: dict) -> None:
        # A pickled copy's meshes and materials are new objects: the index by id() is rebuilt (the old ids would
        # add a second copy of a mesh already there, or match an unrelated object).
        self.__dict__.update(state)
        self.__dict__["_mesh_index"] = {id(m): i for i, m in enumerate(self.meshes)}
        self.__dict__["_material_index"] = {id(m): i for i, m in enumerate(self.materials)}

    def __setattr__(self, name: str, value) -> None:
        if name in ("meshes", "materials") and "_mesh_ids" in self.__dict__:
            raise AttributeError(f"Scene.{name} cannot be replaced (a renderer uploads them once): build a new Scene")
        object.__setattr__(self, name, value)

    @property
    def version(self) -> int:
        """Changes on every instance change and every material field assignment (a sum of counters that only
        grow, so it never repeats)."""
        return self._version + sum(m.version for m in self.materials)

    # -- building
    def _mesh_id(self, mesh: Mesh) -> int:
        i = self._mesh_index.get(id(mesh))
        if i is None:
            i = len(self.meshes)
            list.append(self.meshes, mesh)
            self._mesh_index[id(mesh)] = i
        return i

    def _material_id(self, material: Material) -> int:
        i = self._material_index.get(id(material))
        if i is None:
            i = len(self.materials)
            list.append(self.materials, material)
            self._material_index[id(material)] = i
        return i

    def add(self, mesh: Mesh, material: Material | None = None, transform=None) -> int:
        """Add an instance of ``mesh`` (with ``material``, default grey) at ``transform`` (4x4, affine, finite,
        non-singular); returns its id. Everything is checked before the scene changes."""
        if not isinstance(mesh, Mesh):
            raise WrongTypeError(f"mesh must be a wgpu_csm.Mesh, got {type(mesh).__name__}")
        if material is not None and not isinstance(material, Material):
            raise WrongTypeError(f"material must be a wgpu_csm.Material or None, got {type(material).__name__}")
        t = np.eye(4) if transform is None else _check_transform(transform, "transform")
        mat = material if material is not None else self._default_material()
        mi, ma = self._mesh_id(mesh), self._material_id(mat)
        self._mesh_ids.append(mi)
        self._material_ids.append(ma)
        self._transforms.append(t)
        self._touch()
        return len(self._transforms) - 1

    def _default_material(self) -> Material:
        mat = self._cache.get("default_material")
        if mat is None:
            mat = Material(name="default")
            self._cache["default_material"] = mat
        return mat  # type: ignore[return-value]

    def add_ground(self, size_factor: float = 4.0, material: Material | None = None) -> int:
        """Add a ground plane under the model, sized and placed from its box; returns its instance index
        (``wgpu_csm.add_ground``)."""
        from .ground import add_ground

        return add_ground(self, size_factor, material)

    def set_transform(self, instance: int, transform) -> None:
        """Move one instance (4x4 world transform, checked as in ``add``)."""
        if isinstance(instance, (bool, np.bool_)) or not isinstance(instance, (int, np.integer)):
            raise WrongTypeError(f"instance must be an integer id from Scene.add, got {instance!r}")
        if not 0 <= instance < len(self._transforms):
            raise IndexError(f"instance must be in [0, {len(self._transforms) - 1}], got {instance}")
        self._transforms[int(instance)] = _check_transform(transform, "transform")
        self._touch()

    def _touch(self) -> None:
        self._version += 1
        for key in ("transforms", "aabb", "instance_aabbs", "instance_vertex_aabbs"):
            self._cache.pop(key, None)

    # -- queries
    @property
    def instance_count(self) -> int:
        return len(self._transforms)

    @property
    def mesh_ids(self) -> np.ndarray:
        return np.asarray(self._mesh_ids, dtype=np.int64)

    @property
    def material_ids(self) -> np.ndarray:
        return np.asarray(self._material_ids, dtype=np.int64)

    @property
    def transforms(self) -> np.ndarray:
        """(K, 4, 4) world transforms (read-only view; use set_transform to change one)."""
        t = self._cache.get("transforms")
        if t is None:
            t = np.array(self._transforms).reshape(-1, 4, 4)
            t.setflags(write=False)
            self._cache["transforms"] = t
        return t  # type: ignore[return-value]

    def instance_vertex_aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """The tight world-space boxes of all instances, (lo (K, 3), hi (K, 3)): of their transformed vertices.

        ``instance_aabbs`` (what the renderer culls with every frame) transforms each mesh's box, which a rotated
        instance inflates (a sphere turned 45 degrees gains 20 % of its radius below it); placing a ground under a
        model, finding it again or framing the model needs the model's own extent. Where a transform keeps the axes
        the transformed mesh box is exact; the vertices of the other instances are transformed once per transform
        (``turned_vertex_boxes``)."""
        cached = self._cache.get("instance_vertex_aabbs")
        if cached is None:
            lo, hi = (a.copy() for a in self.instance_aabbs())
            turned = np.flatnonzero(~axis_aligned(self.transforms[:, :3, :3])) if len(lo) else []
            if len(turned):
                lo[turned], hi[turned] = self.turned_vertex_boxes(turned)
            cached = (lo, hi)
            self._cache["instance_vertex_aabbs"] = cached
        return cached  # type: ignore[return-value]

    def turned_vertex_boxes(self, which) -> tuple[np.ndarray, np.ndarray]:
        """The vertex boxes of instances ``which`` (their transformed mesh boxes are not exact), each computed once
        per (mesh, transform) and kept while that instance keeps its transform (``add`` and ``set_transform`` of
        other instances leave it)."""
        boxes = self.__dict__.setdefault("_vertex_box_cache", {})
        t, ids = self.transforms, self.mesh_ids
        lo, hi = np.zeros((len(which), 3)), np.zeros((len(which), 3))
        for j, i in enumerate(which):
            key = (int(ids[i]), t[i].tobytes())
            box = boxes.get(key)
            if box is None:
                world = self.meshes[int(ids[i])].used_positions() @ t[i, :3, :3].T + t[i, :3, 3]
                box = boxes[key] = (world.min(axis=0), world.max(axis=0))
            lo[j], hi[j] = box
        if len(boxes) > 4 * max(len(t), 64):  # transforms that are gone (an animation): start the cache over
            boxes.clear()
        return lo, hi

    def instance_aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space boxes of all instances: (lo (K, 3), hi (K, 3)), vectorised over instances (each mesh's box
        transformed: exact where the transform keeps the axes, conservative where it turns them;
        ``instance_vertex_aabbs`` gives the tight ones)."""
        cached = self._cache.get("instance_aabbs")
        if cached is None:
            if not self._transforms:
                cached = (np.zeros((0, 3)), np.zeros((0, 3)))
            else:
                local = np.array([m.aabb.corners() for m in self.meshes])  # (Nm, 8, 3)
                corners = local[self.mesh_ids]  # (K, 8, 3)
                t = self.transforms
                world = np.einsum("kij,kcj->kci", t[:, :3, :3], corners) + t[:, None, :3, 3]
                cached = (world.min(axis=1), world.max(axis=1))
            self._cache["instance_aabbs"] = cached
        return cached  # type: ignore[return-value]

    @property
    def aabb(self) -> AABB:
        """World bounds of every instance (empty for an empty scene)."""
        box = self._cache.get("aabb")
        if box is None:
            lo, hi = self.instance_aabbs()
            box = AABB.empty() if len(lo) == 0 else AABB(lo.min(axis=0), hi.max(axis=0))
            self._cache["aabb"] = box
        return box  # type: ignore[return-value]

    def to_trimesh(self, include_blend: bool | None = None, as_scene: bool = False):
        """This scene in trimesh form, with UVs converted back to trimesh's bottom-up convention.

        ``as_scene=False`` (default): one world-space ``trimesh.Trimesh`` with UVs (for ray casting and quick
        exports; BLEND materials left out unless ``include_blend``). ``as_scene=True``: a ``trimesh.Scene`` with one
        geometry per (mesh, material) pair, one node per instance and PBR materials (textures, factors, alpha
        mode, cutoff, double-sidedness, emissive), BLEND included unless ``include_blend=False``:
        ``scene.to_trimesh(as_scene=True).export("out.glb")`` writes a glTF that ``load`` reads back with the same
        positions, normals, UVs, textures and transforms (factors to trimesh's 8 bits).
        """
        import trimesh

        if as_scene:
            return self._to_trimesh_scene(True if include_blend is None else bool(include_blend))
        verts, faces, uvs, base = [], [], [], 0
        for mi, ma, t in zip(self._mesh_ids, self._material_ids, self._transforms, strict=True):
            if self.materials[ma].alpha_mode == "BLEND" and not include_blend:
                continue
            mesh = self.meshes[mi]
            verts.append(mesh.positions.astype(np.float64) @ t[:3, :3].T + t[:3, 3])
            faces.append(mesh.indices.reshape(-1, 3).astype(np.int64) + base)
            uvs.append(_uv_to_trimesh(mesh.uvs))
            base += mesh.vertex_count
        if not verts:
            return trimesh.Trimesh()
        return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False,
                               visual=trimesh.visual.TextureVisuals(uv=np.concatenate(uvs)))

    def _to_trimesh_scene(self, include_blend: bool):
        import trimesh
        from PIL import Image

        out = trimesh.Scene()
        geometry: dict[tuple[int, int], str] = {}
        pbr: dict[int, object] = {}
        for k, (mi, ma, t) in enumerate(zip(self._mesh_ids, self._material_ids, self._transforms, strict=True)):
            mat = self.materials[ma]
            if mat.alpha_mode == "BLEND" and not include_blend:
                continue
            if ma not in pbr:
                tex = mat.base_color_texture
                pbr[ma] = trimesh.visual.material.PBRMaterial(
                    name=mat.name,
                    baseColorFactor=list(mat.base_color),
                    metallicFactor=mat.metallic,
                    roughnessFactor=mat.roughness,
                    baseColorTexture=None if tex is None else Image.fromarray(np.array(tex), "RGBA"),
                    alphaMode=mat.alpha_mode,
                    alphaCutoff=mat.alpha_cutoff if mat.alpha_mode == "MASK" else None,
                    doubleSided=mat.double_sided,
                    emissiveFactor=list(mat.emissive) if any(mat.emissive) else None,
                )
            node = f"instance_{k}"
            key = (int(mi), int(ma))
            if key not in geometry:
                mesh = self.meshes[mi]
                geom = trimesh.Trimesh(
                    mesh.positions.astype(np.float64), mesh.indices.reshape(-1, 3).astype(np.int64),
                    vertex_normals=mesh.normals.astype(np.float64), process=False,
                    visual=trimesh.visual.TextureVisuals(uv=_uv_to_trimesh(mesh.uvs), material=pbr[ma]),
                )
                added = out.add_geometry(geom, geom_name=f"{mesh.name}_{len(geometry)}", node_name=node, transform=t)
                geometry[key] = out.graph[added][1]  # add_geometry returns the node; the geometry's name is here
            else:
                out.graph.update(frame_from=out.graph.base_frame, frame_to=node, matrix=t, geometry=geometry[key])
        return out

    # -- loading
    @staticmethod
    def from_trimesh(obj, name: str = "scene") -> Scene:
        """Build a Scene from a ``trimesh.Trimesh`` or ``trimesh.Scene``, keeping the node hierarchy's world
        transforms, shared geometry (instanced) and PBR materials. UVs are converted from trimesh's bottom-up
        convention to WebGPU's top-down one; nodes with a zero (degenerate) scale, glTF's way of hiding a node,
        are left out. Problems raise ``SceneLoadError``."""
        return _scene_from_trimesh(obj, str(name), source=None, exact_uvs=None)


def _uv_to_trimesh(uv: np.ndarray) -> np.ndarray:
    """Mesh (top-down, WebGPU/glTF) UVs -> trimesh's (bottom-up, OpenGL/OBJ) ones; exact in float64 for every
    float32 v >= 2**-29 (1 - v needs at most 53 bits), and trimesh's glTF export flips it back exactly."""
    out = uv.astype(np.float64)
    out[:, 1] = 1.0 - out[:, 1]
    return out


def _uv_from_trimesh(uv: np.ndarray) -> np.ndarray:
    out = np.asarray(uv, dtype=np.float64)[:, :2].copy()
    out[:, 1] = 1.0 - out[:, 1]
    return out


def _uv_key(trimesh_uv: np.ndarray) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(trimesh_uv, dtype=np.float32).tobytes(), digest_size=16).digest()


_LOADING: dict[str, tuple[dict, bytes | None]] = {}  # the file ``load`` is reading, parsed once for its checks


def _gltf_document(path: str) -> tuple[dict, bytes | None]:
    """A glTF/GLB file's JSON document and its GLB binary chunk (None for .gltf); raises on a malformed file.
    While ``load`` reads a file, its document is parsed once for all of the loader's checks (``_LOADING``)."""
    cached = _LOADING.get(path)  # (get: another thread's load of the same file may end meanwhile)
    if cached is not None:
        return cached
    with open(path, "rb") as fh:
        data = fh.read()
    if data[:4] != b"glTF":
        return json.loads(data), None
    doc, bin_chunk, offset = None, None, 12
    while offset + 8 <= len(data):
        length, kind = struct.unpack_from("<II", data, offset)
        if offset + 8 + length > len(data):
            raise ValueError(f"a chunk at byte {offset} declares {length} bytes, past the file's end ({len(data)})")
        chunk = data[offset + 8:offset + 8 + length]
        offset += 8 + length
        if kind == 0x4E4F534A and doc is None:
            doc = json.loads(chunk)
        elif kind == 0x004E4942 and bin_chunk is None:
            bin_chunk = chunk
    if not isinstance(doc, dict):
        raise ValueError("no JSON chunk")
    return doc, bin_chunk


def _gltf_uri_bytes(path: str, uri: str | None, bin_chunk: bytes | None) -> bytes | None:
    """The bytes a glTF buffer or image ``uri`` names: the GLB chunk (no uri), a data URI, or a file beside ``path``;
    raises when it cannot be read."""
    if uri is None:
        return bin_chunk
    if uri.startswith("data:"):
        import base64

        return base64.b64decode(uri.split(",", 1)[1])
    from urllib.parse import unquote

    with open(os.path.join(os.path.dirname(path), unquote(uri)), "rb") as fh:
        return fh.read()


def _gltf_base_color_factors(path: str) -> dict:
    """{"names": [each glTF material's name or None], "factors": (M, 4) their baseColorFactor as written}; empty
    where the file cannot be read."""
    try:
        doc, _ = _gltf_document(path)
        mats = doc.get("materials", [])
        factors = [(m.get("pbrMetallicRoughness") or {}).get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]) for m in mats]
        return {"names": [m.get("name") if isinstance(m.get("name"), str) else None for m in mats],
                "factors": np.array(factors, np.float64).reshape(len(mats), 4)}
    except Exception:  # noqa: BLE001 - trimesh read the file; without this its 8-bit factors stay
        return {}


def _written_factor(factors: dict, name, eight_bit: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The file's own baseColorFactor for a material trimesh loaded with 8 bits of it (``eight_bit``, 0-255: a
    dark 0.002 became 0.0039): the one written value, among the file's materials of that name (or unnamed ones,
    which trimesh names itself), that rounds to those 8 bits; ``fallback`` when none or several differ."""
    if not factors:
        return fallback
    names, written = factors["names"], factors["factors"]
    same_name = np.array([n == name or n is None for n in names], bool)
    near = np.all(np.abs(np.clip(written, 0.0, 1.0) * 255.0 - eight_bit) <= 1.0, axis=1) & same_name
    candidates = np.unique(written[near], axis=0)
    return candidates[0] if len(candidates) == 1 else fallback


# glTF extensions whose effect reaches the Scene (trimesh converts specular-glossiness to metallic-roughness).
_GLTF_EXTENSIONS_APPLIED = frozenset({"KHR_materials_pbrSpecularGlossiness"})
_GLTF_REPEAT = 10497


def _gltf_unsupported(doc: dict) -> dict[str, list[str]]:
    """What a glTF document uses that changes its look and that the renderer does not draw: {feature: the
    materials (or primitives) using it}. Animations, skins and morph targets are not listed: the file's static
    pose is what a still renderer draws."""
    found: dict[str, list[str]] = {}

    def note(feature: str, where: str) -> None:
        found.setdefault(feature, [])
        if where not in found[feature]:
            found[feature].append(where)

    textures, samplers, accessors = doc.get("textures", []), doc.get("samplers", []), doc.get("accessors", [])
    used = {prim.get("material") for mesh in doc.get("meshes", []) for prim in mesh.get("primitives", [])}
    beyond_unit = set()  # materials drawn with UVs whose declared range leaves 0..1 (where a wrap mode shows)
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            acc = accessors[prim["attributes"]["TEXCOORD_0"]] if "TEXCOORD_0" in prim.get("attributes", {}) else {}
            kind = _UV_COMPONENTS.get(acc.get("componentType"))
            full = kind[2] if kind is not None and kind[2] is not None and acc.get("normalized") else 1.0
            lo, hi = acc.get("min", [0.0, 0.0]), acc.get("max", [full, full])  # (as stored: integers if normalized)
            if min(lo) / full < 0.0 or max(hi) / full > 1.0:
                beyond_unit.add(prim.get("material"))
            for name, index in [*prim.get("attributes", {}).items(), ("indices", prim.get("indices"))]:
                if isinstance(index, int) and 0 <= index < len(accessors) and "sparse" in accessors[index]:
                    note("sparse accessors (their base values are drawn)", f"{name} of mesh {mesh.get('name') or '?'}")
    for i, mat in enumerate(doc.get("materials", [])):
        if i not in used or not isinstance(mat, dict):
            continue
        name = str(mat.get("name") or f"material {i}")
        pbr = mat.get("pbrMetallicRoughness") or {}
        for key in ("metallicRoughnessTexture",):
            if key in pbr:
                note(f"{key} (its factors alone)", name)
        for key in ("normalTexture", "occlusionTexture", "emissiveTexture"):
            if key in mat:
                note(key, name)
        base = pbr.get("baseColorTexture")
        if isinstance(base, dict):
            if base.get("texCoord", 0) != 0:
                note("baseColorTexture.texCoord other than 0 (TEXCOORD_0 is used)", name)
            if "KHR_texture_transform" in (base.get("extensions") or {}):
                note("KHR_texture_transform", name)
            try:
                sampler = samplers[textures[base["index"]]["sampler"]]
            except (KeyError, IndexError, TypeError):
                sampler = {}
            wraps = sampler.get("wrapS", _GLTF_REPEAT) != _GLTF_REPEAT or \
                sampler.get("wrapT", _GLTF_REPEAT) != _GLTF_REPEAT
            if wraps and i in beyond_unit:
                note("texture wrap other than REPEAT (UVs beyond 0..1 repeat)", name)
        for ext in mat.get("extensions") or {}:
            if ext not in _GLTF_EXTENSIONS_APPLIED:
                note(ext, name)
    for m, mesh in enumerate(doc.get("meshes", [])):
        for prim in mesh.get("primitives", []):
            if "COLOR_0" in prim.get("attributes", {}):
                note("vertex colours (COLOR_0)", str(mesh.get("name") or f"mesh {m}"))
    for ext in doc.get("extensionsUsed", []):
        if ext not in _GLTF_EXTENSIONS_APPLIED and ext not in found:
            note(ext, "the file")
    return found


def _warn_unsupported_gltf(path: str) -> None:
    """Warn, naming them, about the glTF features of a file that change its look and that are not drawn: trimesh
    drops them in silence (a stone textured as metal by its metallicRoughnessTexture rendered as plain metal)."""
    try:
        doc, _ = _gltf_document(path)
        found = _gltf_unsupported(doc)
    except Exception:  # noqa: BLE001 - trimesh read the file; this check is only a warning
        return
    if found:
        parts = [f"{feature} ({', '.join(w[:3])}{' ...' if len(w) > 3 else ''})" for feature, w in found.items()]
        warnings.warn(f"{path}: drawn without these glTF features, which wgpu-csm does not support: "
                      + "; ".join(parts), stacklevel=3)


def _gltf_resolver(path: str):
    """trimesh's file resolver for a .gltf's buffers and images, which also reads a URI's percent-encoding (glTF
    URIs are RFC 3986: a file 'a b.bin' is written 'a%20b.bin'; trimesh looked for 'a%20b.bin' and failed, or
    dropped the texture in silence)."""
    from urllib.parse import unquote

    from trimesh.resolvers import FilePathResolver

    class _Resolver(FilePathResolver):
        def get(self, name: str):
            try:
                return super().get(name)
            except FileNotFoundError:
                if unquote(name) == name:
                    raise
                return super().get(unquote(name))

    return _Resolver(path)


def _warn_lost_textures(path: str) -> None:
    """Warn, naming them, about a glTF file's materials whose base colour texture cannot be decoded (a missing or
    broken image, a bad index): trimesh drops such a texture silently, and the model would render untextured
    unnoticed. Each texture is decoded here on its own, from the file's JSON."""
    import io

    from PIL import Image

    try:
        doc, bin_chunk = _gltf_document(path)
    except Exception:  # noqa: BLE001 - trimesh read the file; this check is only a warning
        return
    textures, images, views = doc.get("textures", []), doc.get("images", []), doc.get("bufferViews", [])
    used = {prim.get("material") for mesh in doc.get("meshes", []) for prim in mesh.get("primitives", [])}
    lost = []
    for i, mat in enumerate(doc.get("materials", [])):
        ref = (mat.get("pbrMetallicRoughness") or {}).get("baseColorTexture")
        if i not in used or not isinstance(ref, dict):
            continue
        try:
            image = images[textures[ref["index"]]["source"]]
            if "bufferView" in image:
                view = views[image["bufferView"]]
                buf = _gltf_uri_bytes(path, doc["buffers"][view["buffer"]].get("uri"), bin_chunk)
                start = int(view.get("byteOffset", 0))
                data = buf[start:start + int(view["byteLength"])]
            else:
                data = _gltf_uri_bytes(path, image["uri"], bin_chunk)
            Image.open(io.BytesIO(data)).load()
        except Exception:  # noqa: BLE001 - any failure means the renderer gets no texture
            lost.append(str(mat.get("name") or f"material {i}"))
    if lost:
        warnings.warn(f"{path}: the base colour texture of {len(lost)} material(s) cannot be read (a missing or "
                      f"broken image, or a bad index): {', '.join(lost[:8])}{' ...' if len(lost) > 8 else ''} "
                      "render with their base colour factor only", stacklevel=3)


# glTF accessor component types a TEXCOORD may use: (dtype, bytes, the integer that means 1.0; None: float).
_UV_COMPONENTS = {5126: ("<f4", 4, None), 5121: ("u1", 1, 255), 5123: ("<u2", 2, 65535)}


def _gltf_texcoords(path: str) -> dict[bytes, np.ndarray]:
    """TEXCOORD_0 arrays of a glTF/GLB file exactly as stored, keyed by what trimesh makes of them.

    trimesh flips glTF's top-down v into its bottom-up convention in float32 (``1 - v``), which rounds for
    v < 0.5, so flipping back cannot recover the file's bits. The loader looks each trimesh UV array up here
    and, when found, uses the file's own values (glTF's convention is already WebGPU's). Float32 VEC2 accessors
    and normalized unsigned byte / short ones (core glTF 2.0, which trimesh passes on as the raw integers: the UVs
    came out 255 or 65535 times too large) are read, without sparse storage; anything else (or any parse problem)
    falls back to the flip.
    """
    try:
        doc, bin_chunk = _gltf_document(path)
        buffers = [_gltf_uri_bytes(path, b.get("uri"), bin_chunk) for b in doc.get("buffers", [])]
        wanted = {
            prim["attributes"]["TEXCOORD_0"]
            for mesh in doc.get("meshes", []) for prim in mesh.get("primitives", [])
            if "TEXCOORD_0" in prim.get("attributes", {})
        }
        found: dict[bytes, np.ndarray | None] = {}
        for ai in sorted(wanted):
            acc = doc["accessors"][ai]
            kind = _UV_COMPONENTS.get(acc.get("componentType"))
            if kind is None or acc.get("type") != "VEC2" or "sparse" in acc or "bufferView" not in acc:
                continue
            dtype, size, full = kind
            if full is not None and not acc.get("normalized", False):
                continue  # integer UVs must be normalized (glTF 2.0, 3.7.2.1)
            view = doc["bufferViews"][acc["bufferView"]]
            buf = buffers[view["buffer"]]
            count, stride = int(acc["count"]), int(view.get("byteStride") or 2 * size)
            start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
            if buf is None or count < 1 or start + (count - 1) * stride + 2 * size > len(buf):
                continue
            raw = np.ndarray((count, 2), dtype=dtype, buffer=buf, offset=start, strides=(stride, size)).copy()
            as_trimesh = raw.copy()
            if full is None:
                exact = raw.astype(np.float32)
                as_trimesh[:, 1] = np.float32(1.0) - as_trimesh[:, 1]  # trimesh's own flip, in float32
            else:
                exact = (raw.astype(np.float64) / full).astype(np.float32)
                as_trimesh[:, 1] = 1.0 - as_trimesh[:, 1]  # trimesh's flip of the raw integers, as it does it
            key = _uv_key(as_trimesh)
            if key in found and (found[key] is None or not np.array_equal(found[key], exact)):
                found[key] = None  # two different arrays look the same after the flip: use neither
            else:
                found[key] = exact
        return {k: v for k, v in found.items() if v is not None}
    except Exception:  # noqa: BLE001 - a file trimesh could read but this reader cannot: fall back to the flip
        return {}


def _scene_from_trimesh(obj, name: str, source: str | None, exact_uvs: dict | None, gltf: bool = False,
                        factors: dict | None = None) -> Scene:
    """``gltf``: the scene is a glTF file's (its primitives without normals get flat ones, as glTF requires);
    ``factors``: its materials' base colour factors as written (``_gltf_base_color_factors``)."""
    import trimesh

    where = source or name
    scene = Scene(name=name)
    if isinstance(obj, trimesh.Trimesh):
        obj = trimesh.Scene(obj)
    if not isinstance(obj, trimesh.Scene):
        raise SceneLoadError(f"{where}: expected a trimesh Trimesh or Scene, got {type(obj).__name__}")
    by_geometry: dict[str, tuple[Mesh, Material]] = {}
    hidden = 0
    for node in obj.graph.nodes_geometry:
        transform, geom_name = obj.graph[node]
        geom = obj.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # point clouds and paths have nothing to shade
        try:
            t = _as_matrix(transform, "transform")
            if not np.all(np.isfinite(t)) or np.any(np.abs(t) > _F32_MAX):
                _check_transform(t, "transform")  # raises, saying which
            if _is_degenerate(t[:3, :3]):
                # glTF hides a node by scaling it to zero; a node squashed flat has no normals either.
                if np.any(t[:3, :3] != 0.0):
                    warnings.warn(f"{where}: node {node!r} has a singular (flattened) transform and is left out",
                                  stacklevel=3)
                hidden += 1
                continue
            t = _check_transform(t, "transform")
        except ValueError as exc:
            raise SceneLoadError(f"{where}: node {node!r} has a bad transform: {exc}") from None
        if geom_name not in by_geometry:
            by_geometry[geom_name] = (_mesh_from_trimesh(geom, geom_name, where, exact_uvs, gltf),
                                      _material_from_trimesh(geom, where, factors))
        mesh, mat = by_geometry[geom_name]
        scene.add(mesh, mat, t)
    coloured = [] if gltf else [str(g) for g, geom in obj.geometry.items() if _varying_vertex_colours(geom)]
    if coloured:  # (a glTF file's COLOR_0 is named by _warn_unsupported_gltf)
        warnings.warn(f"{where}: vertex colours are not drawn (each mesh takes one colour, its main one): "
                      f"{', '.join(coloured[:8])}{' ...' if len(coloured) > 8 else ''}", stacklevel=3)
    if scene.instance_count == 0:
        if hidden:
            raise SceneLoadError(f"{where}: every node with a mesh is hidden (zero scale; {hidden} nodes)")
        raise SceneLoadError(f"{where}: contains no triangle meshes")
    return scene


def _varying_vertex_colours(geom) -> bool:
    import trimesh

    visual = getattr(geom, "visual", None)
    if not isinstance(visual, trimesh.visual.ColorVisuals) or visual.kind != "vertex":
        return False
    colours = np.asarray(visual.vertex_colors)
    return len(colours) > 1 and bool(np.any(colours != colours[0]))


def _mesh_from_trimesh(geom, name: str, where: str = "", exact_uvs: dict | None = None,
                       flat_if_no_normals: bool = False) -> Mesh:
    """``flat_if_no_normals``: a glTF primitive without normals gets flat ones (trimesh keeps a file's normals in
    its cache, and computes smooth ones on demand otherwise)."""
    uv = getattr(geom.visual, "uv", None)
    if uv is not None:
        uv = np.asarray(uv)
        if uv.ndim != 2 or uv.shape[1] < 2 or len(uv) != len(geom.vertices) or uv.dtype.kind not in "fiu":
            uv = None  # UVs that do not match the vertices: the mesh is drawn untextured rather than refused
        else:
            exact = exact_uvs.get(_uv_key(uv[:, :2])) if exact_uvs else None
            # trimesh's convention is bottom-up for every format (it flips glTF's top-down v on import; OBJ and
            # PLY already store bottom-up v, as OpenGL does), the Mesh's is top-down (WebGPU, glTF): flip back.
            uv = exact if exact is not None and len(exact) == len(uv) else _uv_from_trimesh(uv)
    if flat_if_no_normals and "vertex_normals" not in geom._cache:
        # glTF 2.0: "When normals are not specified, client implementations MUST calculate flat normals"
        # (trimesh would make smooth ones). Each triangle gets vertices of its own, so its normal is its face's.
        faces = np.asarray(geom.faces).reshape(-1)
        vertices = np.asarray(geom.vertices)[faces]
        uv = None if uv is None else uv[faces]
        try:
            return Mesh(vertices, np.arange(len(faces)), normals=None, uvs=uv, name=str(name))
        except ValueError as exc:
            raise SceneLoadError(f"{where}: {exc}" if where else str(exc)) from None
    try:
        # trimesh keeps normals from the file and computes them otherwise.
        normals = np.asarray(geom.vertex_normals)
    except Exception:  # noqa: BLE001 - broken meshes raise assorted errors; Mesh recomputes normals itself
        normals = None
    try:
        return Mesh(geom.vertices, geom.faces, normals=normals, uvs=uv, name=str(name))
    except ValueError as exc:
        try:  # the file's normals may be the broken part: the Mesh computes its own
            mesh = Mesh(geom.vertices, geom.faces, normals=None, uvs=uv, name=str(name))
        except ValueError as exc2:
            raise SceneLoadError(f"{where}: {exc2}" if where else str(exc2)) from None
        if normals is not None:
            warnings.warn(f"{where}: mesh {name!r}: {exc}; normals recomputed", stacklevel=4)
        return mesh


def _material_from_trimesh(geom, where: str = "", factors: dict | None = None) -> Material:
    try:
        return _material_from_trimesh_unchecked(geom, factors or {})
    except ValueError as exc:
        mat = getattr(geom.visual, "material", None)
        label = getattr(mat, "name", None) or "material"
        raise SceneLoadError(f"{where + ': ' if where else ''}material {label!r}: {exc}") from None


def _material_from_trimesh_unchecked(geom, factors: dict) -> Material:
    import trimesh

    visual = geom.visual
    mat = getattr(visual, "material", None)
    if isinstance(mat, trimesh.visual.material.PBRMaterial):
        factor = mat.baseColorFactor
        if factor is None:
            factor = (1.0, 1.0, 1.0, 1.0)
        else:
            raw = np.asarray(factor)
            factor = np.asarray(factor, dtype=np.float64)
            if raw.dtype.kind in "ui" or factor.max() > 1.0:
                factor = factor / 255.0
            if raw.dtype.kind in "ui" and raw.size == 4:
                factor = _written_factor(factors, mat.name, raw.astype(np.float64).reshape(-1), factor)
        tex = mat.baseColorTexture
        emissive = getattr(mat, "emissiveFactor", None)
        return Material(
            base_color=_factor_rgba(factor),
            metallic=1.0 if mat.metallicFactor is None else float(mat.metallicFactor),
            roughness=1.0 if mat.roughnessFactor is None else float(mat.roughnessFactor),
            base_color_texture=None if tex is None else _as_rgba8(tex, "baseColorTexture"),
            alpha_mode=mat.alphaMode or "OPAQUE",
            alpha_cutoff=0.5 if mat.alphaCutoff is None else float(mat.alphaCutoff),
            double_sided=bool(mat.doubleSided),
            emissive=(0.0, 0.0, 0.0) if emissive is None else tuple(float(v) for v in np.reshape(emissive, 3)),
            name=str(mat.name or "material"),
        )
    if isinstance(mat, trimesh.visual.material.SimpleMaterial):
        diffuse = np.asarray(mat.diffuse, dtype=np.float64) / 255.0
        tex = mat.image
        return Material(
            base_color=_srgb_to_linear(diffuse[:3]).tolist() + [float(diffuse[3])],
            base_color_texture=None if tex is None else _as_rgba8(tex, "image"),
            name=str(getattr(mat, "name", None) or "material"),
        )
    if isinstance(visual, trimesh.visual.ColorVisuals) and visual.defined:
        rgba = np.asarray(visual.main_color, dtype=np.float64) / 255.0
        return Material(base_color=_srgb_to_linear(rgba[:3]).tolist() + [float(rgba[3])])
    return Material()


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _factor_rgba(factor) -> list[float]:
    # glTF baseColorFactor is already linear (trimesh only rescales it to 0-1): pad to RGBA, clamp to [0, 1].
    f = np.asarray(factor, dtype=np.float64).reshape(-1)
    if f.shape == (3,):
        f = np.append(f, 1.0)
    return [float(v) for v in np.clip(np.nan_to_num(f), 0.0, 1.0)]


def _check_gltf_container(path: str) -> tuple[dict, bytes | None]:
    """The file's ``_gltf_document``; refuse, naming the file, a .gltf that is not JSON or a .glb whose container is
    broken (trimesh reported such a file as a FileNotFoundError for a 'model.gltf' the user never named)."""
    try:
        return _gltf_document(path)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        with open(path, "rb") as fh:
            binary = fh.read(4) == b"glTF"
        what = ("its GLB JSON chunk is not valid JSON" if binary else
                "not a GLB file (its header is not 'glTF')" if path.lower().endswith(".glb") else "not glTF JSON")
        raise SceneLoadError(f"could not read {path}: {what}: {exc}") from None
    except (ValueError, struct.error, RecursionError) as exc:
        raise SceneLoadError(f"could not read {path}: a broken glTF container: {exc}") from None


def _check_extent(scene: Scene, path: str) -> None:
    """Refuse a model reaching beyond the coordinates a camera can take (camera.MAX_COORD): nothing could frame it,
    and the failure would name a camera position instead of the file."""
    box = scene.aabb
    reach = float(np.max(np.abs(np.concatenate([box.min, box.max]))))
    if reach > MAX_COORD:
        raise SceneLoadError(f"{path}: the model reaches {reach:.3g} m from the origin; wgpu-csm renders scenes "
                             f"within +-{MAX_COORD:.0e} m (the range of a camera's position): scale it down")


def _obj_lines(path: str, *keywords: str) -> list[tuple[str, str]]:
    """(keyword, rest of line) for the lines of an OBJ / MTL text starting with one of ``keywords`` or ``newmtl``,
    in file order."""
    with open(path, "rb") as fh:
        text = fh.read().decode("utf-8", errors="replace")
    out = []
    for line in text.splitlines():
        parts = line.strip().split(None, 1)
        if parts and (parts[0] in keywords or parts[0] == "newmtl"):
            out.append((parts[0], parts[1].strip() if len(parts) > 1 else ""))
    return out


def _warn_lost_obj_materials(path: str, scene: Scene) -> None:
    """Warn, naming them, about an OBJ's material libraries (mtllib) that cannot be found and diffuse textures
    (map_Kd) that did not reach their material: trimesh skips both silently (an image it cannot read, and also one
    whose line carries options such as ``-s``), and the model would render grey or untextured unnoticed."""
    folder = os.path.dirname(path)
    untextured = {m.name for m in scene.materials if m.base_color_texture is None}
    lost = []
    try:
        for _, lib in _obj_lines(path, "mtllib"):
            mtl = os.path.join(folder, lib)
            if not lib:
                continue
            if not os.path.isfile(mtl):
                lost.append(f"material library {lib!r} (not found)")
                continue
            material = None
            for key, rest in _obj_lines(mtl, "map_Kd"):
                if key == "newmtl":
                    material = rest
                elif material in untextured:
                    lost.append(f"texture {rest!r} of material {material!r}")
    except OSError:
        return  # trimesh read the file; this check is only a warning
    if lost:
        warnings.warn(f"{path}: cannot read {', '.join(lost[:8])}{' ...' if len(lost) > 8 else ''}: those "
                      "materials render without them", stacklevel=3)


def _untint_placeholder_textures(path: str, ext: str, scene: Scene) -> None:
    """A textured material that names no diffuse colour shows its texture as it is (base colour white): trimesh
    gives it its placeholder grey (102/255, 0.133 linear), which darkened the texture to 13 %. That is every
    textured PLY (the format has no diffuse colour), and an OBJ material with a ``map_Kd`` but no ``Kd``."""
    if ext == "ply":
        plain = {m.name for m in scene.materials}
    else:
        plain = set()
        try:
            for _, lib in _obj_lines(path, "mtllib"):
                mtl = os.path.join(os.path.dirname(path), lib)
                if not lib or not os.path.isfile(mtl):
                    continue
                keys: dict[str, set] = {}
                material = None
                for key, rest in _obj_lines(mtl, "Kd", "map_Kd"):
                    if key == "newmtl":
                        material = rest
                    keys.setdefault(material, set()).add(key)
                plain |= {name for name, seen in keys.items() if "map_Kd" in seen and "Kd" not in seen}
        except OSError:
            return
    for m in scene.materials:
        if m.name in plain and m.base_color_texture is not None and \
                np.allclose(m.base_color[:3], _srgb_to_linear(np.full(3, 102.0 / 255.0)), atol=1e-6):
            m.base_color = (1.0, 1.0, 1.0, m.base_color[3])


class SceneFileNotFoundError(SceneLoadError, FileNotFoundError):
    """The model file does not exist (a SceneLoadError and a FileNotFoundError)."""


def load(path: str | os.PathLike, name: str | None = None) -> Scene:
    """Load a glTF/GLB, OBJ, PLY (or anything trimesh reads) into a Scene.

    Every failure raises ``SceneLoadError`` naming the file: missing (also a ``FileNotFoundError``), a folder,
    an unsupported format, unreadable or garbage bytes, no triangle meshes, only hidden nodes, a NaN transform,
    NaN vertices, out-of-range material factors. Nodes scaled to zero (glTF's way of hiding a node) are left
    out. UVs come out in WebGPU's top-down convention for every format (see ``Mesh``); for glTF they are the
    file's own float32 values, bit for bit.
    """
    import trimesh

    try:
        p = os.fspath(path)
    except TypeError:
        raise SceneLoadError(f"path must be a file path (str or os.PathLike), got {path!r:.80}") from None
    if isinstance(p, bytes):
        p = os.fsdecode(p)
    if not os.path.exists(p):
        raise SceneFileNotFoundError(f"model file not found: {p}")
    if not os.path.isfile(p):
        raise SceneLoadError(f"{p}: not a file")
    ext = os.path.splitext(p)[1].lower().lstrip(".")
    formats = trimesh.available_formats()
    if ext not in formats:
        shown = ", ".join(sorted(f for f in formats if f.isalnum()))
        raise SceneLoadError(f"{p}: unsupported format {ext or '(no extension)'!r}; trimesh reads: {shown}")
    if ext in ("glb", "gltf"):
        _LOADING[p] = _check_gltf_container(p)
    try:
        return _load_checked(p, ext, name)
    finally:
        _LOADING.pop(p, None)


def _load_checked(p: str, ext: str, name: str | None) -> Scene:
    """``load`` once the path is known to be a readable file of a format trimesh reads."""
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trimesh warns on odd files it still reads; errors are raised below
            resolver = _gltf_resolver(p) if ext == "gltf" else None
            obj = trimesh.load(p, force="scene", process=False, resolver=resolver)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for broken files
        raise SceneLoadError(f"could not read {p}: {type(exc).__name__}: {exc}") from None
    exact = _gltf_texcoords(p) if ext in ("glb", "gltf") else None
    try:
        gltf = ext in ("glb", "gltf")
        scene = _scene_from_trimesh(obj, name or os.path.basename(p), source=p, exact_uvs=exact, gltf=gltf,
                                    factors=_gltf_base_color_factors(p) if gltf else None)
        _check_extent(scene, p)
        if ext in ("glb", "gltf"):
            _warn_lost_textures(p)
            _warn_unsupported_gltf(p)
        elif ext == "obj":
            _warn_lost_obj_materials(p, scene)
        if ext in ("obj", "ply"):
            _untint_placeholder_textures(p, ext, scene)
        return scene
    except SceneLoadError:
        raise
    except Exception as exc:  # noqa: BLE001 - lazily decoded data (images, normals) fails here, not in load()
        raise SceneLoadError(f"could not read {p}: {type(exc).__name__}: {exc}") from exc


# ---- procedural builders --------------------------------------------------------------------------------------


def _sizes(size, count: int, allowed: tuple[int, ...]) -> np.ndarray:
    """``size`` (one number or ``allowed`` many) broadcast to ``count`` positive finite float32-range values."""
    s = vector(size, "size", sizes=(1,) + allowed, what="numbers > 0 (metres)")
    s = np.broadcast_to(s, (count,)) if len(s) == 1 else s
    if np.any(s <= 0) or np.any(s > _F32_MAX):
        raise ValueError(f"size must be > 0 and <= {_F32_MAX:.3g} (metres), got {size!r}")
    return s


def plane(size: float | Sequence[float] = 10.0, name: str = "plane") -> Mesh:
    """A horizontal quad in the XZ plane centred at the origin, facing +Y; ``size`` is one side or (x, z)."""
    sx, sz = (float(v) for v in _sizes(size, 2, (2,)))
    hx, hz = sx / 2, sz / 2
    pos = [[-hx, 0, -hz], [-hx, 0, hz], [hx, 0, hz], [hx, 0, -hz]]
    nrm = [[0, 1, 0]] * 4
    uv = [[0, 0], [0, 1], [1, 1], [1, 0]]
    return Mesh(pos, [0, 1, 2, 0, 2, 3], nrm, uv, name=name)


def box(size: float | Sequence[float] = 1.0, name: str = "box") -> Mesh:
    """An axis-aligned box centred at the origin with flat face normals (24 vertices); ``size`` is one edge or
    (x, y, z)."""
    s = _sizes(size, 3, (3,)) / 2.0
    pos, nrm, uv, idx = [], [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u_axis, v_axis = [a for a in range(3) if a != axis]
            u = np.zeros(3)
            v = np.zeros(3)
            u[u_axis], v[v_axis] = 1.0, 1.0
            if np.dot(np.cross(u, v), n) < 0:
                u, v = v, u
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append((n + a * u + b * v) * s)
                nrm.append(n)
                uv.append(((a + 1) / 2, (1 - b) / 2))
            idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return Mesh(np.array(pos), idx, np.array(nrm), np.array(uv), name=name)


def sphere(radius: float = 0.5, segments: int = 32, rings: int = 16, name: str = "sphere") -> Mesh:
    """A UV sphere centred at the origin with smooth normals."""
    radius = real(radius, "radius", 0.0, _F32_MAX, lo_open=True, unit="metres")
    for what, v, lo in (("segments", segments, 3), ("rings", rings, 2)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise WrongTypeError(f"{what} must be an integer in [{lo}, 4096], got {v!r}")
        if not lo <= v <= 4096:
            raise ValueError(f"{what} must be an integer in [{lo}, 4096], got {v!r}")
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    n = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    uv = np.stack([p / (2 * np.pi), t / np.pi], axis=-1).reshape(-1, 2)
    r, s = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = (r * (segments + 1) + s).ravel()
    b = a + segments + 1
    tris = np.stack([a, b, b + 1, a, b + 1, a + 1], axis=-1).reshape(-1, 3)
    pos = n * radius
    # Drop the zero-area triangles that touch a pole twice.
    area = np.linalg.norm(np.cross(pos[tris[:, 1]] - pos[tris[:, 0]], pos[tris[:, 2]] - pos[tris[:, 0]]), axis=1)
    idx = tris[area > 1e-12 * radius * radius].reshape(-1)
    return Mesh(pos, idx, n, uv, name=name)


def translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def demo_scene() -> Scene:
    """The default demo: a 24 m ground plane, boxes, spheres and a tall thin post (no files needed)."""
    scene = Scene(name="demo")
    ground = Material(base_color=(0.4, 0.4, 0.38, 1.0), roughness=0.9, name="ground")
    red = Material(base_color=(0.8, 0.12, 0.1, 1.0), roughness=0.45, name="red")
    blue = Material(base_color=(0.1, 0.25, 0.8, 1.0), roughness=0.35, name="blue")
    gold = Material(base_color=(1.0, 0.78, 0.34, 1.0), metallic=1.0, roughness=0.3, name="gold")
    white = Material(base_color=(0.85, 0.85, 0.85, 1.0), roughness=0.5, name="white")
    scene.add(plane(24.0), ground)
    cube = box(1.0)
    scene.add(cube, red, translate(-1.5, 0.5, 0.0))
    scene.add(cube, blue, translate(1.2, 0.5, -1.6) @ _rot_y(0.6))
    scene.add(box((0.6, 2.4, 0.6)), white, translate(2.6, 1.2, 0.8))
    ball = sphere(0.6)
    scene.add(ball, gold, translate(0.2, 0.6, 1.2))
    scene.add(ball, white, translate(-3.2, 0.6, -2.2))
    scene.add(box((0.08, 3.0, 0.08)), white, translate(-0.6, 1.5, -3.0))
    return scene


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m
