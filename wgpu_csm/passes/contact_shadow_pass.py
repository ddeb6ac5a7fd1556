"""ContactShadowPass: screen-space ray march toward the primary shadow-casting light (compute, 8x8 groups)
from the depth prepass into the r32float ``contact`` target, 1 = lit (spec "Integration with Forward
Rendering")."""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.bind_groups import BindGroupCache
from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from ..layouts import CONTACT_PARAMS
from .common import SS

__all__ = ["ContactShadowPass"]


class ContactShadowPass:
    def __init__(self, device, frame_data, targets) -> None:
        self.device = device
        self.frame_data = frame_data
        self.targets = targets
        self.pipeline = None  # built on the first frame with contact shadows
        self.params_buffer = create_buffer(device, "contact.params", CONTACT_PARAMS.itemsize,
                                           wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self._params = np.zeros(1, CONTACT_PARAMS)
        self._bind_groups = BindGroupCache()

    def _build(self) -> None:
        self.layout = self.device.create_bind_group_layout(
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
        self.pipeline = self.device.create_compute_pipeline(
            layout=self.device.create_pipeline_layout(bind_group_layouts=[self.layout]),
            compute={"module": create_shader_module(self.device, "contact_shadows.wgsl"), "entry_point": "main"},
        )

    def invalidate(self) -> None:
        """Nothing to forget when a frame fails before submit: this pass keeps no recorded work across frames."""

    def record(self, encoder, plan, _scene_gpu) -> None:
        if not plan.contact:
            return
        if self.pipeline is None:
            self._build()
        config = plan.shadow.config
        p = self._params[0]
        p["light_dir"][:3] = plan.shadow.directions[0]
        p["steps"] = config.contact_steps
        p["max_distance"] = config.contact_distance
        p["thickness"] = config.contact_thickness
        p["frame_index"] = plan.frame_index & 0xFFFFFFFF
        self.device.queue.write_buffer(self.params_buffer, 0, self._params)
        depth_view, mask_view = self.targets.prepass_view, self.targets.view("contact")
        bind_group = self._bind_groups.get((depth_view, mask_view), lambda: self.device.create_bind_group(
            layout=self.layout,
            entries=[
                {"binding": 0, "resource": {"buffer": self.frame_data.frame_buffer}},
                {"binding": 1, "resource": {"buffer": self.params_buffer}},
                {"binding": 2, "resource": depth_view},
                {"binding": 3, "resource": mask_view},
            ],
        ))
        w, h = plan.size
        cp = encoder.begin_compute_pass(label="contact shadows")
        cp.set_pipeline(self.pipeline)
        cp.set_bind_group(0, bind_group)
        cp.dispatch_workgroups((w + 7) // 8, (h + 7) // 8)
        cp.end()
