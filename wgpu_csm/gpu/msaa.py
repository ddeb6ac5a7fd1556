"""MultisampleTargets: the forward colour pass's multisampled attachments (colour, HDR, depth), resolved into the
single-sample targets of ``RenderTargets``. Made once per (size, sample count); never per frame."""

from __future__ import annotations

import wgpu

from ..outputs import TARGETS
from .targets import DEPTH_FORMAT

__all__ = ["MultisampleTargets", "COLOUR_TARGETS"]

# The targets a multisampled (or jittered) colour pass writes and resolves; every other forward target is data,
# drawn by a single-sample pass at the pixel centres.
COLOUR_TARGETS = ("color", "hdr")


class MultisampleTargets:
    def __init__(self, device) -> None:
        self.device = device
        self.key = None
        self.textures: dict[str, wgpu.GPUTexture] = {}
        self.views: dict[str, wgpu.GPUTextureView] = {}

    def ensure(self, width: int, height: int, samples: int) -> None:
        if self.key == (width, height, samples):
            return
        self.destroy()
        for name in (*COLOUR_TARGETS, "depth"):
            fmt = DEPTH_FORMAT if name == "depth" else TARGETS[name].format
            tex = self.device.create_texture(label=f"msaa.{name}", size=(width, height, 1), format=fmt,
                                             sample_count=samples, usage=wgpu.TextureUsage.RENDER_ATTACHMENT)
            self.textures[name] = tex
            self.views[name] = tex.create_view()
        self.key = (width, height, samples)

    def view(self, name: str) -> wgpu.GPUTextureView:
        return self.views[name]

    def destroy(self) -> None:
        for tex in self.textures.values():
            tex.destroy()
        self.textures, self.views, self.key = {}, {}, None
