"""Scene description: meshes, PBR metallic-roughness materials, instances, world bounds; loading via trimesh.

No wgpu here. The renderer uploads a Scene once (meshes, textures) and re-uploads instance transforms only
when ``Scene.version`` changes. Change transforms with ``Scene.set_transform`` so the change is seen.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .bounds import AABB

__all__ = [
    "Mesh",
    "Material",
    "Scene",
    "SceneLoadError",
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
    """Area-weighted vertex normals (a one-off at load time, vectorised)."""
    tri = indices.reshape(-1, 3)
    p0, p1, p2 = positions[tri[:, 0]], positions[tri[:, 1]], positions[tri[:, 2]]
    face_n = np.cross(p1 - p0, p2 - p0)
    n = np.zeros_like(positions, dtype=np.float64)
    for k in range(3):
        np.add.at(n, tri[:, k], face_n)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    fallback = np.array([0.0, 1.0, 0.0])
    return np.where(length > 1e-20, n / np.maximum(length, 1e-30), fallback).astype(np.float32)


class Mesh:
    """Triangle mesh: positions (N, 3), normals (N, 3), uvs (N, 2), indices (M*3,) uint32.

    Missing normals are computed (area-weighted); missing uvs are zero. Non-finite values, out-of-range
    indices or an index count that is not a multiple of 3 raise ``ValueError``.
    """

    def __init__(
        self,
        positions: np.ndarray,
        indices: np.ndarray,
        normals: np.ndarray | None = None,
        uvs: np.ndarray | None = None,
        name: str = "mesh",
    ) -> None:
        self.name = name
        pos = np.ascontiguousarray(np.asarray(positions, dtype=np.float32).reshape(-1, 3))
        idx = np.asarray(indices).reshape(-1)
        if len(pos) == 0 or len(idx) == 0:
            raise ValueError(f"mesh {name!r} has no vertices or no triangles")
        if len(idx) % 3:
            raise ValueError(f"mesh {name!r}: index count {len(idx)} is not a multiple of 3")
        if not np.all(np.isfinite(pos)):
            raise ValueError(f"mesh {name!r} has non-finite (NaN or inf) vertex positions")
        if idx.min() < 0 or idx.max() >= len(pos):
            raise ValueError(f"mesh {name!r}: indices must be in [0, {len(pos) - 1}]")
        idx = np.ascontiguousarray(idx.astype(np.uint32))
        if normals is None:
            nrm = compute_vertex_normals(pos, idx)
        else:
            nrm = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
            if nrm.shape != pos.shape:
                raise ValueError(f"mesh {name!r}: normals shape {nrm.shape} != positions shape {pos.shape}")
            if not np.all(np.isfinite(nrm)):
                raise ValueError(f"mesh {name!r} has non-finite normals")
            length = np.linalg.norm(nrm, axis=1, keepdims=True)
            bad = length[:, 0] < 1e-12
            if bad.any():  # zero normals from a file: recompute those from the faces
                nrm = nrm.copy()
                nrm[bad] = compute_vertex_normals(pos, idx)[bad]
                length = np.linalg.norm(nrm, axis=1, keepdims=True)
            nrm = nrm / length
        if uvs is None:
            uv = np.zeros((len(pos), 2), np.float32)
        else:
            uv = np.asarray(uvs, dtype=np.float32).reshape(-1, 2)
            if len(uv) != len(pos):
                raise ValueError(f"mesh {name!r}: {len(uv)} uvs for {len(pos)} vertices")
            if not np.all(np.isfinite(uv)):
                raise ValueError(f"mesh {name!r} has non-finite uvs")
        self.positions = pos
        self.normals = np.ascontiguousarray(nrm, dtype=np.float32)
        self.uvs = np.ascontiguousarray(uv)
        self.indices = idx
        self.aabb = AABB.from_points(pos)

    @property
    def is_closed(self) -> bool:
        """True if the surface is closed and consistently wound once vertices at equal positions are merged:
        every directed edge a->b is matched by exactly one b->a. Light then always meets a front face of a
        closed mesh first, so its back faces can be culled from the shadow pass without changing a shadow."""
        cached = getattr(self, "_is_closed", None)
        if cached is None:
            scale = max(float(np.max(self.aabb.size)), 1e-12)
            key = np.round(self.positions / (scale * 1e-6)).astype(np.int64)
            _, remap = np.unique(key, axis=0, return_inverse=True)
            tri = remap.reshape(-1)[self.indices].reshape(-1, 3)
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


@dataclass
class Material:
    """PBR metallic-roughness material (glTF 2.0 subset).

    ``base_color_texture`` is an (H, W, 4) uint8 sRGB image (alpha in channel 3) or None; the final base
    colour is texture x ``base_color`` (linear RGBA factor). ``alpha_mode`` is 'OPAQUE', 'MASK' (alpha test
    at ``alpha_cutoff``) or 'BLEND' (alpha-blended over opaque surfaces, drawn last; casts no shadow).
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

    def __post_init__(self) -> None:
        bc = np.asarray(self.base_color, dtype=np.float64).reshape(-1)
        if bc.shape == (3,):
            bc = np.append(bc, 1.0)
        if bc.shape != (4,) or not np.all(np.isfinite(bc)) or np.any(bc < 0):
            raise ValueError(f"base_color must be 3 or 4 finite values >= 0, got {self.base_color!r}")
        self.base_color = tuple(float(v) for v in bc)
        for fname in ("metallic", "roughness", "alpha_cutoff"):
            v = float(getattr(self, fname))
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{fname} must be in [0, 1], got {getattr(self, fname)!r}")
            setattr(self, fname, v)
        mode = str(self.alpha_mode).upper()
        if mode not in ALPHA_MODES:
            raise ValueError(f"alpha_mode must be one of {ALPHA_MODES}, got {self.alpha_mode!r}")
        self.alpha_mode = mode
        em = np.asarray(self.emissive, dtype=np.float64).reshape(-1)
        if em.shape != (3,) or not np.all(np.isfinite(em)) or np.any(em < 0):
            raise ValueError(f"emissive must be 3 finite values >= 0, got {self.emissive!r}")
        self.emissive = tuple(float(v) for v in em)
        if self.base_color_texture is not None:
            self.base_color_texture = _as_rgba8(self.base_color_texture, "base_color_texture")
        self.double_sided = bool(self.double_sided)


def _as_rgba8(image, name: str) -> np.ndarray:
    if hasattr(image, "convert"):  # a PIL image
        image = np.asarray(image.convert("RGBA"))
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = np.stack([arr] * 3 + [np.full_like(arr, 255)], axis=-1)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must be an (H, W, 3|4) image, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        if np.issubdtype(arr.dtype, np.floating):
            arr = np.clip(np.nan_to_num(arr) * 255.0 + 0.5, 0, 255).astype(np.uint8)
        else:
            arr = np.clip(arr, 0, 255).astype(np.uint8)
    if arr.shape[2] == 3:
        arr = np.concatenate([arr, np.full(arr.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(arr)


# ---- scene ----------------------------------------------------------------------------------------------------


def _check_transform(m, what: str) -> np.ndarray:
    t = np.asarray(m, dtype=np.float64)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ValueError(f"{what} must be a finite 4x4 matrix")
    if abs(np.linalg.det(t[:3, :3])) < 1e-12:
        raise ValueError(f"{what} is singular (zero scale)")
    return t


@dataclass(eq=False)
class Scene:
    """Meshes, materials and instances. One mesh drawn many times is one instanced draw."""

    meshes: list[Mesh] = field(default_factory=list)
    materials: list[Material] = field(default_factory=list)
    name: str = "scene"

    def __post_init__(self) -> None:
        self._mesh_ids: list[int] = []
        self._material_ids: list[int] = []
        self._transforms: list[np.ndarray] = []
        self._mesh_index: dict[int, int] = {id(m): i for i, m in enumerate(self.meshes)}
        self._material_index: dict[int, int] = {id(m): i for i, m in enumerate(self.materials)}
        self.version = 0
        self._cache: dict[str, object] = {}

    # -- building
    def _mesh_id(self, mesh: Mesh) -> int:
        i = self._mesh_index.get(id(mesh))
        if i is None:
            if not isinstance(mesh, Mesh):
                raise TypeError(f"mesh must be a wgpu_csm.Mesh, got {type(mesh).__name__}")
            i = len(self.meshes)
            self.meshes.append(mesh)
            self._mesh_index[id(mesh)] = i
        return i

    def _material_id(self, material: Material) -> int:
        i = self._material_index.get(id(material))
        if i is None:
            if not isinstance(material, Material):
                raise TypeError(f"material must be a wgpu_csm.Material, got {type(material).__name__}")
            i = len(self.materials)
            self.materials.append(material)
            self._material_index[id(material)] = i
        return i

    def add(self, mesh: Mesh, material: Material | None = None, transform=None) -> int:
        """Add an instance of ``mesh`` (with ``material``, default grey) at ``transform`` (4x4); returns its id."""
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

    def set_transform(self, instance: int, transform) -> None:
        """Move one instance (4x4 world transform)."""
        if not 0 <= instance < len(self._transforms):
            raise IndexError(f"instance must be in [0, {len(self._transforms) - 1}], got {instance}")
        self._transforms[instance] = _check_transform(transform, "transform")
        self._touch()

    def _touch(self) -> None:
        self.version += 1
        for key in ("transforms", "aabb", "instance_aabbs"):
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

    def instance_aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space boxes of all instances: (lo (K, 3), hi (K, 3)), vectorised over instances."""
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

    def to_trimesh(self, include_blend: bool = False):
        """The whole scene as one world-space ``trimesh.Trimesh`` (BLEND materials left out unless asked)."""
        import trimesh

        verts, faces, base = [], [], 0
        for mi, ma, t in zip(self._mesh_ids, self._material_ids, self._transforms, strict=True):
            if self.materials[ma].alpha_mode == "BLEND" and not include_blend:
                continue
            mesh = self.meshes[mi]
            verts.append(mesh.positions.astype(np.float64) @ t[:3, :3].T + t[:3, 3])
            faces.append(mesh.indices.reshape(-1, 3).astype(np.int64) + base)
            base += mesh.vertex_count
        if not verts:
            return trimesh.Trimesh()
        return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)

    # -- loading
    @staticmethod
    def from_trimesh(obj, name: str = "scene") -> Scene:
        """Build a Scene from a ``trimesh.Trimesh`` or ``trimesh.Scene``, keeping the node hierarchy's world
        transforms, shared geometry (instanced) and PBR materials."""
        import trimesh

        scene = Scene(name=name)
        if isinstance(obj, trimesh.Trimesh):
            obj = trimesh.Scene(obj)
        if not isinstance(obj, trimesh.Scene):
            raise SceneLoadError(f"expected a trimesh Trimesh or Scene, got {type(obj).__name__}")
        by_geometry: dict[str, tuple[Mesh, Material]] = {}
        for node in obj.graph.nodes_geometry:
            transform, geom_name = obj.graph[node]
            geom = obj.geometry[geom_name]
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue  # point clouds and paths have nothing to shade
            if geom_name not in by_geometry:
                by_geometry[geom_name] = (_mesh_from_trimesh(geom, geom_name), _material_from_trimesh(geom))
            mesh, mat = by_geometry[geom_name]
            scene.add(mesh, mat, transform)
        if scene.instance_count == 0:
            raise SceneLoadError(f"{name!r} contains no triangle meshes")
        return scene


def _mesh_from_trimesh(geom, name: str) -> Mesh:
    uv = getattr(geom.visual, "uv", None)
    try:
        # trimesh keeps normals from the file and computes them otherwise.
        normals = np.asarray(geom.vertex_normals)
    except Exception:  # noqa: BLE001 - broken meshes raise assorted errors; Mesh recomputes normals itself
        normals = None
    try:
        return Mesh(geom.vertices, geom.faces, normals=normals, uvs=uv, name=str(name))
    except ValueError as exc:
        raise SceneLoadError(str(exc)) from None


def _material_from_trimesh(geom) -> Material:
    import trimesh

    visual = geom.visual
    mat = getattr(visual, "material", None)
    if isinstance(mat, trimesh.visual.material.PBRMaterial):
        factor = mat.baseColorFactor
        if factor is None:
            factor = (1.0, 1.0, 1.0, 1.0)
        else:
            factor = np.asarray(factor, dtype=np.float64)
            if factor.dtype.kind in "ui" or factor.max() > 1.0:
                factor = factor / 255.0
        tex = mat.baseColorTexture
        return Material(
            base_color=_factor_rgba(factor),
            metallic=1.0 if mat.metallicFactor is None else float(mat.metallicFactor),
            roughness=1.0 if mat.roughnessFactor is None else float(mat.roughnessFactor),
            base_color_texture=None if tex is None else _as_rgba8(tex, "baseColorTexture"),
            alpha_mode=mat.alphaMode or "OPAQUE",
            alpha_cutoff=0.5 if mat.alphaCutoff is None else float(mat.alphaCutoff),
            double_sided=bool(mat.doubleSided),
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
    # glTF baseColorFactor is already linear (trimesh only rescales it to 0-1): pad to RGBA, clamp negatives.
    f = np.asarray(factor, dtype=np.float64).reshape(-1)
    if f.shape == (3,):
        f = np.append(f, 1.0)
    return [float(v) for v in np.clip(f, 0.0, None)]


def load(path: str | os.PathLike, name: str | None = None) -> Scene:
    """Load a glTF/GLB, OBJ, PLY (or anything trimesh reads) into a Scene.

    Raises ``FileNotFoundError`` for a missing file and ``SceneLoadError`` for an unreadable or empty one.
    """
    import trimesh

    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FileNotFoundError(f"model file not found: {p}")
    try:
        obj = trimesh.load(p, force="scene", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for broken files
        raise SceneLoadError(f"could not read {p}: {type(exc).__name__}: {exc}") from None
    return Scene.from_trimesh(obj, name=name or os.path.basename(p))


# ---- procedural builders --------------------------------------------------------------------------------------


def plane(size: float | Sequence[float] = 10.0, name: str = "plane") -> Mesh:
    """A horizontal quad in the XZ plane centred at the origin, facing +Y."""
    sx, sz = (float(size), float(size)) if np.isscalar(size) else (float(size[0]), float(size[1]))
    if not (sx > 0 and sz > 0 and math.isfinite(sx) and math.isfinite(sz)):
        raise ValueError(f"size must be > 0 and finite, got {size!r}")
    hx, hz = sx / 2, sz / 2
    pos = [[-hx, 0, -hz], [-hx, 0, hz], [hx, 0, hz], [hx, 0, -hz]]
    nrm = [[0, 1, 0]] * 4
    uv = [[0, 0], [0, 1], [1, 1], [1, 0]]
    return Mesh(pos, [0, 1, 2, 0, 2, 3], nrm, uv, name=name)


def box(size: float | Sequence[float] = 1.0, name: str = "box") -> Mesh:
    """An axis-aligned box centred at the origin with flat face normals (24 vertices)."""
    s = np.broadcast_to(np.asarray(size, dtype=np.float64), (3,)) / 2.0
    if not np.all(s > 0) or not np.all(np.isfinite(s)):
        raise ValueError(f"size must be > 0 and finite, got {size!r}")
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
    if not (radius > 0 and math.isfinite(radius)):
        raise ValueError(f"radius must be > 0 and finite, got {radius!r}")
    if segments < 3 or rings < 2:
        raise ValueError(f"segments must be >= 3 and rings >= 2, got {segments}, {rings}")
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
