"""Ray-cast references for shadow tests: trimesh (Embree when installed) is the judge of visibility.

Alpha-masked ('MASK') materials are alpha-tested at every hit, primary and shadow rays alike: a hit whose texture
alpha (the nearest texel of the material's own image at the hit's interpolated UV, times the factor's alpha) is
below the cutoff lets the ray through, as the renderer's masked pipelines discard there. 'BLEND' surfaces are left
out, as the renderer draws them after the opaque ones and casts no shadow with them.
"""

from __future__ import annotations

import numpy as np
import trimesh

import wgpu_csm as wc

EDGE_ON_N_DOT_L = 1e-4  # the visibility output's cutoff: a face closer than this to the light's rays is dark


def _intersector(mesh: trimesh.Trimesh):
    try:
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        return RayMeshIntersector(mesh)
    except Exception:  # noqa: BLE001 - Embree missing on this platform: trimesh's pure-numpy fallback
        from trimesh.ray.ray_triangle import RayMeshIntersector

        return RayMeshIntersector(mesh)


def pixel_rays(camera: wc.Camera, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """World-space ray origins and unit directions through pixel centres (row 0 = top)."""
    cam = camera.copy()
    cam.aspect = width / height
    xs = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    ys = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    ndc_x, ndc_y = np.meshgrid(xs, ys)
    clip = np.stack([ndc_x, ndc_y, np.full_like(ndc_x, 0.5), np.ones_like(ndc_x)], axis=-1).reshape(-1, 4)
    world = clip @ cam.inv_view_projection.T
    world = world[:, :3] / world[:, 3:4]
    origin = np.broadcast_to(cam.position, world.shape).copy()
    d = world - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return origin, d


class _AlphaMask:
    """Per face of the flat mesh (``Scene.to_trimesh``'s order: instances without BLEND materials), whether a hit
    is cut out by its material's alpha test."""

    def __init__(self, scene: wc.Scene) -> None:
        uvs, owners, self.materials = [], [], []
        for mi, ma in zip(scene.mesh_ids, scene.material_ids, strict=True):
            material = scene.materials[ma]
            if material.alpha_mode == "BLEND":
                continue
            mesh = scene.meshes[mi]
            tri = mesh.indices.reshape(-1, 3)
            uvs.append(mesh.uvs.astype(np.float64)[tri])  # (F, 3, 2), WebGPU convention (v down)
            owners.append(np.full(len(tri), len(self.materials)))
            self.materials.append(material)
        self.face_uvs = np.concatenate(uvs) if uvs else np.zeros((0, 3, 2))
        self.face_material = np.concatenate(owners) if owners else np.zeros(0, int)
        self.masked = np.array([m.alpha_mode == "MASK" for m in self.materials], bool)

    @property
    def any(self) -> bool:
        return bool(self.masked.any())

    def cut(self, mesh: trimesh.Trimesh, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """True where the hit ``points`` on ``faces`` fall on texels below their material's cutoff."""
        out = np.zeros(len(faces), bool)
        idx = np.flatnonzero(self.masked[self.face_material[faces]])
        if not len(idx):
            return out
        f = faces[idx]
        bary = trimesh.triangles.points_to_barycentric(mesh.triangles[f], points[idx])
        uv = np.einsum("ij,ijk->ik", bary, self.face_uvs[f])
        for k in np.unique(self.face_material[f]):
            m = self.materials[k]
            sel = self.face_material[f] == k
            alpha = np.full(int(sel.sum()), 1.0)
            if m.base_color_texture is not None:
                tex = m.base_color_texture
                h, w = tex.shape[:2]
                col = np.floor(np.mod(uv[sel, 0], 1.0) * w).astype(int) % w  # repeat wrap, nearest texel
                row = np.floor(np.mod(uv[sel, 1], 1.0) * h).astype(int) % h
                alpha = tex[row, col, 3] / 255.0
            alpha = alpha * (m.base_color[3] if len(m.base_color) > 3 else 1.0)
            out[idx[sel]] = alpha < m.alpha_cutoff
        return out


def _first_kept_hits(rays, mask, mesh, origins, dirs):
    """(locations, ray indices, face indices) of each ray's nearest hit that ``mask`` does not cut out."""
    locs, ray_idx, tri_idx = rays.intersects_location(origins, dirs, multiple_hits=True)
    if not len(ray_idx):
        return locs, ray_idx, tri_idx
    keep = ~mask.cut(mesh, locs, tri_idx)
    locs, ray_idx, tri_idx = locs[keep], ray_idx[keep], tri_idx[keep]
    dist = np.einsum("ij,ij->i", locs - origins[ray_idx], dirs[ray_idx])
    order = np.lexsort((dist, ray_idx))
    first = order[np.r_[True, ray_idx[order][1:] != ray_idx[order][:-1]]] if len(order) else order
    return locs[first], ray_idx[first], tri_idx[first]


class RayReference:
    """Primary hits and shadow-ray visibility for a scene seen by a camera."""

    def __init__(self, scene: wc.Scene, camera: wc.Camera, width: int, height: int) -> None:
        self.mesh = scene.to_trimesh()
        self.rays = _intersector(self.mesh)
        self.alpha = _AlphaMask(scene)
        self.size = float(scene.aabb.diagonal) if scene.instance_count else 1.0
        self.width, self.height = width, height
        origin, d = pixel_rays(camera, width, height)
        if self.alpha.any:
            locs, ray_idx, tri_idx = _first_kept_hits(self.rays, self.alpha, self.mesh, origin, d)
        else:
            locs, ray_idx, tri_idx = self.rays.intersects_location(origin, d, multiple_hits=False)
        self.hit = np.zeros(width * height, bool)
        self.hit[ray_idx] = True
        self.points = np.zeros((width * height, 3))
        self.points[ray_idx] = locs
        n = self.mesh.face_normals[tri_idx]
        # Face normal toward the camera (the visible side).
        flip = np.einsum("ij,ij->i", n, d[ray_idx]) > 0
        n[flip] *= -1
        self.normals = np.zeros((width * height, 3))
        self.normals[ray_idx] = n
        self.forward = camera.forward()
        self.view_depth = ((self.points - camera.position) @ self.forward).reshape(height, width)
        self.view_depth[~self.hit.reshape(height, width)] = np.inf

    @property
    def hit_mask(self) -> np.ndarray:
        return self.hit.reshape(self.height, self.width)

    def visibility(self, light_dir) -> np.ndarray:
        """(H, W) 1 where the light reaches the visible point, 0 where occluded or facing away, nan off-scene."""
        to_light = -np.asarray(light_dir, float) / np.linalg.norm(light_dir)
        idx = np.flatnonzero(self.hit)
        n = self.normals[idx]
        # A face within EDGE_ON_N_DOT_L of the light's rays is dark, as the visibility output defines it (N.L <
        # 1e-4): a box face exactly edge-on to a sun at a multiple of 90 degrees of azimuth has N.L ~ 1e-16 here,
        # which `> 0` called lit (found by an outside check: IoU 0.54 on a tower the renderer had right).
        facing = n @ to_light > EDGE_ON_N_DOT_L
        # Start a little off the surface so a ray does not hit its own triangle, stepping along the ray itself: a
        # step along the normal moved the point judged by step / tan(elevation) across the surface (1 mm: 19 mm
        # under a 3 degree sun, a shadow edge judged several texels off; found by an outside check). The step: 1 mm,
        # or 1e-4 of the scene's diagonal when that is smaller (1 mm was 8 % of a 12 mm ball in a centimetre scene),
        # plus a term relative to the coordinates (Embree intersects in float32); and 1e-6 of the scene's size
        # along the normal, for faces nearly along the rays, whose step gains them little height.
        extent = np.abs(self.points[idx]).max(axis=1, keepdims=True)
        along = min(1e-3, 1e-4 * self.size) + 1e-5 * extent
        origins = self.points[idx] + to_light * along + n * (1e-6 * (extent + self.size))
        dirs = np.broadcast_to(to_light, origins.shape)
        blocked = np.zeros(len(idx), bool)
        test = np.flatnonzero(facing)
        if len(test) and self.alpha.any:
            _, hit_rays, _ = _first_kept_hits(self.rays, self.alpha, self.mesh, origins[test], dirs[test])
            blocked[test[hit_rays]] = True
        elif len(test):
            blocked[test] = self.rays.intersects_any(origins[test], dirs[test])
        vis = np.full(self.width * self.height, np.nan)
        vis[idx] = np.where(facing & ~blocked, 1.0, 0.0)
        return vis.reshape(self.height, self.width)


def compare(vis_gpu: np.ndarray, vis_ref: np.ndarray, valid: np.ndarray | None = None) -> dict:
    """Agreement of a rendered visibility plane with the reference over pixels both see."""
    ok = ~np.isnan(vis_ref) if valid is None else valid & ~np.isnan(vis_ref)
    g = vis_gpu[ok] > 0.5
    r = vis_ref[ok] > 0.5
    wrong = np.abs(vis_gpu[ok] - vis_ref[ok]) > 0.5
    shadow_g, shadow_r = ~g, ~r
    inter = np.count_nonzero(shadow_g & shadow_r)
    union = np.count_nonzero(shadow_g | shadow_r)
    return {
        "pixels": int(ok.sum()),
        "wrong_rate": float(wrong.mean()) if wrong.size else 0.0,
        "iou": 1.0 if union == 0 else inter / union,
        "false_shadow": float((shadow_g & r).mean()) if g.size else 0.0,
        "false_lit": float((g & shadow_r).mean()) if g.size else 0.0,
    }
