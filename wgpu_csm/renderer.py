"""Offscreen renderer: one frame = upload frame data, shadow pass per cascade layer, forward pass, readback.

Everything GPU-side is created once and reused: pipelines, bind groups, render targets and readback buffers
are rebuilt only when the image size, the shadow-map size or the scene changes. Per frame the CPU packs a
few numpy records, culls instances with vectorised AABB tests and records one command buffer.
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import wgpu

from .camera import Camera
from .gpu.device import GpuContext, get_context
from .gpu.resources import SceneGpu, create_buffer
from .layouts import (
    DEBUG_MODE_CODES,
    FRAME_UNIFORMS,
    SHADOW_MODE_CODES,
    SHADOW_UNIFORMS,
    column_major,
)
from .light import GPU_DIRECTIONAL_LIGHT, DirectionalLight, disc_samples, jittered_light, pack_lights
from .passes.accumulate_pass import AccumulatePass
from .passes.common import material_bind_group_layout
from .passes.contact_shadow_pass import ContactShadowPass
from .passes.depth_prepass import DepthPrepass
from .passes.forward_pass import TARGETS, ForwardPass
from .passes.shadow_pass import ShadowPass, bias_clamp_exponent
from .poisson import BLOCKER_SAMPLES, FILTER_SAMPLES
from .scene import Scene
from .shadow import (
    MAX_SHADOW_LIGHTS,
    ShadowCascades,
    ShadowConfig,
    aabbs_outside_planes,
    compute_shadow_cascades,
    frustum_planes,
)

__all__ = ["Renderer", "Frame", "OUTPUTS"]

OUTPUTS = ("color", "depth", "normal", "visibility", "cascade", "hdr", "contact")
_OUTPUT_TARGET = {
    "color": "color",
    "depth": "normal_depth",
    "normal": "normal_depth",
    "visibility": "visibility",
    "cascade": "cascade",
    "hdr": "hdr",
    "contact": "contact",
}
BU = wgpu.BufferUsage
MAX_SIZE = 8192


@dataclass
class Frame:
    """One rendered frame. Arrays are (H, W, ...) with row 0 at the top of the image.

    Attributes:
        color: (H, W, 4) uint8, sRGB-encoded, tone-mapped.
        depth: (H, W) float32 linear view depth in metres (planar, along the view axis), inf where empty.
        normal: (H, W, 3) float32 world-space shading normals (facing the camera), 0 where empty.
        visibility: (L, H, W) float32, one plane per light in the order given: 1 lit, 0 shadowed (before N.L).
            Lights without shadows are 1; a surface turned away from a light is 0 for that light.
        cascade: (H, W) int8 cascade index of the primary shadow-casting light, -1 where nothing was drawn,
            beyond max_distance, or without shadows.
        hdr: (H, W, 3) float32 linear radiance before exposure and tone mapping.
        contact: (H, W) float32 contact-shadow mask of the primary shadow-casting light, 1 = lit (all ones
            when ShadowConfig.contact_shadows is off).
        cascades: per light, its ShadowCascades (None for lights without shadows).
        timings: seconds spent recording on the CPU, waiting for the GPU and readback, converting.
    """

    width: int
    height: int
    color: np.ndarray | None = None
    depth: np.ndarray | None = None
    normal: np.ndarray | None = None
    visibility: np.ndarray | None = None
    cascade: np.ndarray | None = None
    hdr: np.ndarray | None = None
    contact: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    cascades: list[ShadowCascades | None] = field(default_factory=list)

    def _repr_png_(self) -> bytes | None:
        if self.color is None:
            return None
        import io

        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(self.color, "RGBA").save(buf, format="PNG")
        return buf.getvalue()

    def side_by_side(self):
        """A PIL image of colour | primary visibility (grey) | cascade index (red, green, blue, yellow) for the
        outputs this frame has, for a quick look in a notebook."""
        from PIL import Image

        panels = []
        if self.color is not None:
            panels.append(self.color[..., :3])
        if self.visibility is not None and len(self.visibility):
            g = np.round(np.clip(self.visibility[0], 0, 1) * 255).astype(np.uint8)
            panels.append(np.stack([g, g, g], axis=-1))
        if self.cascade is not None:
            palette = np.array([[255, 51, 51], [51, 255, 51], [51, 51, 255], [255, 255, 51], [40, 40, 40]], np.uint8)
            panels.append(palette[np.where(self.cascade < 0, 4, self.cascade)])
        if not panels:
            raise ValueError("this frame has none of the outputs color, visibility, cascade")
        return Image.fromarray(np.concatenate(panels, axis=1))

    def save(self, path: str) -> str:
        """Write the colour image as PNG; returns the path."""
        if self.color is None:
            raise ValueError("this frame has no colour output; render with outputs including 'color'")
        from PIL import Image

        Image.fromarray(self.color, "RGBA").save(path)
        return path


def _check_size(width: int, height: int) -> tuple[int, int]:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= MAX_SIZE:
            raise ValueError(f"{name} must be an integer in [1, {MAX_SIZE}], got {v!r}")
    return int(width), int(height)


def _same_key(a: tuple, b: tuple | None) -> bool:
    """Cache keys: the first three items compared by identity, the rest by value."""
    if b is None:
        return False
    return all(x is y for x, y in zip(a[:3], b[:3], strict=True)) and a[3:] == b[3:]


def check_accumulation(accumulate, seed) -> None:
    """ValueError unless accumulate is an integer in [1, 1024] and seed an integer >= 0."""
    if isinstance(accumulate, bool) or not isinstance(accumulate, (int, np.integer)) or not 1 <= accumulate <= 1024:
        raise ValueError(f"accumulate must be an integer in [1, 1024], got {accumulate!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")


def _check_rgb(value, name: str) -> np.ndarray:
    c = np.asarray(value, dtype=np.float64).reshape(-1)
    if c.shape not in ((3,), (4,)) or not np.all(np.isfinite(c)) or np.any(c < 0):
        raise ValueError(f"{name} must be 3 (or 4) finite values >= 0, got {value!r}")
    return c


class Renderer:
    """Offscreen renderer of a Scene seen by a Camera under DirectionalLights with cascaded shadows.

    Args:
        width, height: image size in pixels (1-8192).
        shadows: default ShadowConfig for ``render`` (``None`` disables shadows).
        exposure: linear multiplier before the ACES tone map (> 0).
        ambient_sky, ambient_ground: hemisphere ambient radiance (linear RGB).
        background: linear RGBA clear colour where nothing is drawn.
        adapter: adapter choice (see ``wgpu_csm.gpu.device``); default from WGPU_CSM_ADAPTER.

    Example::

        renderer = Renderer(640, 360)
        frame = renderer.render(scene, cam, [sun], outputs=("color", "depth", "visibility"))
    """

    def __init__(
        self,
        width: int = 1280,
        height: int = 720,
        *,
        shadows: ShadowConfig | None = None,
        exposure: float = 1.0,
        ambient_sky: Sequence[float] = (0.16, 0.18, 0.22),
        ambient_ground: Sequence[float] = (0.07, 0.06, 0.05),
        background: Sequence[float] = (0.32, 0.42, 0.58, 1.0),
        adapter: str | None = None,
    ) -> None:
        self.width, self.height = _check_size(width, height)
        self.shadows = ShadowConfig() if shadows is None else shadows
        self.exposure = exposure
        self.ambient_sky = _check_rgb(ambient_sky, "ambient_sky")[:3]
        self.ambient_ground = _check_rgb(ambient_ground, "ambient_ground")[:3]
        bg = _check_rgb(background, "background")
        self.background = tuple(float(v) for v in (bg if len(bg) == 4 else np.append(bg, 1.0)))
        self.context: GpuContext = get_context(adapter)
        self.device = self.context.device
        dev = self.device
        self.material_layout = material_bind_group_layout(dev)
        self.shadow_pass = ShadowPass(dev, self.material_layout)
        self.forward_pass = ForwardPass(dev, self.material_layout)
        self._accumulate_pass = None
        self._contact_pass = None
        self._depth_prepass = None
        self._contact_drawn = False
        self._maps_key: tuple | None = None
        self.material_sampler = dev.create_sampler(
            address_mode_u="repeat", address_mode_v="repeat", mag_filter="linear", min_filter="linear",
            mipmap_filter="linear", max_anisotropy=1,
        )
        self.gather_sampler = dev.create_sampler(mag_filter="nearest", min_filter="nearest")
        disks = np.concatenate([BLOCKER_SAMPLES, FILTER_SAMPLES]).astype(np.float32)
        self.poisson_buffer = dev.create_buffer_with_data(data=disks, usage=BU.STORAGE)
        self.frame_buffer = create_buffer(dev, "frame", FRAME_UNIFORMS.itemsize, BU.UNIFORM | BU.COPY_DST)
        self.shadow_buffer = create_buffer(dev, "shadow", SHADOW_UNIFORMS.itemsize, BU.UNIFORM | BU.COPY_DST)
        self._frame = np.zeros(1, FRAME_UNIFORMS)
        self._shadow = np.zeros(1, SHADOW_UNIFORMS)
        self._light_capacity = 0
        self.light_buffer: wgpu.GPUBuffer | None = None
        self._light_records = np.zeros(0, GPU_DIRECTIONAL_LIGHT)
        self._ensure_light_capacity(4)
        self._dummy_shadow = dev.create_texture(
            label="no_shadow", size=(1, 1, 1), format=wgpu.TextureFormat.depth32float,
            usage=wgpu.TextureUsage.TEXTURE_BINDING,
        )
        self._dummy_shadow_view = self._dummy_shadow.create_view(dimension="2d-array")
        self._scenes: weakref.WeakKeyDictionary[Scene, SceneGpu] = weakref.WeakKeyDictionary()
        self._bind_group_key: tuple | None = None
        self._bind_group0 = None
        self._targets: dict[str, tuple] = {}
        self.frame_index = 0
        self.last_timings: dict[str, float] = {}
        self._allocate_targets()

    # ---- properties ---------------------------------------------------------------------------------------

    @property
    def exposure(self) -> float:
        return self._exposure

    @exposure.setter
    def exposure(self, value: float) -> None:
        v = float(value)
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"exposure must be a finite number > 0, got {value!r}")
        self._exposure = v

    @property
    def accumulate_pass(self) -> AccumulatePass:
        """Built on the first accumulated render."""
        if self._accumulate_pass is None:
            self._accumulate_pass = AccumulatePass(self.device)
        return self._accumulate_pass

    @property
    def contact_pass(self) -> ContactShadowPass:
        """Built on the first frame with contact shadows."""
        if self._contact_pass is None:
            self._contact_pass = ContactShadowPass(self.device, self.frame_buffer)
        return self._contact_pass

    @property
    def depth_prepass(self) -> DepthPrepass:
        if self._depth_prepass is None:
            self._depth_prepass = DepthPrepass(self.device, self.shadow_pass)
        return self._depth_prepass

    @property
    def color_view(self):
        """The colour target of the last frame (rgba8unorm-srgb), for presenting without a readback."""
        return self._targets["color"][1]

    @property
    def shadow_map_view(self):
        """The shadow-map array view the last frame sampled (a 1x1 placeholder before any shadowed frame)."""
        view = self.shadow_pass.array_view
        return view if view is not None else self._dummy_shadow_view

    @property
    def shadow_layers(self) -> int:
        """Layers in ``shadow_map_view`` (shadow-casting lights x cascades; 0 before any shadowed frame)."""
        return self.shadow_pass.layers if self.shadow_pass.array_view is not None else 0

    @property
    def adapter_summary(self) -> str:
        return self.context.summary()

    # ---- resources ----------------------------------------------------------------------------------------

    def resize(self, width: int, height: int) -> None:
        """Change the image size; render targets and readback buffers are rebuilt once."""
        w, h = _check_size(width, height)
        if (w, h) != (self.width, self.height):
            self.width, self.height = w, h
            self._allocate_targets()

    def _allocate_targets(self) -> None:
        for tex, _view, buf, _row in self._targets.values():
            tex.destroy()
            buf.destroy()
        self._targets = {}
        dev, w, h = self.device, self.width, self.height
        usage = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC | wgpu.TextureUsage.TEXTURE_BINDING
        for name, (_wgsl_type, fmt, bpp) in TARGETS.items():
            tex = dev.create_texture(label=f"target.{name}", size=(w, h, 1), format=fmt, usage=usage)
            row = (w * bpp + 255) // 256 * 256  # copies need 256-byte aligned rows
            buf = create_buffer(dev, f"readback.{name}", row * h, BU.COPY_DST | BU.MAP_READ)
            self._targets[name] = (tex, tex.create_view(), buf, row)
        self.depth_texture = dev.create_texture(
            label="depth", size=(w, h, 1), format=wgpu.TextureFormat.depth32float,
            usage=wgpu.TextureUsage.RENDER_ATTACHMENT,
        )
        self.depth_view = self.depth_texture.create_view()
        # Contact shadows: the depth prepass and the mask the ray march writes.
        self.prepass_depth = dev.create_texture(
            label="prepass_depth", size=(w, h, 1), format=wgpu.TextureFormat.depth32float,
            usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING,
        )
        self.prepass_view = self.prepass_depth.create_view()
        mask = dev.create_texture(
            label="contact_mask", size=(w, h, 1), format=wgpu.TextureFormat.r32float,
            usage=wgpu.TextureUsage.STORAGE_BINDING | wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_SRC,
        )
        row = (w * 4 + 255) // 256 * 256
        self._targets["contact"] = (mask, mask.create_view(),
                                    create_buffer(dev, "readback.contact", row * h, BU.COPY_DST | BU.MAP_READ), row)

    def _ensure_light_capacity(self, n: int) -> None:
        if n <= self._light_capacity:
            return
        cap = max(4, 1 << (n - 1).bit_length())
        self.light_buffer = create_buffer(self.device, "lights", cap * 32, BU.STORAGE | BU.COPY_DST)
        self._light_records = np.zeros(cap, GPU_DIRECTIONAL_LIGHT)
        self._light_capacity = cap

    def _scene_gpu(self, scene: Scene) -> SceneGpu:
        sg = self._scenes.get(scene)
        stale = sg is not None and (
            len(scene.meshes) != len(sg.meshes)
            or len(scene.materials) != len(sg.material_bind_groups)
            or scene.instance_count > len(sg._instances)
        )
        if sg is None or stale:
            sg = SceneGpu(self.device, scene, self.material_layout, self.material_sampler)
            self._scenes[scene] = sg
        else:
            sg.update(scene)
        return sg

    def _forward_bind_group(self, sg: SceneGpu, shadow_view):
        # Keyed by the objects themselves (held here), not their id(): a freed SceneGpu's id can be reused by
        # the next one, and a bind group of the old buffers would then be drawn with.
        contact_view = self._targets["contact"][1]
        key = (sg, self.light_buffer, shadow_view, contact_view)
        cached = self._bind_group_key
        if cached is None or any(a is not b for a, b in zip(cached, key, strict=True)):
            self._bind_group0 = self.device.create_bind_group(
                layout=self.forward_pass.layout0,
                entries=[
                    {"binding": 0, "resource": {"buffer": self.frame_buffer}},
                    {"binding": 1, "resource": {"buffer": self.light_buffer}},
                    {"binding": 2, "resource": {"buffer": sg.instance_buffer}},
                    {"binding": 3, "resource": {"buffer": sg.draw_ids_buffer}},
                    {"binding": 4, "resource": {"buffer": sg.material_buffer}},
                    {"binding": 5, "resource": {"buffer": self.shadow_buffer}},
                    {"binding": 6, "resource": shadow_view},
                    {"binding": 7, "resource": self.gather_sampler},
                    {"binding": 8, "resource": {"buffer": self.poisson_buffer}},
                    {"binding": 9, "resource": contact_view},
                ],
            )
            self._bind_group_key = key
        return self._bind_group0

    # ---- rendering ----------------------------------------------------------------------------------------

    def render(
        self,
        scene: Scene,
        camera: Camera,
        lights: Iterable[DirectionalLight] = (),
        *,
        shadows: ShadowConfig | None | str = "default",
        outputs: Sequence[str] = ("color",),
        debug_view: str | None = None,
        frame_index: int | None = None,
        accumulate: int = 1,
        seed: int = 0,
        jitter_light: bool = False,
        readback: bool = True,
    ) -> Frame:
        """Render one frame and read the requested outputs back.

        Args:
            scene: what to draw.
            camera: the view. Its aspect is replaced by width/height for this frame if it differs
                (the camera object itself is not changed).
            lights: directional lights; the first 4 with ``cast_shadows`` get cascaded shadows.
            shadows: a ShadowConfig, ``None`` for no shadows, or the renderer's default config.
            outputs: any of 'color', 'depth', 'normal', 'visibility', 'cascade', 'hdr', 'contact'.
            debug_view: None, 'cascades' (cascade colours over the image), 'visibility' (primary light's
                visibility as grey) or 'normals'. Single frames only (``accumulate=1``).
            frame_index: frame counter for the temporal part of the PCSS rotation (default: one more per call).
            accumulate: render this many sub-frames (1-1024) with new PCSS rotations and average colour, HDR
                and visibility in linear space on the GPU: noise-free soft shadows for offscreen renders.
            seed: with ``accumulate``, picks the sub-frames' rotations and light jitter; the same seed gives
                bit-identical images on the same machine.
            jitter_light: with ``accumulate``, also spread each light's direction over the disc of the
                config's ``light_angular_diameter`` (stratified), so even hard or PCF shadows average into
                the penumbra of a real sun.
            readback: False leaves the image on the GPU (``color_view``) for a window to present, and returns a
                Frame without arrays (single frames only).
        """
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a wgpu_csm.Scene, got {type(scene).__name__}")
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a wgpu_csm.Camera, got {type(camera).__name__}")
        lights = list(lights)
        for i, light in enumerate(lights):
            if not isinstance(light, DirectionalLight):
                raise TypeError(f"lights[{i}] must be a wgpu_csm.DirectionalLight, got {type(light).__name__}")
        if isinstance(outputs, str):
            outputs = (outputs,)
        unknown = [o for o in outputs if o not in OUTPUTS]
        if unknown or not outputs:
            raise ValueError(f"outputs must be a non-empty subset of {OUTPUTS}, got {tuple(outputs)!r}")
        if debug_view not in DEBUG_MODE_CODES:
            valid = [k for k in DEBUG_MODE_CODES if k is not None]
            raise ValueError(f"debug_view must be None or one of {valid}, got {debug_view!r}")
        config = self.shadows if isinstance(shadows, str) and shadows == "default" else shadows
        if config is not None and not isinstance(config, ShadowConfig):
            raise TypeError(f"shadows must be a ShadowConfig or None, got {type(config).__name__}")
        check_accumulation(accumulate, seed)
        if accumulate > 1 and debug_view is not None:
            raise ValueError("debug_view works on single frames; use accumulate=1 with a debug_view")
        if accumulate > 1 and not readback:
            raise ValueError("readback=False works on single frames; use accumulate=1")
        t_start = time.perf_counter()
        if frame_index is None:
            frame_index = self.frame_index
        self.frame_index = int(frame_index) + 1

        aspect = self.width / self.height
        cam = camera
        if not math.isclose(camera.aspect, aspect, rel_tol=1e-9):
            cam = camera.copy()
            cam.aspect = aspect
        sg = self._scene_gpu(scene)
        # The forward pass always draws colour (attachment 0); only the requested outputs are read back.
        wanted = {_OUTPUT_TARGET[o] for o in outputs}
        frame = Frame(self.width, self.height)
        if accumulate == 1:
            encoder, casters, frame.cascades = self._record_view(sg, scene, cam, lights, config,
                                                                 wanted | {"color"}, debug_view, int(frame_index))
            if readback:
                for name in wanted:
                    self._copy_target(encoder, name)
            self.device.queue.submit([encoder.finish()])
            t_submit = time.perf_counter()
            raw = {name: self._read(name) for name in wanted} if readback else {}
        else:
            casters, t_submit, raw = self._render_accumulated(sg, scene, cam, lights, config, wanted,
                                                              int(accumulate), int(seed), bool(jitter_light), frame)
        t_read = time.perf_counter()
        if readback:
            self._fill_frame(frame, raw, outputs, lights, casters)
        self.last_timings = {
            "cpu_record_s": t_submit - t_start,  # validation, culling, packing, encoding (Python + driver)
            "gpu_and_readback_s": t_read - t_submit,  # waiting for the GPU and copying the images out
            "convert_s": time.perf_counter() - t_read,
        }
        frame.timings = dict(self.last_timings)
        return frame

    def _render_accumulated(self, sg, scene, cam, lights, config, wanted, n, seed, jitter, frame):
        """N sub-frames averaged on the GPU; the outputs that do not change (depth, normal, cascade) come from
        the last sub-frame."""
        sub_targets = (wanted - {"color"}) | {"hdr", "visibility"}
        acc = self.accumulate_pass
        acc.ensure(self.width, self.height, self._targets["hdr"][1], self._targets["visibility"][1])
        diameter = config.light_angular_diameter if config is not None else 0.0
        offsets = disc_samples(n, seed)
        for i in range(n):
            sub_lights = lights
            if jitter and diameter > 0:
                sub_lights = [jittered_light(lt, offsets[i], diameter / 2.0) for lt in lights]
            # Without jitter only the rotation changes between sub-frames: the shadow maps and the depth
            # prepass of the first one serve them all.
            encoder, casters, frame.cascades = self._record_view(sg, scene, cam, sub_lights, config, sub_targets,
                                                                 None, seed * n + i, redraw=jitter or i == 0)
            acc.write_params(1.0 / n, i == 0, self.background, self._exposure)
            acc.record_add(encoder)
            if i == n - 1:
                acc.record_resolve(encoder, {"color", "hdr", "visibility"} & wanted)
                for name in wanted - {"color", "hdr", "visibility"}:
                    self._copy_target(encoder, name)
            self.device.queue.submit([encoder.finish()])
        t_submit = time.perf_counter()
        raw = {}
        for name in wanted:
            if name in ("color", "hdr", "visibility"):
                raw[name] = acc.read(name)
            else:
                raw[name] = self._read(name)
        return casters, t_submit, raw

    def _copy_target(self, encoder, name: str) -> None:
        tex, _view, buf, row = self._targets[name]
        encoder.copy_texture_to_buffer(
            {"texture": tex},
            {"buffer": buf, "offset": 0, "bytes_per_row": row, "rows_per_image": self.height},
            (self.width, self.height, 1),
        )

    def _record_view(self, sg: SceneGpu, scene: Scene, cam: Camera, lights: list[DirectionalLight],
                     config: ShadowConfig | None, wanted: set[str], debug_view: str | None, frame_index: int,
                     redraw: bool = True):
        """Upload this view's frame data and record its shadow and forward passes into a new encoder.

        ``redraw=False`` keeps the shadow maps and depth prepass of the previous call (same view and lights).

        Returns (encoder, shadow-casting light indices, per-light ShadowCascades or None)."""
        # -- lights and shadow slots
        self._ensure_light_capacity(len(lights))
        records = self._light_records
        records[:] = 0
        if lights:
            pack_lights(lights, out=records)
        casters = [i for i, lt in enumerate(lights) if lt.cast_shadows][:MAX_SHADOW_LIGHTS]
        if config is None or scene.instance_count == 0:
            casters = []
        cascades_per_light: list[ShadowCascades | None] = [None] * len(lights)
        layer_vps = []
        if casters:
            for li in casters:
                cascades_per_light[li] = compute_shadow_cascades(cam, lights[li].direction, config, scene.aabb)
            layer_vps = [cascades_per_light[li].view_proj for li in casters]
            self._pack_shadow_uniforms(config, [cascades_per_light[li] for li in casters],
                                       [lights[li].direction for li in casters])
            self.shadow_pass.ensure_map(config.resolution, len(casters) * config.cascade_count)
            shadow_view = self.shadow_pass.array_view
        else:
            sd = self._shadow[0]
            sd["cascade_count"] = 1
            sd["max_distance"] = 0.0
            shadow_view = self._dummy_shadow_view
        contact = bool(casters) and config.contact_shadows
        self._pack_frame_uniforms(cam, len(lights), len(casters), debug_view, frame_index, contact)

        # -- draw lists: camera, then one per shadow layer
        draws, layer_draws = [], []
        if scene.instance_count:
            lo, hi = scene.instance_aabbs()
            visible = ~aabbs_outside_planes(frustum_planes(cam.view_projection), lo, hi)
            draws, end = sg.groups.select(visible, sg.draw_ids, 0)
            for vps in layer_vps:
                for vp in vps:
                    cast = sg.casts_shadow & ~aabbs_outside_planes(frustum_planes(vp), lo, hi)
                    d, end = sg.groups.select(cast, sg.draw_ids, end)
                    layer_draws.append(d)
            self.device.queue.write_buffer(sg.draw_ids_buffer, 0, sg.draw_ids[:end])

        queue = self.device.queue
        queue.write_buffer(self.frame_buffer, 0, self._frame)
        queue.write_buffer(self.shadow_buffer, 0, self._shadow)
        queue.write_buffer(self.light_buffer, 0, records)
        all_vps = np.concatenate(layer_vps) if layer_vps else None
        if all_vps is not None:
            self.shadow_pass.upload(all_vps)

        # -- record
        encoder = self.device.create_command_encoder(label="frame")
        redraw_maps = redraw
        if layer_draws and redraw:
            # Shadow maps depend only on the scene, the config and the cascades' view-projections: when none of
            # them changed since the maps were drawn (a still camera and sun, as in a viewer that is idling or
            # being panned with a stable fit), the maps on the GPU are still right and are not drawn again.
            key = (sg, self.shadow_pass.texture, config, scene.version, config.version, all_vps.tobytes())
            redraw_maps = not _same_key(key, self._maps_key)
            self._maps_key = key
        if layer_draws and redraw_maps:
            clamp_exps = [
                bias_clamp_exponent(float(tw), float(dr))
                for li in casters
                for tw, dr in zip(cascades_per_light[li].texel_world_size, cascades_per_light[li].depth_range,
                                  strict=True)
            ]
            self.shadow_pass.record(encoder, sg, layer_draws, config.slope_bias, clamp_exps,
                                    caster_cull=config.caster_cull.value)
        if contact:
            if redraw:
                self.depth_prepass.record(encoder, self.prepass_view, sg, draws, cam.view_projection)
            self.contact_pass.record(encoder, self.prepass_view, self._targets["contact"][1],
                                     (self.width, self.height), lights[casters[0]].direction, config, frame_index)
        bg0 = self._forward_bind_group(sg, shadow_view)
        views = {name: self._targets[name][1] for name in wanted if name != "contact"}
        filter_code = SHADOW_MODE_CODES[config.shadow_mode.value] if casters else SHADOW_MODE_CODES["hard"]
        self.forward_pass.record(encoder, views, self.depth_view, bg0, sg, draws, self.background, filter_code)
        self._contact_drawn = contact
        return encoder, casters, cascades_per_light

    def _pack_shadow_uniforms(self, config: ShadowConfig, cascades: list[ShadowCascades], dirs) -> None:
        sd = self._shadow[0]
        for slot, (sc, direction) in enumerate(zip(cascades, dirs, strict=True)):
            n = sc.count
            sd["view_proj"][slot * 4 : slot * 4 + n] = column_major(sc.view_proj)
            sd["texel_world_size"][slot, :n] = sc.texel_world_size
            sd["light_size_uv"][slot, :n] = sc.light_size_uv
            sd["pcss_scale"][slot, :n] = sc.pcss_scale
            sd["uv_scale_y"][slot, :n] = sc.uv_scale_y
            sd["slope_scale"][slot, :n] = sc.width_x / sc.depth_range
            sd["light_dir"][slot, :3] = direction
        first = cascades[0]
        sd["splits"][:] = 0
        sd["splits"][: first.count] = first.splits
        sd["cascade_count"] = config.cascade_count
        sd["mode"] = SHADOW_MODE_CODES[config.shadow_mode.value]
        sd["pcf_radius"] = config.pcf_radius
        sd["resolution"] = config.resolution
        sd["texel_size"] = 1.0 / config.resolution
        sd["normal_offset"] = config.normal_offset
        sd["blend_width"] = config.blend_width
        sd["fade_width"] = config.distance_fade_width
        sd["max_distance"] = first.max_distance
        sd["blocker_samples"], sd["pcf_samples"] = config.pcss_samples
        sd["flags"] = (1 if config.pcss_blocker_early_out else 0) | (0 if config.receiver_plane_bias else 2)

    def _pack_frame_uniforms(self, cam: Camera, light_count: int, shadow_lights: int, debug_view, frame_index,
                             contact: bool):
        fr = self._frame[0]
        fr["view"] = column_major(cam.view)
        fr["proj"] = column_major(cam.projection)
        fr["view_proj"] = column_major(cam.view_projection)
        fr["inv_view_proj"] = column_major(cam.inv_view_projection)
        fr["camera_pos_exposure"][:3] = cam.position
        fr["camera_pos_exposure"][3] = self._exposure
        fr["ambient_sky"][:3] = self.ambient_sky
        fr["ambient_ground"][:3] = self.ambient_ground
        fr["screen"] = (self.width, self.height, 1.0 / self.width, 1.0 / self.height)
        fr["light_count"] = light_count
        fr["frame_index"] = frame_index & 0xFFFFFFFF
        fr["debug_mode"] = DEBUG_MODE_CODES[debug_view]
        fr["shadow_light_count"] = shadow_lights
        fr["near"], fr["far"] = cam.near, cam.far
        fr["flags"] = 1 if contact else 0

    def _fill_frame(self, frame: Frame, raw: dict, outputs, lights, casters) -> None:
        if "color" in outputs:
            frame.color = raw["color"]
        if "depth" in outputs or "normal" in outputs:
            nd = raw["normal_depth"]
            if "depth" in outputs:
                d = nd[..., 3].copy()
                d[d <= 0] = np.inf
                frame.depth = d
            if "normal" in outputs:
                frame.normal = np.ascontiguousarray(nd[..., :3])
        if "visibility" in outputs:
            lanes = raw["visibility"].astype(np.float32)
            vis = np.ones((len(lights), self.height, self.width), np.float32)
            for slot, li in enumerate(casters):
                vis[li] = lanes[..., slot]
            frame.visibility = vis
        if "cascade" in outputs:
            frame.cascade = raw["cascade"][..., 0].astype(np.int8)
        if "hdr" in outputs:
            frame.hdr = np.ascontiguousarray(raw["hdr"][..., :3], dtype=np.float32)
        if "contact" in outputs:
            frame.contact = raw["contact"][..., 0] if self._contact_drawn else np.ones((self.height, self.width),
                                                                                        np.float32)

    def _read(self, name: str) -> np.ndarray:
        _tex, _view, buf, row = self._targets[name]
        bpp = 4 if name == "contact" else TARGETS[name][2]
        dtype, channels = {
            "color": (np.uint8, 4), "normal_depth": (np.float32, 4), "visibility": (np.float16, 4),
            "cascade": (np.int8, 1), "hdr": (np.float16, 4), "contact": (np.float32, 1),
        }[name]
        buf.map_sync(wgpu.MapMode.READ)
        try:
            data = np.frombuffer(buf.read_mapped(copy=False), np.uint8).reshape(self.height, row)
            px = data[:, : self.width * bpp].copy()
        finally:
            buf.unmap()
        return px.view(dtype).reshape(self.height, self.width, channels)

    # ---- debug --------------------------------------------------------------------------------------------

    def shadow_map_layer(self, layer: int = 0) -> np.ndarray:
        """The last rendered shadow-map layer (slot * cascade_count + cascade) as (res, res) float32 depth
        (reverse-Z: 1 nearest the light, 0 = nothing drawn)."""
        return self.shadow_pass.read_layer(layer)

    def release(self) -> None:
        """Free GPU resources held by this renderer (the shared device stays)."""
        for tex, _view, buf, _row in self._targets.values():
            tex.destroy()
            buf.destroy()
        self._targets = {}
        if self.shadow_pass.texture is not None:
            self.shadow_pass.texture.destroy()
            self.shadow_pass.texture = None
        self._scenes = weakref.WeakKeyDictionary()
