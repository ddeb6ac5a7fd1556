"""CasterPipelines: the depth-only pipelines of ``shadow_depth.wgsl``, shared by the shadow pass (one view per
shadow-map layer, with slope bias) and the depth prepass (the camera's view, no bias).

A caster draw picks its view-projection through a ``CasterView`` record at a dynamic offset: a layer of the
shadow data's matrices, or the camera's (``CAMERA_VIEW``). So each matrix is uploaded once, in the frame's
uniforms or the shadow data, and never copied into a per-pass buffer.
"""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.bind_groups import BindGroupCache
from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from ..gpu.targets import DEPTH_FORMAT
from ..layouts import ALPHA_MODE_CODES, CAMERA_VIEW, CASTER_VIEW, CASTER_VIEW_STRIDE, MAX_LAYERS
from .common import SS, draw_instanced, storage_entry, uniform_entry, vertex_layout

__all__ = ["CasterPipelines", "CAMERA_SLOT"]

CAMERA_SLOT = MAX_LAYERS  # the CasterView record after the shadow layers' holds CAMERA_VIEW
MASK = ALPHA_MODE_CODES["MASK"]
BLEND = ALPHA_MODE_CODES["BLEND"]


class CasterPipelines:
    def __init__(self, device, material_layout, frame_data) -> None:
        self.device = device
        self.frame_data = frame_data
        self.layout0 = device.create_bind_group_layout(
            label="casters.group0",
            entries=[
                uniform_entry(0, SS.VERTEX, dynamic=True),
                storage_entry(1, SS.VERTEX),
                storage_entry(2, SS.VERTEX),
                uniform_entry(4, SS.VERTEX),
                uniform_entry(5, SS.VERTEX),
            ],
        )
        # Opaque casters have no fragment stage and need no material group.
        self.opaque_layout = device.create_pipeline_layout(bind_group_layouts=[self.layout0])
        self.masked_layout = device.create_pipeline_layout(bind_group_layouts=[self.layout0, material_layout])
        self.module = create_shader_module(device, "shadow_depth.wgsl")
        # Written once: record i selects layer i; the last one the camera.
        views = np.zeros((MAX_LAYERS + 1, CASTER_VIEW_STRIDE // 4), np.uint32)
        views[:MAX_LAYERS, 0] = np.arange(MAX_LAYERS)
        views[CAMERA_SLOT, 0] = CAMERA_VIEW
        self.view_buffer = create_buffer(device, "caster_views", views.nbytes,
                                         wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        device.queue.write_buffer(self.view_buffer, 0, views)
        self._pipelines: dict[tuple, wgpu.GPURenderPipeline] = {}
        self._bind_groups = BindGroupCache()

    def pipeline(self, masked: bool, cull: str, slope_bias: float = 0.0,
                 clamp_exp: int | None = None) -> wgpu.GPURenderPipeline:
        """Opaque or alpha-masked caster pipeline; a slope bias with its clamp 2**clamp_exp (shadow maps) or
        none (the depth prepass)."""
        key = (masked, cull, float(slope_bias), clamp_exp)
        pipe = self._pipelines.get(key)
        if pipe is None:
            depth = {"format": DEPTH_FORMAT, "depth_write_enabled": True,
                     "depth_compare": wgpu.CompareFunction.greater}
            if clamp_exp is not None:
                # Negative: reverse-Z pushes caster depth toward 0, away from the light.
                depth.update(depth_bias=0, depth_bias_slope_scale=-float(slope_bias),
                             depth_bias_clamp=-(2.0**clamp_exp))
            fragment = {"module": self.module, "entry_point": "fs_masked", "targets": []} if masked else None
            pipe = self.device.create_render_pipeline(
                label=f"casters.{'masked' if masked else 'opaque'}.{cull}",
                layout=self.masked_layout if masked else self.opaque_layout,
                vertex={"module": self.module, "entry_point": "vs_main", "buffers": [vertex_layout(False)]},
                primitive={"topology": wgpu.PrimitiveTopology.triangle_list, "front_face": "ccw", "cull_mode": cull},
                depth_stencil=depth,
                fragment=fragment,
            )
            self._pipelines[key] = pipe
        return pipe

    def bind_group(self, scene_gpu):
        fd = self.frame_data
        key = (scene_gpu, scene_gpu.instance_buffer, scene_gpu.draw_ids_buffer, fd.frame_buffer, fd.shadow_buffer)
        return self._bind_groups.get(key, lambda: self.device.create_bind_group(
            layout=self.layout0,
            entries=[
                {"binding": 0, "resource": {"buffer": self.view_buffer, "offset": 0, "size": CASTER_VIEW.itemsize}},
                {"binding": 1, "resource": {"buffer": scene_gpu.instance_buffer}},
                {"binding": 2, "resource": {"buffer": scene_gpu.draw_ids_buffer}},
                {"binding": 4, "resource": {"buffer": fd.frame_buffer}},
                {"binding": 5, "resource": {"buffer": fd.shadow_buffer}},
            ],
        ))

    def draw(self, rp, scene_gpu, draws, view_slot: int, cull_of, bias: tuple[float, int | None] = (0.0, None)):
        """Draw ``draws`` (translucent ones skipped) into the open pass ``rp`` through caster view ``view_slot``;
        ``cull_of(group)`` gives each draw group's cull mode."""
        bg0 = self.bind_group(scene_gpu)
        current = None
        for d in draws:
            alpha = scene_gpu.group_alpha[d.group]
            if alpha == BLEND:
                continue  # translucent surfaces cast no shadow and do not occlude in screen space
            masked = bool(alpha == MASK)
            pipe = self.pipeline(masked, cull_of(d.group), *bias)
            if pipe is not current:
                rp.set_pipeline(pipe)
                rp.set_bind_group(0, bg0, [view_slot * CASTER_VIEW_STRIDE])
                current = pipe
            if masked:
                rp.set_bind_group(1, scene_gpu.material_bind_groups[int(scene_gpu.groups.material[d.group])])
            draw_instanced(rp, scene_gpu, d)
