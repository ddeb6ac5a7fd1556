"""CoarseMax: coarse max-depth maps of the shadow layers, for PCSS's blocker-search test (``pcss_region_unblocked``
in ``wgsl/shadow.wgsl``).

Level L of shadow layer l, array layer ``l * COARSE_LEVELS + L`` of an ``r32float`` array texture (levels as layers,
not mips: on Mesa 22.3 lavapipe's ``textureLoad`` read mip 0 whatever level it was given), holds for each block of
``COARSE_BLOCK << L`` texels of the layer an upper bound of the depth stored there (reverse-Z: the caster nearest
the light). Before its share of the blocker search (5 or 9 taps: the search is shared by each 2 x 2 pixel quad), a
PCSS pixel reads the 2 x 2 blocks of the level that covers its whole search region; when even that bound lies below
the lowest point of the receiver's plane over the region, no texel can be a blocker and the pixel adds no blocker
to its quad: the answer its taps would give, without them. A GPU skips the taps for a group of pixels that all
pass. Mesa 22.3's lavapipe runs every instruction at every pixel whatever the branches
(measured: PCSS returning before its search at every pixel still cost 0.89-0.93x the full frame, and the frame
without the test was 0.88-0.96x the frame with it), so the renderer leaves the bounds off on CPU adapters
(``ShadowPass(coarse_bounds=...)``) and the forward pass then compiles the test out (``PCSS_COARSE_TEST``). When
the bounds were added (0cbe9d9) they measured faster on lavapipe, with the blocker search then a loop reading the
Poisson buffer; its taps are literals now.

The bound comes from the CPU, not from reading the map back: every caster drawn into a layer lies inside its
instance's world box, so its texels lie inside the box's light-space rectangle and none is nearer the light than
the box's nearest corner (slope bias only pushes depths away from the light; alpha-tested texels only drop out).
Each drawn caster raises the blocks its rectangle touches to that corner's depth; coarser levels are maxima of
2 x 2. A GPU reduction of the 2048^2 maps cost more (~14 ms a frame on lavapipe) than the search it saves.
Built when the shadow pass draws a PCSS frame's layers; not for the depth fit, whose matrices the GPU makes, nor
above MAX_CASTERS casters in a layer (the loop is per caster). Then, and with ``enabled = False`` (CPU adapters,
tests, A/B timing), the forward pass binds a 1 x 1 map holding depth 1, which never passes the test, and compiles the
test out.
"""

from __future__ import annotations

import numpy as np
import wgpu

__all__ = ["CoarseMax", "COARSE_BLOCK", "COARSE_LEVELS", "coarse_max_levels"]

COARSE_BLOCK = 16  # texels per side of a level-0 block (shadow.wgsl)
COARSE_LEVELS = 4  # blocks of 16 to 128 texels (shadow.wgsl): a search region up to 128 wide fits 2 x 2 blocks
MAX_CASTERS = 4096  # per layer; beyond, the test is off for the frame (the bound's loop is per caster)
TU = wgpu.TextureUsage


def coarse_max_levels(view_proj: np.ndarray, lo: np.ndarray, hi: np.ndarray, resolution: int) -> list[np.ndarray]:
    """The levels (each (n, n) float32, n = resolution / COARSE_BLOCK >> L, row 0 at shadow-map v = 0) bounding
    the depth that casters with world boxes ``lo``/``hi`` (K, 3) store in a layer of matrix ``view_proj``."""
    n = resolution // COARSE_BLOCK
    grid = np.zeros((n, n), np.float32)
    if len(lo):
        corners = np.stack(np.broadcast_arrays(
            *[np.where(np.array(bits, bool), hi, lo) for bits in np.ndindex(2, 2, 2)]), axis=1)  # (K, 8, 3)
        ndc = corners @ view_proj[:3, :3].T + view_proj[:3, 3]  # orthographic: w == 1
        u = (ndc[..., 0] * 0.5 + 0.5) * resolution
        v = (0.5 - ndc[..., 1] * 0.5) * resolution
        c0 = np.clip(np.floor(np.stack([u.min(1), v.min(1)], 1) / COARSE_BLOCK), 0, n - 1).astype(np.int64)
        c1 = np.clip(np.floor(np.stack([u.max(1), v.max(1)], 1) / COARSE_BLOCK), 0, n - 1).astype(np.int64)
        top = ndc[..., 2].max(1).astype(np.float32)
        seen = (u.max(1) >= 0) & (u.min(1) <= resolution) & (v.max(1) >= 0) & (v.min(1) <= resolution)
        c0, c1, top = c0[seen], c1[seen], top[seen]
        # Every block of every caster's rectangle at once: caster k covers w_k x h_k blocks from c0[k].
        w, h = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
        owner = np.repeat(np.arange(len(top)), w * h)
        cell = np.arange(len(owner)) - np.repeat(np.cumsum(w * h) - w * h, w * h)  # index inside the rectangle
        np.maximum.at(grid, (c0[owner, 1] + cell // w[owner], c0[owner, 0] + cell % w[owner]), top[owner])
    levels = [grid]
    while len(levels) < COARSE_LEVELS:
        g = levels[-1]
        levels.append(g.reshape(g.shape[0] // 2, 2, g.shape[1] // 2, 2).max(axis=(1, 3)))
    return levels


class CoarseMax:
    def __init__(self, device) -> None:
        self.device = device
        self.enabled = True
        self.texture = None
        self.view = None  # every layer's levels, as the forward pass reads them
        self.valid = False  # the texture holds the bounds of every layer's map as last drawn
        self._layer_ok: list[bool] = []  # per layer: its bounds were written at its last draw
        never = device.create_texture(label="coarse_max.never", size=(1, 1, 1), format="r32float",
                                      usage=TU.TEXTURE_BINDING | TU.COPY_DST)
        device.queue.write_texture({"texture": never}, np.ones(1, np.float32), {"bytes_per_row": 4}, (1, 1, 1))
        self.never_view = never.create_view(dimension="2d-array")

    def ensure(self, resolution: int, layers: int) -> None:
        """(Re)create the bounds' texture for a new shadow map."""
        self.release()
        size = resolution // COARSE_BLOCK  # >= 32: resolutions are >= 512, so every level has >= 4 x 4 blocks
        self.texture = self.device.create_texture(
            label="coarse_max", size=(size, size, layers * COARSE_LEVELS), format="r32float",
            usage=TU.TEXTURE_BINDING | TU.COPY_DST | TU.COPY_SRC)  # (COPY_SRC: tests read the bounds back)
        self.view = self.texture.create_view(dimension="2d-array")
        self.resolution = resolution
        self._layer_ok = [False] * layers

    def update(self, plan, scene_gpu, drawn_layers) -> None:
        """Upload the bounds of the layers just drawn (the others keep theirs, their maps unchanged), or mark the
        maps as having none."""
        shadow = plan.shadow
        self.valid = False
        if not (self.enabled and self.texture is not None and shadow.shadow_mode == "pcss"
                and shadow.depth_fit is None):
            self._layer_ok = [False] * len(self._layer_ok)
            return
        ids, lists = plan.draws.ids, plan.draws.layers
        for layer in drawn_layers:
            self._layer_ok[layer] = False
            inst = np.concatenate([ids[d.first:d.first + d.count] for d in lists[layer]] or [np.zeros(0, np.int64)])
            if len(inst) > MAX_CASTERS:
                continue
            levels = coarse_max_levels(shadow.layer_view_proj[layer], scene_gpu.instance_lo[inst],
                                       scene_gpu.instance_hi[inst], self.resolution)
            for k, g in enumerate(levels):
                self.device.queue.write_texture(
                    {"texture": self.texture, "origin": (0, 0, layer * COARSE_LEVELS + k)}, g,
                    {"bytes_per_row": g.shape[1] * 4, "rows_per_image": g.shape[0]}, (g.shape[1], g.shape[0], 1))
            self._layer_ok[layer] = True
        # Layers no pixel reads this frame (idle) may lack bounds.
        self.valid = all(ok for layer, ok in enumerate(self._layer_ok) if layer not in plan.idle_layers)

    def bound_view(self, plan):
        """The view the forward pass binds: the bounds of this frame's maps, else the map that never passes."""
        shadow = plan.shadow
        if self.valid and shadow is not None and shadow.shadow_mode == "pcss" and shadow.depth_fit is None:
            return self.view
        return self.never_view

    def release(self) -> None:
        if self.texture is not None:
            self.texture.destroy()
        self.texture = self.view = None
        self.valid = False
        self._layer_ok = []
