"""AccumulatePass: averages sub-frames on the GPU (compute) and tone-maps the mean (``accumulate=N``)."""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from .common import SS

BU = wgpu.BufferUsage
ACCUM_PARAMS = np.dtype(
    {"names": ["size", "weight", "first", "background", "exposure"],
     "formats": [("<u4", 2), "<f4", "<u4", ("<f4", 4), "<f4"], "offsets": [0, 8, 12, 16, 32], "itemsize": 48}
)


class AccumulatePass:
    def __init__(self, device) -> None:
        self.device = device
        storage = {"type": wgpu.BufferBindingType.storage}
        tex = {"sample_type": wgpu.TextureSampleType.unfilterable_float, "view_dimension": "2d"}
        self.layout = device.create_bind_group_layout(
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
        layout = device.create_pipeline_layout(bind_group_layouts=[self.layout])
        module = create_shader_module(device, "accumulate.wgsl")
        self.add_pipeline = device.create_compute_pipeline(
            layout=layout, compute={"module": module, "entry_point": "accumulate"})
        self.resolve_pipeline = device.create_compute_pipeline(
            layout=layout, compute={"module": module, "entry_point": "resolve"})
        self.params_buffer = create_buffer(device, "accumulate.params", ACCUM_PARAMS.itemsize,
                                           BU.UNIFORM | BU.COPY_DST)
        self._params = np.zeros(1, ACCUM_PARAMS)
        self.size = (0, 0)
        self._bind_group = None
        self._bound = None

    def ensure(self, width: int, height: int, hdr_view, vis_view) -> None:
        """Sum buffers for this image size, and a bind group for these target views."""
        if self.size != (width, height):
            n = width * height
            self.hdr_sum = create_buffer(self.device, "accumulate.hdr", n * 16, BU.STORAGE | BU.COPY_SRC)
            self.vis_sum = create_buffer(self.device, "accumulate.vis", n * 16, BU.STORAGE | BU.COPY_SRC)
            self.color = create_buffer(self.device, "accumulate.color", n * 4, BU.STORAGE | BU.COPY_SRC)
            self.readback = {
                name: create_buffer(self.device, f"accumulate.read.{name}", n * bpp, BU.COPY_DST | BU.MAP_READ)
                for name, bpp in (("hdr", 16), ("visibility", 16), ("color", 4))
            }
            self.size = (width, height)
            self._bound = None
        key = (self.hdr_sum, hdr_view, vis_view)
        if self._bound is None or any(a is not b for a, b in zip(self._bound, key, strict=True)):
            self._bind_group = self.device.create_bind_group(
                layout=self.layout,
                entries=[
                    {"binding": 0, "resource": {"buffer": self.params_buffer}},
                    {"binding": 1, "resource": hdr_view},
                    {"binding": 2, "resource": vis_view},
                    {"binding": 3, "resource": {"buffer": self.hdr_sum}},
                    {"binding": 4, "resource": {"buffer": self.vis_sum}},
                    {"binding": 5, "resource": {"buffer": self.color}},
                ],
            )
            self._bound = key

    def write_params(self, weight: float, first: bool, background, exposure: float) -> None:
        p = self._params[0]
        p["size"] = self.size
        p["weight"] = weight
        p["first"] = 1 if first else 0
        p["background"] = background
        p["exposure"] = exposure
        self.device.queue.write_buffer(self.params_buffer, 0, self._params)

    def _dispatch(self, encoder, pipeline) -> None:
        cp = encoder.begin_compute_pass(label="accumulate")
        cp.set_pipeline(pipeline)
        cp.set_bind_group(0, self._bind_group)
        cp.dispatch_workgroups((self.size[0] + 7) // 8, (self.size[1] + 7) // 8)
        cp.end()

    def record_add(self, encoder) -> None:
        self._dispatch(encoder, self.add_pipeline)

    def record_resolve(self, encoder, outputs: set[str]) -> None:
        self._dispatch(encoder, self.resolve_pipeline)
        n = self.size[0] * self.size[1]
        sources = {"hdr": (self.hdr_sum, 16), "visibility": (self.vis_sum, 16), "color": (self.color, 4)}
        for name in outputs:
            src, bpp = sources[name]
            encoder.copy_buffer_to_buffer(src, 0, self.readback[name], 0, n * bpp)

    def read(self, name: str) -> np.ndarray:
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
