"""Framing: where to put the camera to see a box, the shared demo view, and a sun that shows the shadows.

Pure numpy, no GPU. Used by the viewers, the controller's F key and the CLI, so they agree:

- ``fit_box`` places the camera (orientation kept) so a box fits in a rectangle of the view: the free part when
  a settings panel covers the rest;
- ``model_view`` is the first view of a model: three-quarter front, 25 degrees above (see ``MODEL_YAW``);
- ``sun_for`` puts the sun behind the camera's right shoulder, so shadows fall to the left and away from it;
- ``demo_view`` is the demo scene's camera and sun (``wgpu-csm demo``, ``view``, the benchmarks).
"""

from __future__ import annotations

import math

import numpy as np

from ._validate import WrongTypeError, real, vector
from .bounds import AABB
from .camera import MAX_COORD, Camera
from .light import DirectionalLight, sun_direction

__all__ = ["camera_basis", "fit_box", "frame_camera", "model_view", "sun_for", "demo_view",
           "MODEL_YAW", "MODEL_PITCH"]

# The camera sits between +Z and +X, looking toward -Z and -X: a three-quarter front view both of models that
# face +Z (glTF's convention, e.g. AlphaBlendModeTest) and of those that face +X (the Duck, the Milk Truck).
MODEL_YAW = math.radians(-45.0)
MODEL_PITCH = math.radians(-25.0)
SUN_AZIMUTH_FROM_VIEW = math.radians(140.0)
SUN_ELEVATION = math.radians(38.0)


def camera_basis(camera: Camera) -> np.ndarray:
    """(3, 3): rows right, up, forward of ``camera`` (world coordinates)."""
    return np.stack([camera.right(), camera.up(), camera.forward()])


def fit_box(camera: Camera, box: AABB, viewport: tuple[float, float] | None = None,
            region: tuple[float, float, float, float] | None = None, margin: float = 0.06) -> np.ndarray:
    """Camera position that shows all of ``box`` as large as it fits inside ``region`` of the view, orientation
    kept.

    ``viewport`` is the view's (width, height) and ``region`` (x0, y0, x1, y1) a rectangle of it in the same
    units, y down (default: all of it), shrunk by ``margin`` (a fraction of its size, in [0, 0.45]: a value outside
    raises, it was clamped before) on each side. The box's
    corners touch the region's left and right edges, or its top and bottom, whichever binds; along the other axis
    the box is centred (equal distances to the two side planes). Exact for any orientation: each side of the
    region is a plane through the camera, and where a corner may lie is linear in the camera's position. An empty
    or degenerate box returns the current position.
    """
    if not isinstance(camera, Camera):
        raise WrongTypeError(f"camera must be a wgpu_csm.Camera, got {type(camera).__name__}")
    if not isinstance(box, AABB):
        raise WrongTypeError(f"box must be a wgpu_csm.AABB, got {type(box).__name__}")
    margin = real(margin, "margin", 0.0, 0.45)
    if viewport is not None:
        viewport = vector(viewport, "viewport", sizes=(2,), lo=0.0, what="numbers >= 0 (width, height)")
    if region is not None:
        region = vector(region, "region", sizes=(4,), what="numbers (x0, y0, x1, y1)")
    if box.is_empty or float(np.linalg.norm(box.size)) < 1e-9:
        return camera.position
    tan_v = math.tan(camera.fov / 2.0)
    tan_h = tan_v * camera.aspect
    x0, y0, x1, y1 = -1.0, -1.0, 1.0, 1.0  # NDC, y up
    if viewport is not None and region is not None:
        w, h = float(viewport[0]), float(viewport[1])
        rx0, ry0, rx1, ry1 = (float(v) for v in region)
        rx0, rx1 = max(0.0, min(rx0, rx1)), min(w, max(rx0, rx1))
        ry0, ry1 = max(0.0, min(ry0, ry1)), min(h, max(ry0, ry1))
        if rx1 - rx0 > 1e-3 * w and ry1 - ry0 > 1e-3 * h:
            x0, x1 = 2.0 * rx0 / w - 1.0, 2.0 * rx1 / w - 1.0
            y0, y1 = 1.0 - 2.0 * ry1 / h, 1.0 - 2.0 * ry0 / h
    m = margin
    x0, x1 = x0 + m * (x1 - x0), x1 - m * (x1 - x0)
    y0, y1 = y0 + m * (y1 - y0), y1 - m * (y1 - y0)
    basis = camera_basis(camera)
    # Inward normals of the region's side planes (left, right, bottom, top), camera coordinates (x right, y up,
    # z forward) then world: a point p is inside when n . (p - C) >= 0.
    normals = np.array([
        [1.0, 0.0, -x0 * tan_h], [-1.0, 0.0, x1 * tan_h],
        [0.0, 1.0, -y0 * tan_v], [0.0, -1.0, y1 * tan_v],
    ])
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)) @ basis
    # Solved relative to the box's centre: far from the origin (1e12 m) the planes' offsets are huge and the slack
    # test below would pass a position that cuts the box off.
    centre = box.center
    reach = ((box.corners() - centre) @ normals.T).min(axis=0)  # the box is inside plane i when n_i . C <= d_i
    left, right, bottom, top = range(4)
    centred = [normals[left] - normals[right], normals[bottom] - normals[top]]
    offsets = [reach[left] - reach[right], reach[bottom] - reach[top]]
    best = None
    for tight in (left, bottom):  # horizontal binds, or vertical binds
        a = np.array([*centred, normals[tight]])
        try:
            c = np.linalg.solve(a, np.array([*offsets, reach[tight]]))
        except np.linalg.LinAlgError:
            continue
        slack = reach - normals @ c
        if slack.min() >= -1e-9 * max(1.0, float(np.abs(reach).max())):
            best = c
            break
    r = float(np.linalg.norm(box.size)) / 2.0
    if best is None:  # degenerate region: fall back to the bounding sphere on the view axis
        position = box.center - basis[2] * (r / math.sin(min(math.atan(tan_v), math.atan(tan_h))))
    else:
        position = best + centre
    if not np.all(np.abs(position) <= MAX_COORD):
        def xyz(v):
            return "(" + ", ".join(f"{float(c):.3g}" for c in v) + ")"

        raise ValueError(f"cannot frame a box {xyz(box.size)} m in size centred at {xyz(centre)}: the camera would "
                         f"stand at {xyz(position)}, beyond the +-{MAX_COORD:.0e} m a camera's position can take")
    return position


def frame_camera(camera: Camera, box: AABB, viewport: tuple[float, float] | None = None,
                 region: tuple[float, float, float, float] | None = None) -> None:
    """Move ``camera`` to ``fit_box``'s position and keep the box between its near and far planes."""
    if box.is_empty:
        return
    camera.position = fit_box(camera, box, viewport, region)
    distance = float(np.linalg.norm(box.center - camera.position))
    radius = float(np.linalg.norm(box.size)) / 2.0
    near, far = camera.near, camera.far
    if distance + radius > far:
        far = (distance + radius) * 1.5
    if near > 0.02 * max(distance - radius, 1e-6):  # a small model close up: do not clip its front
        near = max(0.02 * max(distance - radius, 1e-6), 1e-4)
    if (near, far) != (camera.near, camera.far):
        camera.set_projection(near=near, far=max(far, near * 10.0))


def model_view(box: AABB, aspect: float = 16 / 9, fov: float = math.radians(60.0),
               viewport: tuple[float, float] | None = None,
               region: tuple[float, float, float, float] | None = None) -> Camera:
    """The first look at a model: three-quarter front (``MODEL_YAW``) and 25 degrees above, the box fitted into
    ``region`` of ``viewport`` (default the whole view)."""
    cam = Camera(yaw=MODEL_YAW, pitch=MODEL_PITCH, fov=fov, aspect=aspect)
    frame_camera(cam, box, viewport, region)
    return cam


def sun_for(camera: Camera, intensity: float = 3.0, turn: float = SUN_AZIMUTH_FROM_VIEW) -> DirectionalLight:
    """A sun 38 degrees high behind the camera's right shoulder (its azimuth the camera's yaw + ``turn``, 140
    degrees by default): the faces toward the camera lit, shadows falling to the left and away, where the camera
    sees them rather than hidden behind the objects casting them."""
    return DirectionalLight(direction=sun_direction(camera.yaw + turn, SUN_ELEVATION), intensity=intensity)


def demo_view(aspect: float = 16 / 9):
    """The demo scene with its camera and sun: ``(scene, camera, sun)``, the same everywhere it is shown."""
    from .scene import demo_scene

    cam = Camera(position=(-4.5, 4.5, 7.5), aspect=aspect)
    cam.look_at((0.0, 0.6, -0.5))
    return demo_scene(), cam, sun_for(cam)
