"""ContactShadowPass: screen-space ray march toward the primary shadow-casting light (compute, 8x8 groups)
into an r32float mask, 1 = lit (digest 7)."""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from .common import SS

CONTACT_PARAMS = np.dtype(
    {"names": ["light_dir", "steps", "max_distance", "thickness", "frame_index"],
     "formats": [("<f4", 4), "<u4", "<f4", "<f4", "<u4"], "offsets": [0, 16, 20, 24, 28], "itemsize": 32}
)


class ContactShadowPass:
    def __init__(self, device, frame_buffer) -> None:
        self.device = device
        self.frame_buffer = frame_buffer
        self.layout = device.create_bind_group_layout(
            label="contact_shadows",
            entries=[
                {"binding": 0, "visibility": SS.COMPUTE, "buffer": {"type": wgpu.BufferBindingType.uniform}},
                {"binding": 1, "visibility": SS.COMPUTE, "buffer": {"type": wgpu.BufferBindingType.uniform}},
                {"binding": 2, "visibility": SS.COMPUTE,
                 "texture": {"sample_type": wgpu.TextureSampleType.depth, "view_dimension": "2d"}},
                {"binding": 3, "visibility": SS.COMPUTE,
                 "storage_texture": {"access": wgpu.StorageTextureAccess.write_only,
                                     "format": wgpu.TextureFormat.r32float, "view_dimension": "2d"}},
            ],
        )
        self.pipeline = device.create_compute_pipeline(
            layout=device.create_pipeline_layout(bind_group_layouts=[self.layout]),
            compute={"module": create_shader_module(device, "contact_shadows.wgsl"), "entry_point": "main"},
        )
        self.params_buffer = create_buffer(device, "contact.params", CONTACT_PARAMS.itemsize,
                                           wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self._params = np.zeros(1, CONTACT_PARAMS)
        self._bound = None
        self._bind_group = None

    def record(self, encoder, depth_view, mask_view, size: tuple[int, int], light_dir, config,
               frame_index: int) -> None:
        p = self._params[0]
        p["light_dir"][:3] = light_dir
        p["steps"] = config.contact_steps
        p["max_distance"] = config.contact_distance
        p["thickness"] = config.contact_thickness
        p["frame_index"] = frame_index & 0xFFFFFFFF
        self.device.queue.write_buffer(self.params_buffer, 0, self._params)
        if self._bound is None or self._bound[0] is not depth_view or self._bound[1] is not mask_view:
            self._bind_group = self.device.create_bind_group(
                layout=self.layout,
                entries=[
                    {"binding": 0, "resource": {"buffer": self.frame_buffer}},
                    {"binding": 1, "resource": {"buffer": self.params_buffer}},
                    {"binding": 2, "resource": depth_view},
                    {"binding": 3, "resource": mask_view},
                ],
            )
            self._bound = (depth_view, mask_view)
        cp = encoder.begin_compute_pass(label="contact shadows")
        cp.set_pipeline(self.pipeline)
        cp.set_bind_group(0, self._bind_group)
        cp.dispatch_workgroups((size[0] + 7) // 8, (size[1] + 7) // 8)
        cp.end()
