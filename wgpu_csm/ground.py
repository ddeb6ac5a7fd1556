"""A ground for a loaded model, so its shadow has somewhere to fall, and the model's own box without it.

    scene = wc.load("model.glb")
    ground = wc.add_ground(scene)            # the ground's instance index
    box = wc.model_bounds(scene)             # the model's box, grounds left out (for framing)

``add_ground`` sizes and places a horizontal plane from the model's box: centred under it, just below its lowest
point, four times its largest extent wide, in a neutral grey. ``find_ground`` recognises a ground a scene
already has (the demo scene's, or one added here), so the viewers add one only where none is.
"""

from __future__ import annotations

import numpy as np

from ._validate import real
from .bounds import AABB
from .scene import Material, Scene, plane

__all__ = ["add_ground", "find_ground", "model_bounds", "GROUND_MATERIAL"]

GROUND_MATERIAL = Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.9, name="ground")
_FLAT = 1e-3  # a ground's height over its width, at most


def find_ground(scene: Scene) -> int | None:
    """Index of the scene's ground: a flat instance at the bottom of the scene that spans the rest of it
    horizontally. None when there is no such instance (or only one instance)."""
    if scene.instance_count < 2:
        return None
    lo, hi = scene.instance_vertex_aabbs()  # the boxes add_ground placed it by (a turned part's own extent)
    size = hi - lo
    width = np.maximum(size[:, 0], size[:, 2])
    flat = (size[:, 1] <= _FLAT * np.maximum(width, 1e-12)) & (width > 0)
    for i in np.argsort(-width):
        if not flat[i]:
            continue
        others = np.arange(len(lo)) != i
        olo, ohi = lo[others].min(axis=0), hi[others].max(axis=0)
        tol = 1e-3 * max(float(np.max(ohi - olo)), 1e-9)
        spans = lo[i, 0] <= olo[0] + tol and lo[i, 2] <= olo[2] + tol and hi[i, 0] >= ohi[0] - tol \
            and hi[i, 2] >= ohi[2] - tol
        if spans and hi[i, 1] <= olo[1] + tol:
            return int(i)
    return None


def model_bounds(scene: Scene, exclude: int | None | str = "ground") -> AABB:
    """Tight world box (of the transformed vertices, ``Scene.instance_vertex_aabbs``) of the scene without its
    ground (``exclude="ground"``: the one ``find_ground`` names), without instance ``exclude`` (an index), or of
    everything (``None``). Empty for an empty scene."""
    if isinstance(exclude, str):
        if exclude != "ground":
            raise ValueError(f"exclude must be 'ground', None or an instance index, got {exclude!r}")
        skip = find_ground(scene)
    elif exclude is None:
        skip = None
    elif isinstance(exclude, (bool, np.bool_)) or not isinstance(exclude, (int, np.integer)) \
            or not 0 <= exclude < scene.instance_count:
        raise ValueError(f"exclude must be 'ground', None or an instance index in [0, {scene.instance_count}), "
                         f"got {exclude!r}")
    else:
        skip = int(exclude)
    lo, hi = scene.instance_vertex_aabbs()
    if len(lo) == 0:
        return AABB.empty()
    keep = np.arange(len(lo)) != skip
    if not keep.any():
        return AABB.empty()
    return AABB(lo[keep].min(axis=0), hi[keep].max(axis=0))


def add_ground(scene: Scene, size_factor: float = 4.0, material: Material | None = None) -> int:
    """Add a ground plane under the model and return its instance index.

    The plane is centred under the scene's box, ``size_factor`` times its largest extent wide (height included,
    so a tall thin model's long shadow fits), a hair (1e-4 of the box diagonal) below its lowest point so it
    never fights with a flat base. ``material`` defaults to a neutral grey, rough ``GROUND_MATERIAL``.
    """
    size_factor = real(size_factor, "size_factor", 0.0, lo_open=True)
    box = model_bounds(scene, exclude=None)  # the vertices' own box: a rotated part must not float above it
    if box.is_empty:
        raise ValueError("the scene is empty: there is no model to put a ground under")
    extent = float(max(np.max(box.size), 1e-3))
    t = np.eye(4)
    t[:3, 3] = (box.center[0], box.min[1] - 1e-4 * max(box.diagonal, 1e-3), box.center[2])
    return scene.add(plane(extent * size_factor, name="ground"), material or GROUND_MATERIAL, t)
