"""Camera parameters in the conventions other tools read (no wgpu): OpenCV intrinsics and extrinsics,
OpenGL/Blender camera-to-world, and the nerfstudio / instant-ngp ``transforms.json`` layout.

- Our cameras (and OpenGL's, Blender's, nerfstudio's): x right, y up, looking along -z.
- OpenCV's: x right, y down, looking along +z. Pixel (u, v) = (column, row) with the centre of the top-left
  pixel at (0, 0); so the principal point of a W x H image is ((W - 1) / 2, (H - 1) / 2).
- nerfstudio / instant-ngp put pixel centres at +0.5 (the ray of pixel (i, j) passes through (i + 0.5, j + 0.5)),
  so their ``cx, cy`` are (W / 2, H / 2) for the same camera.

Square pixels: the renderer sets the camera's aspect to width / height, so fx = fy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["intrinsics", "world_to_camera_opencv", "camera_to_world_opengl", "camera_record", "transforms_json"]

OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def focal_length_px(camera, height: int) -> float:
    """Focal length in pixels for the vertical field of view over ``height`` pixels."""
    return (height / 2.0) / math.tan(camera.fov / 2.0)


def intrinsics(camera, width: int, height: int) -> np.ndarray:
    """3x3 OpenCV intrinsics K (pixels; u right, v down, pixel centres at integers)."""
    f = focal_length_px(camera, height)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def world_to_camera_opencv(camera) -> np.ndarray:
    """4x4 world -> OpenCV camera (x right, y down, z forward)."""
    return OPENGL_TO_OPENCV @ camera.view


def camera_to_world_opengl(camera) -> np.ndarray:
    """4x4 OpenGL / Blender camera (x right, y up, -z forward) -> world: the camera's pose."""
    return np.linalg.inv(camera.view)


def camera_record(camera, width: int, height: int) -> dict:
    """The manifest's per-frame camera block: both conventions, named."""
    return {
        "convention": "K and world_to_camera: OpenCV (x right, y down, z forward; pixel centres at integers); "
                      "camera_to_world: OpenGL/Blender (x right, y up, -z forward)",
        "K": intrinsics(camera, width, height).tolist(),
        "world_to_camera": world_to_camera_opencv(camera).tolist(),
        "camera_to_world": camera_to_world_opengl(camera).tolist(),
        "width": int(width),
        "height": int(height),
        "near": float(camera.near),
        "far": float(camera.far),
    }


def transforms_json(cameras, width: int, height: int, file_paths, depth_file_paths=None,
                    depth_unit_scale: float | None = None) -> dict:
    """A nerfstudio / instant-ngp ``transforms.json`` for frames seen by ``cameras`` (one shared intrinsic: all
    cameras must have the same field of view)."""
    cameras = list(cameras)
    if not cameras:
        raise ValueError("transforms_json needs at least one camera")
    fovs = {round(c.fov, 12) for c in cameras}
    if len(fovs) != 1:
        raise ValueError("transforms.json holds one set of intrinsics: every camera needs the same fov")
    f = focal_length_px(cameras[0], height)
    out = {
        "camera_model": "OPENCV",
        "fl_x": f, "fl_y": f, "cx": width / 2.0, "cy": height / 2.0, "w": int(width), "h": int(height),
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "camera_angle_x": 2.0 * math.atan(width / (2.0 * f)),
        "camera_angle_y": cameras[0].fov,
        "frames": [],
    }
    if depth_unit_scale is not None:
        out["depth_unit_scale_factor"] = depth_unit_scale
    for i, (cam, path) in enumerate(zip(cameras, file_paths, strict=True)):
        frame = {"file_path": path, "transform_matrix": camera_to_world_opengl(cam).tolist()}
        if depth_file_paths is not None:
            frame["depth_file_path"] = depth_file_paths[i]
        out["frames"].append(frame)
    return out
