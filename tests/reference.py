"""Ray-cast references for shadow tests: trimesh (Embree when installed) is the judge of visibility."""

from __future__ import annotations

import numpy as np
import trimesh

import wgpu_csm as wc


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


class RayReference:
    """Primary hits and shadow-ray visibility for a scene seen by a camera."""

    def __init__(self, scene: wc.Scene, camera: wc.Camera, width: int, height: int) -> None:
        self.mesh = scene.to_trimesh()
        self.rays = _intersector(self.mesh)
        self.size = float(scene.aabb.diagonal) if scene.instance_count else 1.0
        self.width, self.height = width, height
        origin, d = pixel_rays(camera, width, height)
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
        facing = n @ to_light > 0
        # Start a little off the surface so a ray does not hit its own triangle: 1 mm, or 1e-4 of the scene's
        # diagonal when that is smaller (1 mm was 8 % of a 12 mm ball in a centimetre scene, found by an outside
        # check), plus a term relative to the coordinates (Embree intersects in float32).
        scale = min(1e-3, 1e-4 * self.size) + 1e-5 * np.abs(self.points[idx]).max(axis=1, keepdims=True)
        origins = self.points[idx] + n * scale
        dirs = np.broadcast_to(to_light, origins.shape)
        blocked = np.zeros(len(idx), bool)
        test = np.flatnonzero(facing)
        if len(test):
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
