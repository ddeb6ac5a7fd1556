"""DepthPrepass: the camera's reverse-Z depth (clear 0, compare greater) of opaque and masked surfaces, for the
screen-space contact shadows, the depth fit of the cascades and the shadow statistics. Draws with the shared caster
pipelines through the camera's view."""

from __future__ import annotations

import wgpu

from .casters import CAMERA_SLOT, CasterPipelines
from .common import same_key

__all__ = ["DepthPrepass"]


class DepthPrepass:
    def __init__(self, device, casters: CasterPipelines, targets) -> None:
        self.device = device
        self.casters = casters
        self.targets = targets
        self._drawn_key: tuple | None = None

    def invalidate(self) -> None:
        """Forget the drawn prepass (a frame failed between record and submit)."""
        self._drawn_key = None

    def record(self, encoder, plan, scene_gpu) -> None:
        if not plan.prepass:
            return
        depth_view = self.targets.prepass_view
        # The prepass depends on the scene and the camera alone: sub-frames of an accumulation and a still
        # camera reuse it.
        key = (scene_gpu, depth_view, plan.scene_version, plan.origin.tobytes(), plan.camera.view_projection.tobytes())
        if same_key(key, self._drawn_key):
            return
        self._drawn_key = key
        rp = encoder.begin_render_pass(
            label="depth prepass",
            color_attachments=[],
            depth_stencil_attachment={"view": depth_view, "depth_clear_value": 0.0,
                                      "depth_load_op": wgpu.LoadOp.clear, "depth_store_op": wgpu.StoreOp.store},
        )
        cull = scene_gpu.group_double_sided
        back = scene_gpu.group_back_face
        self.casters.draw(rp, scene_gpu, plan.draws.camera, CAMERA_SLOT, lambda g: "none" if cull[g] else back[g])
        rp.end()
