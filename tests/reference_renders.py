"""The reference renders behind tests/test_reference_renders.py, and the script that records them.

Each case renders a small frame through the public API only (scene, camera, lights, ShadowConfig, render
arguments), so a refactor of the renderer's insides must reproduce it bit for bit on the same driver. The cases
name their cascade fit (tight or stable, as recorded) so that a change of the default fit does not change them.

Record again (only for a deliberate change of the images, said in the commit message):

    .venv/bin/python tests/reference_renders.py
"""

from __future__ import annotations

import math
import pathlib
import sys

import numpy as np

import wgpu_csm as wc

HERE = pathlib.Path(__file__).resolve().parent
REFERENCE_FILE = HERE / "data" / "reference_renders.npz"
ASSETS = HERE.parents[1] / "shared" / "assets"
SIZE = (160, 120)
# The renderer's image-quality features off, as they were when these renders were recorded: no MSAA, the
# hemisphere ambient over a flat background, ACES without dither (and no sub-pixel jitter in accumulations).
RENDERER_OPTIONS = dict(msaa=1, environment=None, background=(0.32, 0.42, 0.58, 1.0), tonemap="aces", dither=False)


def _demo_view(aspect: float):
    cam = wc.Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=aspect)
    cam.position = (-4.5, 4.5, 7.5)
    cam.look_at((0.0, 0.6, -0.5))
    sun = wc.DirectionalLight(direction=wc.sun_direction(cam.yaw + math.radians(140.0), math.radians(38.0)),
                              intensity=3.0)
    return cam, sun


def _duck():
    path = ASSETS / "Duck.glb"
    if not path.is_file():
        return None
    scene = wc.load(path)
    lo, hi = scene.aabb.min, scene.aabb.max
    size = float(np.max(hi - lo))
    ground = wc.plane(4 * size)
    scene.add(ground, wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.9),
              _translate(0.5 * (lo[0] + hi[0]), lo[1], 0.5 * (lo[2] + hi[2])))
    return scene


def _translate(x, y, z):
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def cases():
    """name -> (scene factory, render kwargs factory). Factories so nothing renders at import."""
    aspect = SIZE[0] / SIZE[1]

    def demo(**kw):
        def build():
            cam, sun = _demo_view(aspect)
            return wc.demo_scene(), dict(camera=cam, lights=[sun], **kw)
        return build

    def two_lights():
        cam, sun = _demo_view(aspect)
        second = wc.DirectionalLight(direction=wc.sun_direction(cam.yaw - math.radians(60.0), math.radians(25.0)),
                                     color=(0.6, 0.7, 1.0), intensity=1.5)
        return wc.demo_scene(), dict(camera=cam, lights=[sun, second],
                                     shadows=wc.ShadowConfig(fit="tight", shadow_mode="pcf", pcf_radius=2),
                                     outputs=("color", "visibility"))

    def duck():
        scene = _duck()
        if scene is None:
            return None
        cam = wc.Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=aspect)
        cam.focus_on(scene.aabb)
        sun = wc.DirectionalLight(direction=wc.sun_direction(cam.yaw + math.radians(140.0), math.radians(38.0)),
                                  intensity=3.0)
        return scene, dict(camera=cam, lights=[sun], shadows=wc.ShadowConfig(fit="tight", shadow_mode="hard"),
                           outputs=("color", "visibility", "depth"))

    all_outputs = ("color", "depth", "normal", "visibility", "cascade", "hdr")
    return {
        "demo_pcf": demo(shadows=wc.ShadowConfig(fit="tight"), outputs=all_outputs),
        "demo_no_shadows": demo(shadows=None, outputs=("color", "hdr", "visibility", "cascade")),
        "demo_stable_hard": demo(shadows=wc.ShadowConfig(fit="stable", shadow_mode="hard", cascade_count=3),
                                 outputs=("color", "visibility", "cascade")),
        "demo_pcss_accumulate": demo(shadows=wc.ShadowConfig(fit="tight", shadow_mode="pcss",
                                                              light_angular_diameter=0.03),
                                     outputs=("color", "visibility", "hdr", "depth"), accumulate=4, seed=3),
        "demo_jitter_light": demo(shadows=wc.ShadowConfig(fit="tight", shadow_mode="hard",
                                                           light_angular_diameter=0.05),
                                  outputs=("color", "visibility"), accumulate=3, seed=1, jitter_light=True),
        "demo_contact": demo(shadows=wc.ShadowConfig(fit="tight", contact_shadows=True, contact_distance=1.0),
                             outputs=("color", "contact", "visibility")),
        "demo_debug_cascades": demo(shadows=wc.ShadowConfig(fit="tight"), debug_view="cascades"),
        "demo_debug_visibility": demo(shadows=wc.ShadowConfig(fit="tight"), debug_view="visibility"),
        "demo_debug_normals": demo(shadows=wc.ShadowConfig(fit="tight"), debug_view="normals"),
        "two_lights": two_lights,
        "duck_hard": duck,
    }


def render_case(renderer, build):
    """{output name: array} for one case, or None when its asset is missing."""
    made = build()
    if made is None:
        return None
    scene, kw = made
    if kw.get("accumulate", 1) > 1:
        kw.setdefault("jitter_pixels", False)
    frame = renderer.render(scene, kw.pop("camera"), kw.pop("lights"), frame_index=7, **kw)
    out = {}
    for name in ("color", "depth", "normal", "visibility", "cascade", "hdr", "contact"):
        value = getattr(frame, name)
        if value is not None:
            out[name] = value
    return out


def record() -> None:
    renderer = wc.Renderer(*SIZE, **RENDERER_OPTIONS)
    arrays = {"adapter": np.array(renderer.adapter_summary)}
    for name, build in cases().items():
        result = render_case(renderer, build)
        if result is None:
            print(f"skipped {name}: asset missing", file=sys.stderr)
            continue
        for output, value in result.items():
            arrays[f"{name}/{output}"] = value
    REFERENCE_FILE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE_FILE, **arrays)
    print(f"wrote {REFERENCE_FILE} ({REFERENCE_FILE.stat().st_size // 1024} KiB, {len(arrays) - 1} arrays)")


if __name__ == "__main__":
    record()
