"""FrameData: the per-frame GPU buffers every pass reads (frame uniforms, shadow data, lights, Poisson disks),
the shared samplers, and the placeholder shadow map bound when a frame has no shadows.

``upload(plan, scene_gpu)`` writes one frame's records: packed on the CPU by the pure functions in
``layouts.py`` into numpy records kept here (nothing is allocated per frame), then one ``write_buffer`` each.
"""

from __future__ import annotations

import numpy as np
import wgpu

from ..layouts import FRAME_UNIFORMS, SHADOW_UNIFORMS, pack_frame_uniforms, pack_shadow_data
from ..light import GPU_DIRECTIONAL_LIGHT, pack_lights
from ..poisson import BLOCKER_SAMPLES, FILTER_SAMPLES
from .resources import create_buffer

__all__ = ["FrameData"]

BU = wgpu.BufferUsage


class FrameData:
    def __init__(self, device) -> None:
        self.device = device
        self.frame_buffer = create_buffer(device, "frame", FRAME_UNIFORMS.itemsize, BU.UNIFORM | BU.COPY_DST)
        # STORAGE, COPY_SRC: the depth fit writes the fitted cascades into it and keeps a copy (depth_fit_pass.py).
        self.shadow_buffer = create_buffer(device, "shadow", SHADOW_UNIFORMS.itemsize,
                                           BU.UNIFORM | BU.STORAGE | BU.COPY_DST | BU.COPY_SRC)
        disks = np.concatenate([BLOCKER_SAMPLES, FILTER_SAMPLES]).astype(np.float32)
        self.poisson_buffer = device.create_buffer_with_data(data=disks, usage=BU.STORAGE)
        self.material_sampler = device.create_sampler(
            address_mode_u="repeat", address_mode_v="repeat", mag_filter="linear", min_filter="linear",
            mipmap_filter="linear", max_anisotropy=1,
        )
        self.gather_sampler = device.create_sampler(mag_filter="nearest", min_filter="nearest")
        no_shadow = device.create_texture(label="no_shadow", size=(1, 1, 1), format=wgpu.TextureFormat.depth32float,
                                          usage=wgpu.TextureUsage.TEXTURE_BINDING)
        self.no_shadow_view = no_shadow.create_view(dimension="2d-array")
        self._frame = np.zeros(1, FRAME_UNIFORMS)
        self._shadow = np.zeros(1, SHADOW_UNIFORMS)
        self.light_buffer: wgpu.GPUBuffer | None = None
        self._lights = np.zeros(0, GPU_DIRECTIONAL_LIGHT)
        self._ensure_light_capacity(4)

    def _ensure_light_capacity(self, n: int) -> None:
        if n <= len(self._lights):
            return
        cap = max(4, 1 << (n - 1).bit_length())
        self.light_buffer = create_buffer(self.device, "lights", cap * GPU_DIRECTIONAL_LIGHT.itemsize,
                                          BU.STORAGE | BU.COPY_DST)
        self._lights = np.zeros(cap, GPU_DIRECTIONAL_LIGHT)

    @property
    def shadow_record(self) -> np.ndarray:
        """The ShadowData record of the last upload (read-only view; the depth fit keys its kept work on it)."""
        view = self._shadow.view()
        view.flags.writeable = False
        return view

    def upload(self, plan, scene_gpu, layer_depth_scales=()) -> None:
        """Write the plan's frame uniforms, shadow data and lights, and its draw ids into the scene's list.
        ``layer_depth_scales``: each shadow layer's depth epoch factor (ShadowPass.prepare)."""
        self._ensure_light_capacity(len(plan.lights))
        self._lights[:] = 0
        if plan.lights:
            pack_lights(plan.lights, out=self._lights)
        shadow = plan.shadow
        pack_frame_uniforms(
            self._frame, plan.camera, plan.origin, exposure=plan.exposure, ambient_sky=plan.ambient_sky,
            ambient_ground=plan.ambient_ground, size=plan.size, light_count=len(plan.lights),
            shadow_light_count=0 if shadow is None else len(shadow.slots), debug_view=plan.debug_view,
            frame_index=plan.frame_index, contact=plan.contact,
        )
        pack_shadow_data(self._shadow, shadow, plan.origin, layer_depth_scales)
        queue = self.device.queue
        queue.write_buffer(self.frame_buffer, 0, self._frame)
        queue.write_buffer(self.shadow_buffer, 0, self._shadow)
        queue.write_buffer(self.light_buffer, 0, self._lights)
        ids = plan.draws.ids
        if len(ids):  # an empty view (nothing of the scene in sight) draws nothing and uploads nothing
            queue.write_buffer(scene_gpu.draw_ids_buffer, 0, ids)
