"""DepthPrepass: the camera's reverse-Z depth (clear 0, compare greater) of opaque and masked surfaces, for
screen-space passes (contact shadows). Uses the caster vertex shader with the camera's view-projection."""

from __future__ import annotations

import numpy as np
import wgpu

from ..drawlist import Draw
from ..gpu.resources import SceneGpu, create_buffer
from ..layouts import ALPHA_MODE_CODES, column_major
from .common import caster_bind_group, draw_instanced, vertex_layout

DEPTH_FORMAT = wgpu.TextureFormat.depth32float


class DepthPrepass:
    def __init__(self, device, shadow_pass) -> None:
        self.device = device
        self.shadow_pass = shadow_pass  # shares its bind group layout and shader module
        self.vp_buffer = create_buffer(device, "prepass.view_proj", 256,
                                       wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self._pipelines: dict[tuple, wgpu.GPURenderPipeline] = {}
        self._bind_group = None

    def _pipeline(self, masked: bool, cull: str):
        key = (masked, cull)
        pipe = self._pipelines.get(key)
        if pipe is None:
            sp = self.shadow_pass
            fragment = {"module": sp.module, "entry_point": "fs_masked", "targets": []} if masked else None
            pipe = self.device.create_render_pipeline(
                label=f"prepass.{'masked' if masked else 'opaque'}.{cull}",
                layout=sp.masked_layout if masked else sp.opaque_layout,
                vertex={"module": sp.module, "entry_point": "vs_main", "buffers": [vertex_layout(False)]},
                primitive={"topology": wgpu.PrimitiveTopology.triangle_list, "front_face": "ccw", "cull_mode": cull},
                depth_stencil={"format": DEPTH_FORMAT, "depth_write_enabled": True,
                               "depth_compare": wgpu.CompareFunction.greater},
                fragment=fragment,
            )
            self._pipelines[key] = pipe
        return pipe

    def record(self, encoder, depth_view, scene_gpu: SceneGpu, draws: list[Draw], view_proj: np.ndarray) -> None:
        self.device.queue.write_buffer(self.vp_buffer, 0, column_major(view_proj).reshape(16))
        if self._bind_group is None or self._bind_group[0] is not scene_gpu:
            bg = caster_bind_group(self.device, self.shadow_pass.layout0, self.vp_buffer, scene_gpu)
            self._bind_group = (scene_gpu, bg)
        rp = encoder.begin_render_pass(
            label="depth prepass",
            color_attachments=[],
            depth_stencil_attachment={"view": depth_view, "depth_clear_value": 0.0,
                                      "depth_load_op": wgpu.LoadOp.clear, "depth_store_op": wgpu.StoreOp.store},
        )
        groups = scene_gpu.groups
        current = None
        for d in draws:
            mat = int(groups.material[d.group])
            alpha = scene_gpu.material_alpha[mat]
            if alpha == ALPHA_MODE_CODES["BLEND"]:
                continue  # translucent surfaces do not occlude in screen space
            masked = alpha == ALPHA_MODE_CODES["MASK"]
            cull = "none" if scene_gpu.material_double_sided[mat] else "back"
            pipe = self._pipeline(bool(masked), cull)
            if pipe is not current:
                rp.set_pipeline(pipe)
                rp.set_bind_group(0, self._bind_group[1], [0])
                current = pipe
            if masked:
                rp.set_bind_group(1, scene_gpu.material_bind_groups[mat])
            draw_instanced(rp, scene_gpu, d)
        rp.end()
