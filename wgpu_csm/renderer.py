"""Offscreen renderer: orders the frame.

One frame = plan (pure: ``plan.plan_view``), upload (``FrameData``), then the fixed list of passes, each
``record(encoder, plan, scene_gpu)``: shadow maps, depth prepass, contact shadows, forward, accumulation; then
the read-back of the targets the asked-for outputs need, decoded into a ``Frame`` by the output registry.

Everything GPU-side is created once and reused: pipelines, bind groups, render targets and readback buffers are
rebuilt only when the image size, the shadow-map size or the scene changes. See docs/design.md.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
import weakref
from collections.abc import Iterable, Sequence

import numpy as np

from ._validate import MAX_SIZE, boolean, check_accumulation, check_size
from .camera import Camera
from .environment import Environment
from .frame import Frame
from .gpu.device import GpuContext, get_context
from .gpu.frame_data import FrameData
from .gpu.resources import SceneGpu
from .gpu.targets import RenderTargets
from .imaging import subpixel_offsets
from .light import DirectionalLight, disc_samples, jittered_light
from .outputs import OUTPUTS, DecodeContext
from .passes.accumulate_pass import ACCUMULATED, AccumulatePass
from .passes.casters import CasterPipelines
from .passes.common import material_bind_group_layout
from .passes.contact_shadow_pass import ContactShadowPass
from .passes.depth_fit_pass import DepthFitPass
from .passes.depth_prepass import DepthPrepass
from .passes.environment_pass import EnvironmentPass
from .passes.forward_pass import ForwardPass
from .passes.shadow_pass import ShadowPass
from .plan import ViewPlan, plan_view
from .render_settings import RenderSettings, check_render_args
from .scene import Scene
from .shadow import ShadowConfig

__all__ = ["Renderer", "Frame", "OUTPUTS", "MAX_SIZE", "check_accumulation"]



class Renderer(RenderSettings):
    """Offscreen renderer of a Scene seen by a Camera under DirectionalLights with cascaded shadows.

    Args:
        width, height: image size in pixels (1-8192).
        shadows: the ShadowConfig ``render`` takes when it is given none (``"default"``: ``ShadowConfig()``;
            ``None``: no shadows unless a render asks for them).
        exposure: linear multiplier before the tone map (> 0).
        exposure_ev: the same in stops (exposure = 2 ** exposure_ev, -24 to 24); give one of the two.
        ambient_sky, ambient_ground: hemisphere ambient radiance (linear RGB), used when ``environment`` is None.
        background: "environment" (the environment where nothing is drawn; the flat default colour without one)
            or a linear RGB(A) flat colour.
        msaa: 4 (default) multisamples colour and HDR 4x and resolves them; 1 turns it off. The data outputs
            (depth, normal, visibility, cascade, ...) are always exact at pixel centres.
        environment: what lights the scene besides the lights: an ``Environment`` (uniform, sky, HDR map),
            "sky" (``Environment.sky()``, whose sun follows the primary light; the default) or None /
            "hemisphere" for the cheap hemisphere ambient of ``ambient_sky`` / ``ambient_ground``.
            The environment's light is not shadowed (no ambient occlusion).
        tonemap: "aces" (default), "agx" or "linear" (a clamp).
        dither: dither colour by +-0.5 of an 8-bit step before quantisation (no banding; fixed per frame index).
        adapter: adapter choice (see ``wgpu_csm.gpu.device``); default from WGPU_CSM_ADAPTER.

    One Renderer may be shared by threads: ``render`` calls are serialised (a second caller waits for the
    first frame to finish). Renderers in different threads run side by side on the one device.

    Example::

        renderer = Renderer(640, 360)
        frame = renderer.render(scene, cam, [sun], outputs=("color", "depth", "visibility"))
    """

    def __init__(
        self,
        width: int = 1280,
        height: int = 720,
        *,
        shadows: ShadowConfig | None | str = "default",
        exposure: float = 1.0,
        exposure_ev: float | None = None,
        ambient_sky: Sequence[float] = (0.16, 0.18, 0.22),
        ambient_ground: Sequence[float] = (0.07, 0.06, 0.05),
        background: Sequence[float] | str = "environment",
        msaa: int = 4,
        environment: Environment | str | None = "sky",
        tonemap: str = "aces",
        dither: bool = True,
        adapter: str | None = None,
    ) -> None:
        self._width, self._height = check_size(width, height)
        self.shadows = shadows
        self.exposure = exposure
        if exposure_ev is not None:
            if exposure != 1.0:
                raise ValueError("give exposure (a linear multiplier) or exposure_ev (stops), not both")
            self.exposure_ev = exposure_ev
        self.ambient_sky = ambient_sky
        self.ambient_ground = ambient_ground
        self.background = background
        self.msaa = msaa
        self.environment = environment
        self.tonemap = tonemap
        self.dither = dither
        self.context: GpuContext = get_context(adapter)
        self.device = dev = self.context.device
        self.material_layout = material_bind_group_layout(dev)
        self.frame_data = FrameData(dev)
        self.targets = RenderTargets(dev, self.width, self.height)
        casters = CasterPipelines(dev, self.material_layout, self.frame_data)
        # PCSS's coarse bounds skip blocker searches on a GPU; on a CPU adapter every branch runs (coarse_max.py).
        self.shadow_pass = ShadowPass(dev, casters, coarse_bounds=not self.context.is_cpu)
        self.accumulate_pass = AccumulatePass(dev, self.targets)
        self.environment_pass = EnvironmentPass(dev, self.frame_data)
        self.forward_pass = ForwardPass(dev, self.material_layout, self.frame_data, self.targets, self.shadow_pass,
                                        self.environment_pass, quad_shared_search=self.context.fine_derivatives)
        self.depth_fit_pass = DepthFitPass(dev, self.frame_data, self.targets)
        # The frame, in order. Each pass reads the plan and skips itself when the plan does not need it. The depth
        # fit reads the prepass and writes the cascades the shadow pass draws with.
        self.passes = (
            DepthPrepass(dev, casters, self.targets),
            self.depth_fit_pass,
            self.shadow_pass,
            ContactShadowPass(dev, self.frame_data, self.targets),
            self.environment_pass,
            self.forward_pass,
            self.accumulate_pass,
        )
        self._scenes: weakref.WeakKeyDictionary[Scene, SceneGpu] = weakref.WeakKeyDictionary()
        self._lock = threading.Lock()
        self._released = False
        self.frame_index = 0
        self.last_timings: dict[str, float] = {}

    # ---- properties ----------------------------------------------------------------------------------------

    @property
    def color_view(self):
        """The colour target of the last frame (rgba8unorm-srgb), for presenting without a readback."""
        return self.targets.view("color")

    @property
    def shadow_map_view(self):
        """The shadow-map array view of the last shadowed frame (a 1x1 placeholder before any), its texels in their
        depth epochs (``shadow_pass.layer_depth_scale``; ``shadow_map_layer`` returns depths)."""
        view = self.shadow_pass.array_view
        return view if view is not None else self.frame_data.no_shadow_view

    @property
    def shadow_layers(self) -> int:
        """Layers in ``shadow_map_view`` (shadow-casting lights x cascades; 0 before any shadowed frame)."""
        return self.shadow_pass.layers

    @property
    def adapter_summary(self) -> str:
        return self.context.summary()

    # ---- resources ----------------------------------------------------------------------------------------

    def resize(self, width: int, height: int) -> None:
        """Change the image size; render targets and readback buffers are rebuilt once."""
        w, h = check_size(width, height)
        with self._lock:
            self._check_alive()
            self._width, self._height = w, h
            self.targets.resize(w, h)

    def _scene_gpu(self, scene: Scene) -> SceneGpu:
        sg = self._scenes.get(scene)
        if sg is None or not sg.fits(scene):
            sg = SceneGpu(self.device, scene, self.material_layout, self.frame_data.material_sampler)
            self._scenes[scene] = sg
        else:
            sg.update(scene)
        return sg

    def _check_alive(self) -> None:
        if self._released:
            raise RuntimeError("this Renderer was released (Renderer.release()); create a new Renderer")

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
        jitter_pixels: bool = True,
        readback: bool = True,
        shadow_stats: bool = False,
    ) -> Frame:
        """Render one frame and read the requested outputs back.

        Args:
            scene: what to draw.
            camera: the view. Its aspect is replaced by width/height for this frame if it differs
                (the camera object itself is not changed).
            lights: directional lights; the first 4 with ``cast_shadows`` get cascaded shadows.
            shadows: a ShadowConfig, ``None`` for no shadows, or the renderer's default config.
            outputs: any of the names in ``wgpu_csm.outputs.OUTPUTS`` ('color', 'depth', 'normal',
                'visibility', 'cascade', 'hdr', 'instance_id', 'material_id', 'albedo', 'texel_density',
                'contact'; each documented there and in ``Frame``).
            debug_view: None, 'cascades' (cascade colours over the image), 'visibility' (primary light's
                visibility as grey), 'normals' or 'texel_density' (shadow texels per pixel in false colour, see
                ``shadow_fit.density_colors``). Single frames only (``accumulate=1``).
            frame_index: frame counter (integer >= 0) for the temporal part of the PCSS rotation (default: one
                more per call).
            accumulate: render this many sub-frames (1-1024) with new PCSS rotations and average colour, HDR
                and visibility in linear space on the GPU: noise-free soft shadows for offscreen renders.
            seed: with ``accumulate``, picks the sub-frames' rotations and light jitter; the same seed gives
                bit-identical images on the same machine.
            jitter_light: with ``accumulate``, also spread each light's direction over the disc of the
                config's ``light_angular_diameter`` (stratified), so even hard or PCF shadows average into
                the penumbra of a real sun.
            jitter_pixels: with ``accumulate``, move the image by a sub-pixel offset each sub-frame (Halton 2, 3
                turned by ``seed``), so colour and HDR average into supersampled edges; the data outputs stay
                at pixel centres.
            readback: False leaves the image on the GPU (``color_view``) for a window to present, and returns a
                Frame without arrays (single frames only).
            shadow_stats: also gather ``frame.shadow_stats``: per light and cascade the visible pixels it serves,
                their depth range, its texel size and the share of its map they cover (``shadow_fit.CascadeStats``;
                costs a depth prepass and a compute pass over it).
        """
        config = self.shadows if isinstance(shadows, str) and shadows == "default" else shadows
        lights, outputs, config = check_render_args(scene, camera, lights, config, outputs, debug_view, frame_index,
                                                    accumulate, seed, jitter_light, readback)
        boolean(jitter_pixels, "jitter_pixels")
        boolean(shadow_stats, "shadow_stats")
        with self._lock:
            self._check_alive()
            return self._render_locked(scene, camera, lights, config, outputs, debug_view, frame_index,
                                       int(accumulate), int(seed), jitter_light, readback, bool(jitter_pixels),
                                       bool(shadow_stats))

    def _render_locked(self, scene, camera, lights, config, outputs, debug_view, frame_index, accumulate, seed,
                       jitter_light, readback, jitter_pixels=True, shadow_stats=False) -> Frame:
        t_start = time.perf_counter()
        if frame_index is None:
            frame_index = self.frame_index
        self.frame_index = int(frame_index) + 1
        cam = camera
        aspect = self.width / self.height
        if not math.isclose(camera.aspect, aspect, rel_tol=1e-9):
            cam = camera.copy()
            cam.aspect = aspect
        sg = self._scene_gpu(scene)
        maps_before = self.shadow_pass.totals
        imaging = self.imaging(lights)  # from the unjittered lights: a following sky keeps one sun
        if accumulate == 1:
            plan = self._plan(scene, sg, cam, lights, config, outputs, debug_view, int(frame_index), None, readback,
                              imaging, shadow_stats)
            self._submit(plan, sg)
        else:
            diameter = config.light_angular_diameter if config is not None else 0.0
            offsets = disc_samples(accumulate, seed)
            pixel_offsets = subpixel_offsets(accumulate, seed)
            for i in range(accumulate):
                sub_lights = lights
                if jitter_light and diameter > 0:
                    sub_lights = [jittered_light(lt, offsets[i], diameter / 2.0) for lt in lights]
                sub_imaging = imaging
                if jitter_pixels:
                    sub_imaging = dataclasses.replace(imaging, jitter=tuple(float(v) for v in pixel_offsets[i]))
                plan = self._plan(scene, sg, cam, sub_lights, config, outputs, None, seed * accumulate + i,
                                  (i, accumulate), True, sub_imaging, shadow_stats)
                self._submit(plan, sg)
        t_submit = time.perf_counter()
        maps_drawn, maps_cleared = (n - n0 for n, n0 in zip(self.shadow_pass.totals, maps_before, strict=True))
        summed = plan.subframe is not None  # the accumulation's sums (its hdr: radiance) or the targets
        raw = {name: self.accumulate_pass.read(name) if summed and name in ACCUMULATED else self.targets.read(name)
               for name in plan.readback}
        fitted, stats = self.depth_fit_pass.read()  # the depth fit's cascades and the statistics, if recorded
        t_read = time.perf_counter()
        context = DecodeContext(len(lights), plan.shadow.slots if plan.shadow else (), plan.contact,
                                (self.width, self.height), 1.0 if summed else 1.0 / plan.exposure)
        frame = Frame.decode(raw, outputs if readback else (), context,
                             cascades=[_cascades_of(plan, i, fitted) for i in range(len(lights))],
                             shadow_stats=[(stats or {}).get(i) for i in range(len(lights))] if shadow_stats else None)
        self.last_timings = _timings((t_start, t_submit, t_read, time.perf_counter()), maps_drawn, maps_cleared,
                                     self.depth_fit_pass.ran, len(plan.draws.camera))
        frame.timings = dict(self.last_timings)
        if readback and {"instance_id", "material_id"} & set(outputs):
            frame._id_scene = scene
        return frame

    def _plan(self, scene, sg, cam, lights, config, outputs, debug_view, frame_index, subframe, readback,
              imaging=None, shadow_stats=False):
        plan = plan_view(scene, sg, cam, lights, config, outputs, size=(self.width, self.height),
                         debug_view=debug_view, frame_index=frame_index, exposure=self._exposure,
                         ambient_sky=self.ambient_sky, ambient_ground=self.ambient_ground,
                         background=self._background, subframe=subframe, readback=readback,
                         imaging=imaging if imaging is not None else self.imaging(lights),
                         shadow_stats=shadow_stats and (subframe is None or subframe[0] == subframe[1] - 1))
        sg.update(scene, plan.origin)  # instance transforms relative to this view's render origin
        return plan

    def _submit(self, plan: ViewPlan, sg: SceneGpu) -> None:
        """Upload the plan's frame data, record its passes and read-back copies, and submit them."""
        try:
            self.frame_data.upload(plan, sg, layer_depth_scales=self.shadow_pass.prepare(plan, sg))
            encoder = self.device.create_command_encoder(label="frame")
            for render_pass in self.passes:
                render_pass.record(encoder, plan, sg)
            copies = plan.readback - ACCUMULATED.keys() if plan.subframe is not None else plan.readback
            self.targets.copy_out(encoder, sorted(copies))
            self.device.queue.submit([encoder.finish()])
        except BaseException:
            # Never submitted: no pass may keep what it recorded (shadow layers, prepass, depth fit, environment).
            for render_pass in self.passes:
                render_pass.invalidate()
            raise

    # ---- debug and lifetime -------------------------------------------------------------------------------

    def shadow_map_layer(self, layer: int = 0) -> np.ndarray:
        """The last rendered shadow-map layer (slot * cascade_count + cascade) as (res, res) float32 depth
        (reverse-Z: 1 nearest the light, 0 = nothing drawn). A layer the last frame left idle (its slice held no
        drawn surface, ``frame.timings["shadow_maps_drawn"]`` counts the others) still holds an earlier map."""
        if isinstance(layer, bool) or not isinstance(layer, (int, np.integer)):
            raise TypeError(f"layer must be an integer, got {layer!r} ({type(layer).__name__})")
        with self._lock:
            self._check_alive()
            return self.shadow_pass.read_layer(int(layer))

    def release(self) -> None:
        """Free the GPU resources held by this renderer (the shared device stays); it cannot render after."""
        with self._lock:
            if self._released:
                return
            self._released = True
            self.targets.destroy()
            self.forward_pass.msaa.destroy()
            self.shadow_pass.release()
            self._scenes = weakref.WeakKeyDictionary()


def _timings(times: tuple[float, float, float, float], maps_drawn: int, maps_cleared: int, depth_fit_run: bool,
             camera_draws: int) -> dict:
    """Frame.timings from the render's clock readings (start, submitted, read back, decoded) and counts."""
    t_start, t_submit, t_read, t_done = times
    return {
        "cpu_record_s": t_submit - t_start,  # validation, culling, packing, encoding (Python + driver)
        "gpu_and_readback_s": t_read - t_submit,  # waiting for the GPU and copying the images out
        "convert_s": t_done - t_read,
        "shadow_maps_drawn": maps_drawn,  # shadow-map layers drawn (0: the kept maps were still right)
        "shadow_maps_cleared": maps_cleared,  # of those, cleared first (once per shadow_epochs.EPOCHS redraws)
        "depth_fit_run": depth_fit_run,  # the depth fit ran (False: none, or the last one was kept)
        "camera_draws": camera_draws,  # instanced draw calls of the forward pass
    }


def _cascades_of(plan: ViewPlan, light: int, fitted=None):
    """The cascades a light was shadowed with: the GPU's depth fit when it ran and was read back, else the plan's."""
    shadow = plan.shadow
    if shadow is None or light not in shadow.slots:
        return None
    slot = shadow.slots.index(light)
    return fitted[slot] if fitted is not None else shadow.cascades[slot]

