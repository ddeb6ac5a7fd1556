"""GPU copies of a Scene: vertex/index buffers per mesh, material textures and records, instance records.

Built once per scene; instance and material records are re-uploaded only when ``Scene.version`` (it counts
instance changes and material field assignments) or the render origin changes; a material whose
``base_color_texture`` was assigned gets a new texture and bind group. Instance transforms stay float64 on the
CPU; the GPU gets them relative to the render origin (a point near the camera), so a scene placed at 1e7 m keeps
float32 precision where it is seen. Textures larger than the device's ``max-texture-dimension-2d`` are
downscaled on upload, with a warning naming the texture and the limit.
"""

from __future__ import annotations

import warnings

import numpy as np
import wgpu
from PIL import Image

from ..drawlist import DrawGroups, build_groups
from ..layouts import ALPHA_MODE_CODES, INSTANCE, MATERIAL, MATERIAL_STRIDE, MAX_LAYERS, column_major
from ..scene import Scene

__all__ = ["SceneGpu", "create_buffer", "mip_chain", "fit_texture"]

BU = wgpu.BufferUsage


def create_buffer(device, label: str, size: int, usage) -> wgpu.GPUBuffer:
    return device.create_buffer(label=label, size=max(int(size), 16), usage=usage)


def mip_chain(image: np.ndarray) -> list[np.ndarray]:
    """Box-filtered mip levels of an RGBA8 image down to 1x1 (done once at upload time)."""
    levels = [image]
    h, w = image.shape[:2]
    pil = Image.fromarray(image, "RGBA")
    while w > 1 or h > 1:
        w, h = max(1, w // 2), max(1, h // 2)
        pil = pil.resize((w, h), Image.Resampling.BOX)
        levels.append(np.asarray(pil))
    return levels


def fit_texture(image: np.ndarray, limit: int, label: str) -> np.ndarray:
    """``image`` downscaled (box filter, aspect kept) so neither side exceeds ``limit``, with a warning naming
    the texture and the limit; unchanged when it fits. Box filtering averages the texels each new one covers:
    the result is what the GPU's own mip level of that size would show."""
    h, w = image.shape[:2]
    if max(w, h) <= limit:
        return image
    scale = limit / max(w, h)
    nw, nh = max(1, min(limit, round(w * scale))), max(1, min(limit, round(h * scale)))
    warnings.warn(
        f"texture {label!r} is {w}x{h}, larger than this device's max-texture-dimension-2d ({limit}); "
        f"downscaled to {nw}x{nh} on upload",
        stacklevel=4,
    )
    return np.asarray(Image.fromarray(np.ascontiguousarray(image), "RGBA").resize((nw, nh), Image.Resampling.BOX))


class SceneGpu:
    """Everything the passes need to draw one Scene."""

    def __init__(self, device, scene: Scene, material_layout, sampler) -> None:
        self.device = device
        self._material_layout, self._sampler = material_layout, sampler
        self.max_texture_size = int(device.limits["max-texture-dimension-2d"])
        self.meshes = []
        self.mesh_closed = np.array([m.is_closed for m in scene.meshes], dtype=bool)
        for mesh in scene.meshes:
            vb = device.create_buffer_with_data(data=mesh.interleaved(), usage=BU.VERTEX)
            ib = device.create_buffer_with_data(data=mesh.indices, usage=BU.INDEX)
            self.meshes.append((vb, ib, len(mesh.indices)))
        white = np.full((1, 1, 4), 255, np.uint8)
        self._white = self._texture(white, "white")
        # One Material record per material, each at its own aligned offset: a material's bind group (group 1)
        # binds its record as a uniform, so a draw reads its material at a constant address.
        align = int(device.limits.get("min-uniform-buffer-offset-alignment", MATERIAL_STRIDE))
        self.material_stride = -(-MATERIAL.itemsize // align) * align
        self.material_buffer = create_buffer(
            device, "materials", max(len(scene.materials), 1) * self.material_stride, BU.UNIFORM | BU.COPY_DST
        )
        self.material_bind_groups = [self._material_bind_group(mat, i) for i, mat in enumerate(scene.materials)]
        self._texture_versions = [mat.texture_version for mat in scene.materials]
        k = max(scene.instance_count, 1)
        self.instance_buffer = create_buffer(device, "instances", k * INSTANCE.itemsize, BU.STORAGE | BU.COPY_DST)
        # Camera list + one list per shadow layer, each at most every instance.
        self.draw_capacity = k * (1 + MAX_LAYERS)
        self.draw_ids_buffer = create_buffer(device, "draw_ids", self.draw_capacity * 4, BU.STORAGE | BU.COPY_DST)
        self.draw_ids = np.zeros(self.draw_capacity, np.uint32)
        self._instances = np.zeros(k, INSTANCE)
        self.version = -1
        self.origin = np.zeros(3)
        self.groups: DrawGroups | None = None
        self.material_alpha = np.zeros(0, np.int64)
        self.material_double_sided = np.zeros(0, bool)
        self.casts_shadow = np.zeros(0, bool)
        self.instance_lo = self.instance_hi = np.zeros((0, 3))
        # Per draw group, computed once per scene version: alpha mode, double-sidedness, closed mesh.
        self.group_alpha = np.zeros(0, np.int64)
        self.group_double_sided = np.zeros(0, bool)
        self.group_closed = np.zeros(0, bool)
        self.group_back_face = np.zeros(0, "<U5")
        self.update(scene)

    def _material_bind_group(self, mat, index: int):
        view = self._white if mat.base_color_texture is None else self._texture(mat.base_color_texture, mat.name)
        record = {"buffer": self.material_buffer, "offset": index * self.material_stride, "size": MATERIAL.itemsize}
        return self.device.create_bind_group(
            layout=self._material_layout,
            entries=[{"binding": 0, "resource": view}, {"binding": 1, "resource": self._sampler},
                     {"binding": 2, "resource": record}],
        )

    def _texture(self, image: np.ndarray, label: str):
        image = fit_texture(image, self.max_texture_size, label)
        levels = mip_chain(image)
        h, w = image.shape[:2]
        tex = self.device.create_texture(
            label=f"base_color:{label}",
            size=(w, h, 1),
            mip_level_count=len(levels),
            format=wgpu.TextureFormat.rgba8unorm_srgb,
            usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST,
        )
        for level, data in enumerate(levels):
            lh, lw = data.shape[:2]
            self.device.queue.write_texture(
                {"texture": tex, "mip_level": level},
                np.ascontiguousarray(data),
                {"bytes_per_row": lw * 4, "rows_per_image": lh},
                (lw, lh, 1),
            )
        return tex.create_view()

    def fits(self, scene: Scene) -> bool:
        """Whether this upload can follow ``scene`` by ``update`` (no meshes, materials or instances added)."""
        return (len(scene.meshes) == len(self.meshes) and len(scene.materials) == len(self.material_bind_groups)
                and scene.instance_count <= len(self._instances))

    def update(self, scene: Scene, origin=None) -> None:
        """Re-upload instance and material records if the scene or the render origin changed since the last
        upload."""
        origin = self.origin if origin is None else np.asarray(origin, np.float64)
        if scene.version == self.version:
            if not np.array_equal(origin, self.origin):
                self.origin = origin.copy()
                self._upload_instances(scene)
            return
        self.origin = origin.copy()
        if len(scene.meshes) != len(self.meshes) or len(scene.materials) != len(self.material_bind_groups):
            raise RuntimeError("scene gained meshes or materials after upload; the renderer re-uploads it")
        k = scene.instance_count
        if k > len(self._instances):
            raise RuntimeError("scene gained instances beyond the uploaded capacity")
        for i, m in enumerate(scene.materials):
            if m.texture_version != self._texture_versions[i]:  # a new image was assigned: upload it
                self.material_bind_groups[i] = self._material_bind_group(m, i)
                self._texture_versions[i] = m.texture_version
        mats = np.zeros(max(len(scene.materials), 1), MATERIAL)
        for i, m in enumerate(scene.materials):
            mats[i]["base_color"] = m.base_color
            mats[i]["emissive"] = m.emissive
            mats[i]["alpha_cutoff"] = m.alpha_cutoff
            mats[i]["metallic"] = m.metallic
            mats[i]["roughness"] = m.roughness
            mats[i]["alpha_mode"] = ALPHA_MODE_CODES[m.alpha_mode]
            mats[i]["double_sided"] = int(m.double_sided)
        records = np.zeros((len(mats), self.material_stride), np.uint8)
        records[:, : MATERIAL.itemsize] = mats.view(np.uint8).reshape(len(mats), MATERIAL.itemsize)
        self.device.queue.write_buffer(self.material_buffer, 0, records)
        self.material_alpha = mats["alpha_mode"][: len(scene.materials)].astype(np.int64)
        self.material_double_sided = mats["double_sided"][: len(scene.materials)].astype(bool)
        if k:
            t = scene.transforms
            inst = self._instances[:k]
            normal = np.linalg.inv(t[:, :3, :3]).transpose(0, 2, 1)  # inverse-transpose, row-major
            cols = np.zeros((k, 3, 4), np.float32)
            cols[:, :, :3] = np.swapaxes(normal, 1, 2)  # column j of the matrix in cols[:, j]
            inst["normal_matrix"] = cols
            inst["material"] = scene.material_ids
            self._upload_instances(scene)
            # Draw order: opaque, masked, translucent (alpha mode); within each, planar meshes (a ground) after the
            # rest, so that a forward pass without the depth prepass (ViewPlan.early_z) shades none of the ground
            # the objects on it hide; then by double-sidedness, material and mesh (fewer pipeline switches).
            planes = [m.plane for m in scene.meshes]  # (point, normal) of each planar mesh, else None
            self.planar = np.array([p is not None for p in planes], bool)[scene.mesh_ids]  # (K,) instances
            mats = scene.material_ids
            sort_key = (self.material_alpha[mats] * 2 + self.planar) * 2 + self.material_double_sided[mats]
            # A mirroring transform (glTF's negative scale) reverses the triangles' winding on screen.
            self.groups = build_groups(scene.mesh_ids, mats, sort_key, np.linalg.det(t[:, :3, :3]) < 0)
            self.casts_shadow = self.material_alpha[mats] != ALPHA_MODE_CODES["BLEND"]
            self.instance_lo, self.instance_hi = scene.instance_aabbs()  # world boxes (the depth fit's casters)
            # Planar instances (world plane point and normal), for shadow.planes_casting_nothing.
            ids = np.flatnonzero(self.planar)
            self.plane_owners = ids
            self.plane_points = np.zeros((len(ids), 3))
            self.plane_normals = np.zeros((len(ids), 3))
            for row, i in enumerate(ids):
                point, normal = planes[scene.mesh_ids[i]]
                self.plane_points[row] = t[i, :3, :3] @ point + t[i, :3, 3]
                nw = np.linalg.solve(t[i, :3, :3].T, normal)  # inverse-transpose
                self.plane_normals[row] = nw / np.linalg.norm(nw)
        else:
            self.groups = build_groups(np.zeros(0), np.zeros(0), np.zeros(0))
            self.planar = np.zeros(0, bool)
            self.casts_shadow = np.zeros(0, bool)
            self.instance_lo = self.instance_hi = np.zeros((0, 3))
            self.plane_owners = np.zeros(0, np.int64)
            self.plane_points = self.plane_normals = np.zeros((0, 3))
        self.group_alpha = self.material_alpha[self.groups.material]
        self.group_double_sided = self.material_double_sided[self.groups.material]
        self.group_closed = self.mesh_closed[self.groups.mesh] if len(self.mesh_closed) else np.zeros(0, bool)
        # The cull mode that removes each group's back faces: 'front' for mirrored instances, whose front faces wind
        # clockwise on screen (the pipelines keep front_face 'ccw').
        self.group_back_face = np.where(self.groups.mirrored, "front", "back")
        self.version = scene.version

    def _upload_instances(self, scene: Scene) -> None:
        """Model matrices relative to the render origin (float64 subtraction, then float32)."""
        k = scene.instance_count
        if not k:
            return
        t = scene.transforms
        if self.origin.any():
            t = t.copy()
            t[:, :3, 3] -= self.origin
        inst = self._instances[:k]
        inst["model"] = column_major(t)
        self.device.queue.write_buffer(self.instance_buffer, 0, inst)
