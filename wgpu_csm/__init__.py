"""wgpu-csm: directional-light cascaded shadow maps on WebGPU (wgpu-py + WGSL).

The math (Camera, DirectionalLight packing, ShadowConfig, compute_shadow_cascades, AABB) imports without wgpu;
``Renderer`` is imported lazily so that ``import wgpu_csm`` stays fast and works on machines without a GPU.
"""

from __future__ import annotations

from .bounds import AABB
from .camera import Camera
from .controller import CameraController
from .environment import Environment
from .framing import demo_view, fit_box, model_view, sun_for
from .ground import add_ground, find_ground, model_bounds
from .light import DirectionalLight, sun_direction
from .scene import Material, Mesh, Scene, SceneLoadError, box, demo_scene, load, plane, sphere
from .shadow import (
    CascadeFit,
    CasterCull,
    PcssQuality,
    ShadowCascades,
    ShadowConfig,
    ShadowMode,
    compute_shadow_cascades,
    select_cascade,
)

__version__ = "0.1.0"

__all__ = [
    "AABB",
    "Camera",
    "CameraController",
    "Environment",
    "add_ground",
    "find_ground",
    "model_bounds",
    "fit_box",
    "model_view",
    "sun_for",
    "demo_view",
    "DirectionalLight",
    "sun_direction",
    "Material",
    "Mesh",
    "Scene",
    "SceneLoadError",
    "box",
    "plane",
    "sphere",
    "demo_scene",
    "load",
    "ShadowConfig",
    "ShadowMode",
    "PcssQuality",
    "CascadeFit",
    "CasterCull",
    "ShadowCascades",
    "compute_shadow_cascades",
    "select_cascade",
    "Renderer",
    "Frame",
    "render_batch",
    "cameras",
]


def __getattr__(name: str):
    if name in ("Renderer", "Frame"):
        from . import renderer

        return getattr(renderer, name)
    if name == "render_batch":
        from .batch import render_batch

        return render_batch
    if name == "cameras":
        import importlib

        return importlib.import_module(".cameras", __name__)
    raise AttributeError(f"module 'wgpu_csm' has no attribute {name!r}")
