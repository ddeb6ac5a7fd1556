"""DepthFitPass: fits the cascades to the depth prepass on the GPU (``ShadowConfig(fit="depth")``) and gathers the
shadow statistics (``render(shadow_stats=True)``), compute passes of ``wgsl/depth_fit.wgsl``.

It records after the depth prepass and before the shadow pass: the fit overwrites the cascade fields of the
``ShadowData`` that ``FrameData.upload`` wrote this frame (its tight fit), so the shadow and forward passes draw
with the fitted matrices and nothing waits for a readback. When the frame is read back, a copy of the small
result (the fitted boxes and splits; the statistics' counters and coverage bits when asked for) comes back with it
and ``read`` decodes it (docs/design.md, "Depth fit").

The fit keeps its work like the other passes: while the uploaded ShadowData, the fit's inputs and the scene are
unchanged (a still view, the sub-frames of an accumulation), it copies the ShadowData it fitted last over the
upload instead of fitting again.
"""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.bind_groups import BindGroupCache
from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from ..layouts import SHADOW_UNIFORMS
from ..shadow_fit import FIT_PARAMS, FIT_RESULT, RESULT_HEADER_BYTES, TILE, decode_fit, pack_fit_params, shadow_stats
from .common import SS, same_key

__all__ = ["DepthFitPass"]

BU = wgpu.BufferUsage
BLOCK = 4  # tiles per side of one reduce_bounds invocation (depth_fit.wgsl, BLOCK)
ENTRY_POINTS = ("reduce_depth", "plan_splits", "reduce_bounds", "build", "stats")


class DepthFitPass:
    def __init__(self, device, frame_data, targets) -> None:
        self.device = device
        self.frame_data = frame_data
        self.targets = targets
        self.pipelines: dict[str, wgpu.GPUComputePipeline] | None = None  # built on first use
        self.params_buffer = create_buffer(device, "depth_fit.params", FIT_PARAMS.itemsize, BU.UNIFORM | BU.COPY_DST)
        self.result_buffer = create_buffer(device, "depth_fit.result", FIT_RESULT.itemsize,
                                           BU.STORAGE | BU.COPY_SRC | BU.COPY_DST)
        self.readback_buffer = create_buffer(device, "depth_fit.read", FIT_RESULT.itemsize, BU.COPY_DST | BU.MAP_READ)
        self.tiles_buffer = None  # per tile of the image: nearest and farthest depth (made for the image size)
        self._params = np.zeros(1, FIT_PARAMS)
        # The last fitted ShadowData, and what it was fitted from.
        self.fitted_buffer = create_buffer(device, "depth_fit.fitted", SHADOW_UNIFORMS.itemsize,
                                           BU.COPY_SRC | BU.COPY_DST)
        self._fitted_key: tuple | None = None
        self._bind_groups = BindGroupCache()
        self._pending = None  # what the last record() copied out: (plan, bytes)
        self.ran = False  # the last record() ran the compute passes (False: nothing to do, or the kept fit)

    def _build(self) -> None:
        storage = {"type": wgpu.BufferBindingType.storage}
        self.layout = self.device.create_bind_group_layout(
            label="depth_fit",
            entries=[
                {"binding": 0, "visibility": SS.COMPUTE, "buffer": {"type": wgpu.BufferBindingType.uniform}},
                {"binding": 1, "visibility": SS.COMPUTE, "buffer": {"type": wgpu.BufferBindingType.uniform}},
                {"binding": 2, "visibility": SS.COMPUTE,
                 "texture": {"sample_type": wgpu.TextureSampleType.depth, "view_dimension": "2d"}},
                {"binding": 3, "visibility": SS.COMPUTE, "buffer": storage},
                {"binding": 4, "visibility": SS.COMPUTE, "buffer": storage},
                {"binding": 5, "visibility": SS.COMPUTE, "buffer": storage},
                {"binding": 6, "visibility": SS.COMPUTE, "sampler": {"type": wgpu.SamplerBindingType.non_filtering}},
            ],
        )
        layout = self.device.create_pipeline_layout(bind_group_layouts=[self.layout])
        module = create_shader_module(self.device, "depth_fit.wgsl")
        self.pipelines = {name: self.device.create_compute_pipeline(
            label=f"depth_fit.{name}", layout=layout, compute={"module": module, "entry_point": name})
            for name in ENTRY_POINTS}

    def invalidate(self) -> None:
        """Forget the last fit and its pending read-back (a frame failed between record and submit)."""
        self._fitted_key = None
        self._pending = None

    def record(self, encoder, plan, scene_gpu) -> None:
        self._pending = None
        self.ran = False
        shadow = plan.shadow
        if shadow is None or (shadow.depth_fit is None and not plan.shadow_stats):
            return
        if self.pipelines is None:
            self._build()
        fit = shadow.depth_fit
        pack_fit_params(self._params, fit, plan.camera, plan.origin, plan.size, cascade_count=shadow.cascade_count,
                        slot_count=len(shadow.slots), translucent=plan.translucent_box,
                        casters=None if fit is None else _slot_casters(plan, scene_gpu))
        fd = self.frame_data
        key = (scene_gpu, self.targets.prepass_depth, plan.scene_version, plan.origin.tobytes(), plan.size,
               fd.shadow_record.tobytes(), self._params.tobytes())
        if fit is not None and not plan.shadow_stats and same_key(key, self._fitted_key, by_identity=2):
            # Nothing the fit reads changed: its last ShadowData (and result) are still right.
            encoder.copy_buffer_to_buffer(self.fitted_buffer, 0, fd.shadow_buffer, 0, SHADOW_UNIFORMS.itemsize)
            self._copy_result(encoder, plan)
            return
        self._fitted_key = None
        self.ran = True
        self.device.queue.write_buffer(self.params_buffer, 0, self._params)
        encoder.clear_buffer(self.result_buffer)
        depth_view = self.targets.prepass_view
        w, h = plan.size
        tiles_x, tiles_y = -(-w // TILE), -(-h // TILE)
        if self.tiles_buffer is None or self.tiles_buffer.size < tiles_x * tiles_y * 8:
            self.tiles_buffer = create_buffer(self.device, "depth_fit.tiles", tiles_x * tiles_y * 8,
                                             BU.STORAGE | BU.COPY_SRC)
        tiles = self.tiles_buffer
        bind_group = self._bind_groups.get((depth_view, fd.frame_buffer, fd.shadow_buffer, tiles), lambda: (
            self.device.create_bind_group(layout=self.layout, entries=[
                {"binding": 0, "resource": {"buffer": fd.frame_buffer}},
                {"binding": 1, "resource": {"buffer": self.params_buffer}},
                {"binding": 2, "resource": depth_view},
                {"binding": 3, "resource": {"buffer": self.result_buffer}},
                {"binding": 4, "resource": {"buffer": fd.shadow_buffer}},
                {"binding": 5, "resource": {"buffer": tiles}},
                {"binding": 6, "resource": fd.gather_sampler},
            ])))
        slots = len(shadow.slots)
        tile_groups = (-(-tiles_x // 8), -(-tiles_y // 8))  # 8 x 8 invocations, one per tile
        block_groups = (-(-tiles_x // (8 * BLOCK)), -(-tiles_y // (8 * BLOCK)))  # one per BLOCK x BLOCK tiles
        cp = encoder.begin_compute_pass(label="depth fit")
        cp.set_bind_group(0, bind_group)
        steps = []
        if fit is not None:
            steps += [("reduce_depth", (*tile_groups, 1)), ("plan_splits", (1, 1, 1)),
                      ("reduce_bounds", (*block_groups, slots)), ("build", (1, 1, 1))]
        if plan.shadow_stats:
            steps.append(("stats", (*tile_groups, slots)))
        for name, groups in steps:
            cp.set_pipeline(self.pipelines[name])
            cp.dispatch_workgroups(*groups)
        cp.end()
        if fit is not None:
            encoder.copy_buffer_to_buffer(fd.shadow_buffer, 0, self.fitted_buffer, 0, SHADOW_UNIFORMS.itemsize)
            self._fitted_key = key
        self._copy_result(encoder, plan)

    def _copy_result(self, encoder, plan) -> None:
        if plan.readback:
            size = FIT_RESULT.itemsize if plan.shadow_stats else RESULT_HEADER_BYTES
            encoder.copy_buffer_to_buffer(self.result_buffer, 0, self.readback_buffer, 0, size)
            self._pending = (plan, size)

    def read_result(self) -> np.ndarray | None:
        """The last recorded frame's FIT_RESULT record (waits for the GPU), or None if it copied nothing."""
        if self._pending is None:
            return None
        _plan, size = self._pending
        buf = self.readback_buffer
        buf.map_sync(wgpu.MapMode.READ, 0, size)
        try:
            raw = np.frombuffer(buf.read_mapped(0, size, copy=False), np.uint8).copy()
        finally:
            buf.unmap()
        record = np.zeros(1, FIT_RESULT)
        record.view(np.uint8)[:size] = raw
        return record[0]

    def read(self):
        """(fitted ShadowCascades per slot or None, shadow statistics per light or None) of the last frame."""
        result = self.read_result()
        if result is None:
            return None, None
        plan, _size = self._pending
        shadow = plan.shadow
        fitted = decode_fit(result, shadow.depth_fit, plan.origin) if shadow.depth_fit is not None else None
        stats = None
        if plan.shadow_stats:
            cascades = fitted if fitted is not None else shadow.cascades
            stats = shadow_stats(result, cascades, shadow.slots, shadow.cascade_count)
        return fitted, stats


def _slot_casters(plan, scene_gpu) -> list:
    """Per shadow slot, the world boxes (lo, hi) of the instances the shadow pass draws into its maps (with the
    depth fit every layer of a slot draws the same casters; its first layer's list)."""
    n = plan.shadow.cascade_count
    out = []
    for s in range(len(plan.shadow.slots)):
        draws = plan.draws.layers[s * n] if len(plan.draws.layers) > s * n else []
        ids = [plan.draws.ids[d.first:d.first + d.count] for d in draws]
        sel = np.concatenate(ids).astype(np.int64) if ids else np.zeros(0, np.int64)
        out.append((scene_gpu.instance_lo[sel], scene_gpu.instance_hi[sel]))
    return out
