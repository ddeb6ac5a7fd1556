"""AccumulatePass: averages sub-frames on the GPU (compute) and tone-maps the mean (``accumulate=N``).

Each sub-frame's plan carries ``subframe = (i, n)``: the pass adds that sub-frame's HDR radiance and visibility,
weighted 1/n, into per-pixel sums (the first overwrites them) and, after the last, resolves the mean into
sRGB colour and copies the asked-for sums to its readback buffers.
"""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.bind_groups import BindGroupCache
from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from ..imaging import TONEMAPS
from ..layouts import ACCUM_PARAMS
from .common import SS

__all__ = ["AccumulatePass", "ACCUMULATED"]

BU = wgpu.BufferUsage
# The targets the accumulation averages (or resolves), and bytes per pixel of its sums.
ACCUMULATED = {"hdr": 16, "visibility": 16, "color": 4}


class AccumulatePass:
    def __init__(self, device, targets) -> None:
        self.device = device
        self.targets = targets
        self.size = (0, 0)
        self.add_pipeline = None  # built on the first accumulated render
        self.params_buffer = create_buffer(device, "accumulate.params", ACCUM_PARAMS.itemsize,
                                           BU.UNIFORM | BU.COPY_DST)
        self._params = np.zeros(1, ACCUM_PARAMS)
        self._bind_groups = BindGroupCache()

    def _build(self) -> None:
        storage = {"type": wgpu.BufferBindingType.storage}
        tex = {"sample_type": wgpu.TextureSampleType.unfilterable_float, "view_dimension": "2d"}
        self.layout = self.device.create_bind_group_layout(
            label="accumulate",
            entries=[
                {"binding": 0, "visibility": SS.COMPUTE, "buffer": {"type": wgpu.BufferBindingType.uniform}},
                {"binding": 1, "visibility": SS.COMPUTE, "texture": tex},
                {"binding": 2, "visibility": SS.COMPUTE, "texture": tex},
                {"binding": 3, "visibility": SS.COMPUTE, "buffer": storage},
                {"binding": 4, "visibility": SS.COMPUTE, "buffer": storage},
                {"binding": 5, "visibility": SS.COMPUTE, "buffer": storage},
            ],
        )
        layout = self.device.create_pipeline_layout(bind_group_layouts=[self.layout])
        module = create_shader_module(self.device, "accumulate.wgsl")
        self.add_pipeline = self.device.create_compute_pipeline(
            layout=layout, compute={"module": module, "entry_point": "accumulate"})
        self.resolve_pipeline = self.device.create_compute_pipeline(
            layout=layout, compute={"module": module, "entry_point": "resolve"})

    def _ensure(self, width: int, height: int) -> None:
        if self.size == (width, height):
            return
        n = width * height
        self.sums = {name: create_buffer(self.device, f"accumulate.{name}", n * bpp, BU.STORAGE | BU.COPY_SRC)
                     for name, bpp in ACCUMULATED.items()}
        self.readback = {name: create_buffer(self.device, f"accumulate.read.{name}", n * bpp,
                                             BU.COPY_DST | BU.MAP_READ) for name, bpp in ACCUMULATED.items()}
        self.size = (width, height)

    def invalidate(self) -> None:
        """Nothing to forget when a frame fails before submit: this pass keeps no recorded work across frames."""

    def record(self, encoder, plan, _scene_gpu) -> None:
        if plan.subframe is None:
            return
        if self.add_pipeline is None:
            self._build()
        i, n = plan.subframe
        self._ensure(*plan.size)
        p = self._params[0]
        p["size"] = self.size
        p["weight"] = 1.0 / n
        p["first"] = 1 if i == 0 else 0
        p["background"] = plan.background
        p["exposure"] = plan.exposure
        p["tonemap"] = TONEMAPS[plan.imaging.tonemap]
        p["dither"] = 1 if plan.imaging.dither else 0
        p["frame_index"] = plan.frame_index & 0xFFFFFFFF
        self.device.queue.write_buffer(self.params_buffer, 0, self._params)
        hdr_view, vis_view = self.targets.view("hdr"), self.targets.view("visibility")
        sums = self.sums
        bind_group = self._bind_groups.get((sums["hdr"], hdr_view, vis_view), lambda: self.device.create_bind_group(
            layout=self.layout,
            entries=[
                {"binding": 0, "resource": {"buffer": self.params_buffer}},
                {"binding": 1, "resource": hdr_view},
                {"binding": 2, "resource": vis_view},
                {"binding": 3, "resource": {"buffer": sums["hdr"]}},
                {"binding": 4, "resource": {"buffer": sums["visibility"]}},
                {"binding": 5, "resource": {"buffer": sums["color"]}},
            ],
        ))
        self._dispatch(encoder, self.add_pipeline, bind_group)
        if i == n - 1:
            self._dispatch(encoder, self.resolve_pipeline, bind_group)
            pixels = self.size[0] * self.size[1]
            for name in plan.readback & ACCUMULATED.keys():
                encoder.copy_buffer_to_buffer(sums[name], 0, self.readback[name], 0, pixels * ACCUMULATED[name])

    def _dispatch(self, encoder, pipeline, bind_group) -> None:
        cp = encoder.begin_compute_pass(label="accumulate")
        cp.set_pipeline(pipeline)
        cp.set_bind_group(0, bind_group)
        cp.dispatch_workgroups((self.size[0] + 7) // 8, (self.size[1] + 7) // 8)
        cp.end()

    def read(self, name: str) -> np.ndarray:
        """An accumulated target as (H, W, 4): uint8 colour, float32 HDR and visibility sums."""
        w, h = self.size
        buf = self.readback[name]
        buf.map_sync(wgpu.MapMode.READ)
        try:
            raw = np.frombuffer(buf.read_mapped(copy=False), np.uint8).copy()
        finally:
            buf.unmap()
        if name == "color":
            return raw.reshape(h, w, 4)
        return raw.view(np.float32).reshape(h, w, 4)
