"""RenderTargets: the screen-size images of a frame and their readback buffers, made from ``outputs.TARGETS``.

One texture and one mappable readback buffer per target, plus the forward pass's depth buffer and the depth
prepass's depth (sampled by contact shadows). All are made once per image size; ``resize`` rebuilds them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import wgpu

from ..outputs import TARGETS
from .resources import create_buffer

__all__ = ["RenderTargets", "GpuTarget", "DEPTH_FORMAT"]

DEPTH_FORMAT = wgpu.TextureFormat.depth32float
TU = wgpu.TextureUsage
BU = wgpu.BufferUsage


@dataclass
class GpuTarget:
    texture: wgpu.GPUTexture
    view: wgpu.GPUTextureView
    readback: wgpu.GPUBuffer
    row_bytes: int  # 256-byte aligned, as buffer copies need


class RenderTargets:
    def __init__(self, device, width: int, height: int) -> None:
        self.device = device
        self.width = self.height = 0
        self.targets: dict[str, GpuTarget] = {}
        self.resize(width, height)

    def resize(self, width: int, height: int) -> None:
        if (width, height) == (self.width, self.height):
            return
        self.destroy()
        self.width, self.height = width, height
        dev = self.device
        for name, spec in TARGETS.items():
            if spec.written_by == "forward":
                usage = TU.RENDER_ATTACHMENT | TU.COPY_SRC | TU.TEXTURE_BINDING
            else:  # written by a compute pass
                usage = TU.STORAGE_BINDING | TU.TEXTURE_BINDING | TU.COPY_SRC
            tex = dev.create_texture(label=f"target.{name}", size=(width, height, 1), format=spec.format, usage=usage)
            row = (width * spec.bytes_per_pixel + 255) // 256 * 256
            buf = create_buffer(dev, f"readback.{name}", row * height, BU.COPY_DST | BU.MAP_READ)
            self.targets[name] = GpuTarget(tex, tex.create_view(), buf, row)
        self.depth = dev.create_texture(label="depth", size=(width, height, 1), format=DEPTH_FORMAT,
                                        usage=TU.RENDER_ATTACHMENT)
        self.depth_view = self.depth.create_view()
        # COPY_SRC: tests read the prepass back to check the depth fit's reduction (tests/test_depth_fit.py).
        self.prepass_depth = dev.create_texture(label="prepass_depth", size=(width, height, 1), format=DEPTH_FORMAT,
                                                usage=TU.RENDER_ATTACHMENT | TU.TEXTURE_BINDING | TU.COPY_SRC)
        self.prepass_view = self.prepass_depth.create_view()

    def view(self, name: str) -> wgpu.GPUTextureView:
        return self.targets[name].view

    def copy_out(self, encoder, names) -> None:
        """Record copies of these targets into their readback buffers."""
        for name in names:
            t = self.targets[name]
            encoder.copy_texture_to_buffer(
                {"texture": t.texture},
                {"buffer": t.readback, "offset": 0, "bytes_per_row": t.row_bytes, "rows_per_image": self.height},
                (self.width, self.height, 1),
            )

    def read(self, name: str) -> np.ndarray:
        """A copied-out target as (H, W, channels) of its numpy dtype (waits for the GPU)."""
        t, spec = self.targets[name], TARGETS[name]
        t.readback.map_sync(wgpu.MapMode.READ)
        try:
            data = np.frombuffer(t.readback.read_mapped(copy=False), np.uint8).reshape(self.height, t.row_bytes)
            px = data[:, : self.width * spec.bytes_per_pixel].copy()
        finally:
            t.readback.unmap()
        return px.view(spec.dtype).reshape(self.height, self.width, spec.channels)

    def destroy(self) -> None:
        for t in self.targets.values():
            t.texture.destroy()
            t.readback.destroy()
        self.targets = {}
        for attr in ("depth", "prepass_depth"):
            tex = getattr(self, attr, None)
            if tex is not None:
                tex.destroy()
                setattr(self, attr, None)
