"""The registry of render outputs: every image a frame can hand back, declared once (no wgpu here).

Two tables:

- ``TARGETS``: the GPU images the passes write (texture format, bytes per pixel, clear value, the WGSL type of
  the forward pass's fragment output, which pass writes it, and how a read-back row decodes to numpy).
- ``OUTPUTS``: what a user asks for by name. Each names the target it comes from, how to decode it into the
  array ``Frame`` holds, and the file formats a batch job can write it in.

``Renderer.render`` validates ``outputs=`` against this table and reads back only the targets the asked-for
outputs need; ``Frame`` gets one field per output; the forward pass generates its fragment entry point and
colour attachments from the targets it writes; the batch writers and the CLI help read the file formats.
Adding an output is one ``Output`` entry (plus a ``Target`` if it needs a new image) and its shader write.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Target", "Output", "FileFormat", "TARGETS", "OUTPUTS", "FORWARD_TARGETS", "targets_for", "id_table"]


@dataclass(frozen=True)
class Target:
    """A screen-size image written by one pass and readable back."""

    name: str
    format: str  # wgpu texture format
    bytes_per_pixel: int
    dtype: type  # numpy dtype of one channel as read back
    channels: int
    written_by: str  # "forward" (a colour attachment) or "contact" (a compute pass's storage texture)
    wgsl_type: str | None = None  # forward targets: the fragment output type (a field of WGSL `Shaded`)
    clear: tuple | None = None  # forward targets: clear value; None = the renderer's background colour


@dataclass(frozen=True)
class FileFormat:
    """How a batch job writes one output: ``encode(array, options)`` gives what to save, one item per file: an
    array for .png and .npy, a {channel name: (H, W) array} dict for .exr. Several items become files numbered
    0..n-1."""

    name: str
    extension: str
    encode: Callable[[np.ndarray, dict], list]
    per_light: bool = False  # one file per light, numbered even when there is one light


@dataclass(frozen=True)
class Output:
    name: str
    target: str
    decode: Callable[[np.ndarray, DecodeContext], np.ndarray]
    doc: str
    file_formats: tuple[FileFormat, ...]  # the first is the default

    def file_format(self, name: str | None) -> FileFormat:
        if name is None:
            return self.file_formats[0]
        for f in self.file_formats:
            if f.name == name:
                return f
        raise KeyError(name)


@dataclass(frozen=True)
class DecodeContext:
    """What decoding needs to know about the frame: which light each shadow slot holds."""

    light_count: int
    shadow_slots: tuple[int, ...]  # light index of each shadow slot
    contact_drawn: bool = False
    size: tuple[int, int] = (0, 0)  # (width, height)
    # The HDR target holds radiance times the exposure (forward.wgsl; half float, so that its range follows the
    # image's): the factor back to radiance, 1 / exposure, or 1 where it comes from the accumulation's sums.
    hdr_scale: float = 1.0


def _visibility(raw: np.ndarray, ctx: DecodeContext) -> np.ndarray:
    # One lane per shadow slot; lights without a slot (no shadows) are lit everywhere. Only the lanes in use are
    # converted from float16.
    vis = np.ones((ctx.light_count, *raw.shape[:2]), np.float32)
    for slot, light in enumerate(ctx.shadow_slots):
        vis[light] = raw[..., slot]
    return vis


def _depth(raw: np.ndarray, _ctx) -> np.ndarray:
    d = raw[..., 0].copy()
    d[d <= 0] = np.inf  # cleared to 0 where nothing was drawn
    return d


def _contact(raw: np.ndarray, ctx: DecodeContext) -> np.ndarray:
    if not ctx.contact_drawn:
        return np.ones(raw.shape[:2], np.float32)
    return raw[..., 0].copy()


def _unit_png(value: np.ndarray, _options) -> list[np.ndarray]:
    return [np.round(np.clip(value, 0, 1) * 255).astype(np.uint8)]


def _depth_png16(value: np.ndarray, options: dict) -> list[np.ndarray]:
    # Linear depth in units of depth_png_scale metres; 0 = nothing drawn, 65535 = beyond range. A drawn pixel
    # nearer than half a unit is written as 1, not as 0 (which would read as nothing drawn).
    drawn = np.isfinite(value)
    q = np.clip(np.round(np.where(drawn, value, 0.0) / options["depth_png_scale"]), 1, 65535)
    return [np.where(drawn, q, 0).astype(np.uint16)]


def _id_png16(value: np.ndarray, _options) -> list[np.ndarray]:
    if value.size and int(value.max()) > 65535:
        raise ValueError(f"ids up to {int(value.max())} do not fit a 16-bit PNG; write them as npy")
    return [value.astype(np.uint16)]


def _id_preview(value: np.ndarray, _options) -> list[np.ndarray]:
    # A colour per id (golden-ratio hues, fixed by the id alone), black background: for looking, not reading back.
    h = (value.astype(np.float64) * 0.6180339887498949) % 1.0
    rgb = np.stack([np.abs(h * 6 - 3) - 1, 2 - np.abs(h * 6 - 2), 2 - np.abs(h * 6 - 4)], axis=-1)
    img = np.round(np.clip(rgb, 0, 1) * (0.35 + 0.65 * (value[..., None] > 0)) * 255).astype(np.uint8)
    img[value == 0] = 0
    return [img]


def _exr(channels):
    """An EXR file format whose channels come from ``channels(value)``."""
    return FileFormat("exr", "exr", lambda value, _options: [channels(value)])


def _exr_rgb(prefix: str, dtype):
    names = [f"{prefix}{c}" for c in "RGB"] if prefix else ["R", "G", "B"]
    return _exr(lambda v: {n: v[..., i].astype(dtype) for i, n in enumerate(names)})


def _density_png(value: np.ndarray) -> np.ndarray:
    from .shadow_fit import density_colors  # false colour: red under-sampled, green 1, blue over-sampled

    return density_colors(value)


_NPY = FileFormat("npy", "npy", lambda value, _options: [value])
_PNG = FileFormat("png", "png", lambda value, _options: [value])

TARGETS: dict[str, Target] = {t.name: t for t in (
    # Forward-pass colour attachments, in attachment order.
    Target("color", "rgba8unorm-srgb", 4, np.uint8, 4, "forward", "vec4f", None),
    Target("normal", "rgba32float", 16, np.float32, 4, "forward", "vec4f", (0.0, 0.0, 0.0, 0.0)),
    Target("depth", "r32float", 4, np.float32, 1, "forward", "f32", (0.0, 0.0, 0.0, 0.0)),
    Target("visibility", "rgba16float", 8, np.float16, 4, "forward", "vec4f", (1.0, 1.0, 1.0, 1.0)),
    Target("cascade", "r8sint", 1, np.int8, 1, "forward", "i32", (-1, 0, 0, 0)),
    Target("hdr", "rgba16float", 8, np.float16, 4, "forward", "vec4f", (0.0, 0.0, 0.0, 0.0)),
    Target("ids", "rg32uint", 8, np.uint32, 2, "forward", "vec2u", (0, 0, 0, 0)),
    Target("albedo", "rgba16float", 8, np.float16, 4, "forward", "vec4f", (0.0, 0.0, 0.0, 0.0)),
    Target("texel_density", "r32float", 4, np.float32, 1, "forward", "f32", (0.0, 0.0, 0.0, 0.0)),
    # The contact-shadow ray march's mask (a storage texture of a compute pass).
    Target("contact", "r32float", 4, np.float32, 1, "contact"),
)}
FORWARD_TARGETS = tuple(name for name, t in TARGETS.items() if t.written_by == "forward")

OUTPUTS: dict[str, Output] = {o.name: o for o in (
    Output("color", "color", lambda raw, _ctx: raw,
           "(H, W, 4) uint8 sRGB, tone-mapped", (_PNG,)),
    Output("depth", "depth", _depth,
           "(H, W) float32 linear view depth in metres (planar), inf where empty",
           (_NPY, FileFormat("png16", "png", _depth_png16), _exr(lambda v: {"Z": v.astype(np.float32)}))),
    Output("normal", "normal", lambda raw, _ctx: np.ascontiguousarray(raw[..., :3]),
           "(H, W, 3) float32 world-space shading normals facing the camera, 0 where empty",
           (_NPY, _exr(lambda v: {f"N.{a}": v[..., i].astype(np.float32) for i, a in enumerate("XYZ")}))),
    Output("visibility", "visibility", _visibility,
           "(L, H, W) float32 per light: 1 lit, 0 shadowed or facing away (N.L < 1e-4), before N.L shading",
           (_NPY, FileFormat("png", "png", lambda value, _options: [_unit_png(v, None)[0] for v in value], True),
            _exr(lambda v: {f"visibility.L{k}": v[k].astype(np.float32) for k in range(len(v))}))),
    Output("cascade", "cascade", lambda raw, _ctx: raw[..., 0].astype(np.int8),
           "(H, W) int8 cascade of the primary shadow light, -1 where none",
           (_NPY, FileFormat("png", "png", lambda value, _options: [(value.astype(np.int16) + 1).astype(np.uint8)]))),
    Output("hdr", "hdr", lambda raw, ctx: raw[..., :3].astype(np.float32) * np.float32(ctx.hdr_scale),
           "(H, W, 3) float32 linear radiance before exposure and tone mapping (11 bits of precision from 2**-14 "
           "to 65504 times the exposure's white)", (_NPY, _exr_rgb("", np.float32))),
    Output("instance_id", "ids", lambda raw, _ctx: raw[..., 0].copy(),
           "(H, W) uint32 instance k + 1 for scene instance k, 0 = background",
           (_NPY, FileFormat("png16", "png", _id_png16), FileFormat("preview", "png", _id_preview),
            _exr(lambda v: {"instance_id": v.astype(np.uint32)}))),
    Output("material_id", "ids", lambda raw, _ctx: raw[..., 1].copy(),
           "(H, W) uint32 material m + 1 for scene material m, 0 = background",
           (_NPY, FileFormat("png16", "png", _id_png16), FileFormat("preview", "png", _id_preview),
            _exr(lambda v: {"material_id": v.astype(np.uint32)}))),
    Output("albedo", "albedo", lambda raw, _ctx: np.ascontiguousarray(raw[..., :3], dtype=np.float32),
           "(H, W, 3) float32 linear base colour after textures, 0 where empty",
           (_NPY, _exr_rgb("albedo.", np.float16))),
    Output("contact", "contact", _contact,
           "(H, W) float32 contact-shadow mask of the primary shadow light, 1 = lit", (_NPY, FileFormat(
               "png", "png", _unit_png))),
    Output("texel_density", "texel_density", lambda raw, _ctx: raw[..., 0].copy(),
           "(H, W) float32 shadow-map texels per pixel of the primary shadow light's cascade (sqrt of the texels "
           "in the pixel's footprint; below 1 under-sampled), 0 where none", (_NPY, FileFormat(
               "png", "png", lambda value, _options: [_density_png(value)]))),
)}


def id_table(scene) -> dict:
    """What the ``instance_id`` and ``material_id`` values of a frame of ``scene`` mean: id k + 1 is scene
    instance k (with its mesh's and material's names), id m + 1 material m; 0 is the background."""
    meshes, materials = scene.meshes, scene.materials
    return {
        "background": 0,
        "instances": [{"id": k + 1, "mesh": meshes[int(mi)].name, "material": materials[int(ma)].name}
                      for k, (mi, ma) in enumerate(zip(scene.mesh_ids, scene.material_ids, strict=True))],
        "materials": [{"id": m + 1, "name": mat.name} for m, mat in enumerate(materials)],
    }


def targets_for(outputs) -> set[str]:
    """The targets the given outputs are decoded from."""
    return {OUTPUTS[o].target for o in outputs}

