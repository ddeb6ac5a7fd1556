"""Frame: one rendered frame's arrays, one attribute per output of the registry (``outputs.OUTPUTS``)."""

from __future__ import annotations

import io
import os

import numpy as np

from ._validate import shown
from .outputs import OUTPUTS, DecodeContext, id_table
from .shadow import ShadowCascades

__all__ = ["Frame"]


class Frame:
    """One rendered frame. Arrays are (H, W, ...) with row 0 at the top of the image.

    Each output asked for in ``Renderer.render(outputs=...)`` is an attribute of that name; outputs not asked
    for are ``None``. The outputs (from ``wgpu_csm.outputs.OUTPUTS``):

    {outputs}

    Also:
        cascades: per light, its ShadowCascades (None for lights without shadows); with ``fit="depth"`` the
            cascades the GPU fitted (read back with the frame).
        shadow_stats: with ``render(shadow_stats=True)``, per light a list of ``shadow_fit.CascadeStats`` (pixels
            served, their depth range, texel size, map coverage per cascade; None for lights without shadows).
        timings: seconds spent recording on the CPU, waiting for the GPU and readback, converting; and
            ``shadow_maps_drawn`` (0 when the maps of the previous frame were still right and were kept) and
            ``shadow_maps_cleared`` (those of them cleared first: once per ``shadow_epochs.EPOCHS`` redraws).
    """

    def __init__(self, width: int, height: int, arrays: dict[str, np.ndarray] | None = None,
                 cascades: list[ShadowCascades | None] | None = None, timings: dict | None = None,
                 shadow_stats: list | None = None) -> None:
        self.width = width
        self.height = height
        self.arrays: dict[str, np.ndarray] = dict(arrays or {})
        self.cascades: list[ShadowCascades | None] = list(cascades or [])
        self.timings: dict = dict(timings or {})
        self.shadow_stats: list | None = shadow_stats
        self._id_scene = None  # the scene, when instance_id / material_id were asked for (see id_table)

    @property
    def id_table(self) -> dict | None:
        """What this frame's ``instance_id`` / ``material_id`` values mean (``outputs.id_table``), or None when
        neither was rendered."""
        if self._id_scene is None:
            return None
        return id_table(self._id_scene)

    @classmethod
    def decode(cls, raw: dict[str, np.ndarray], outputs, context: DecodeContext, **kwargs) -> Frame:
        """A Frame from read-back target images (``raw``: target name -> (H, W, channels) array)."""
        width, height = context.size
        arrays = {name: OUTPUTS[name].decode(raw[OUTPUTS[name].target], context) for name in outputs}
        return cls(width, height, arrays, **kwargs)

    def __getattr__(self, name: str):
        if name in OUTPUTS:
            return self.__dict__.get("arrays", {}).get(name)
        raise AttributeError(f"'Frame' object has no attribute {name!r}")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(OUTPUTS))

    def __repr__(self) -> str:
        have = ", ".join(f"{k}={v.dtype}{list(v.shape)}" for k, v in self.arrays.items())
        return f"Frame(width={self.width}, height={self.height}, {have})"

    def _repr_png_(self) -> bytes | None:
        if self.color is None:
            return None
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(self.color, "RGBA").save(buf, format="PNG")
        return buf.getvalue()

    def side_by_side(self):
        """A PIL image of colour | primary visibility (grey) | cascade index (red, green, blue, yellow) for the
        outputs this frame has, for a quick look in a notebook."""
        from PIL import Image

        panels = []
        if self.color is not None:
            panels.append(self.color[..., :3])
        if self.visibility is not None and len(self.visibility):
            g = np.round(np.clip(self.visibility[0], 0, 1) * 255).astype(np.uint8)
            panels.append(np.stack([g, g, g], axis=-1))
        if self.cascade is not None:
            palette = np.array([[255, 51, 51], [51, 255, 51], [51, 51, 255], [255, 255, 51], [40, 40, 40]], np.uint8)
            panels.append(palette[np.where(self.cascade < 0, 4, self.cascade)])
        if not panels:
            raise ValueError("this frame has none of the outputs color, visibility, cascade")
        return Image.fromarray(np.concatenate(panels, axis=1))

    def save(self, path: str) -> str:
        """Write the colour image as PNG (``path`` must end in .png, in an existing folder); returns the path.

        Written to a temporary file beside it and renamed over it, so an existing file is replaced whole or left
        as it was (a full disk or an interrupt never leaves half an image)."""
        path = check_png_path(path)
        if self.color is None:
            raise ValueError("this frame has no colour output; render with outputs including 'color'")
        import secrets

        from PIL import Image

        target = os.path.realpath(path)  # through a symlink to its file, as a plain write would go
        # A short name beside it (the file's own name may be at the length limit), created with the umask's mode.
        tmp = os.path.join(os.path.dirname(target), f".wgpu-csm-{os.getpid()}-{secrets.token_hex(4)}.tmp")
        try:
            Image.fromarray(self.color, "RGBA").save(tmp, format="PNG")
            os.replace(tmp, target)
        except BaseException as exc:
            try:
                os.remove(tmp)
            except OSError:
                pass
            if isinstance(exc, OSError):  # name the file asked for, not the temporary one beside it
                if exc.errno is None:
                    raise OSError(f"cannot write {path}: {exc}") from exc
                raise type(exc)(exc.errno, f"cannot write {path}: {exc.strerror}") from exc
            raise
        return path


def check_png_path(path) -> str:
    """``path`` as a str naming a .png file whose folder exists: ValueError (a bad name, a folder) or
    FileNotFoundError (no such folder) naming it, before anything is rendered or written."""
    try:
        text = os.fspath(path)
    except TypeError:
        raise ValueError(f"path must be a file name ending in .png, got {shown(path)}") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if os.path.isdir(text):
        raise ValueError(f"path {text!r} is a folder: give a file name ending in .png")
    if not text.lower().endswith(".png") or os.path.basename(text).lower() == ".png":
        raise ValueError(f"path must be a file name ending in .png (the image is written as PNG), got {text!r}")
    folder = os.path.dirname(os.path.abspath(text))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"cannot save {text!r}: its folder {folder!r} does not exist")
    return text


Frame.__doc__ = Frame.__doc__.replace(
    "{outputs}", "\n    ".join(f"{name}: {o.doc}." for name, o in OUTPUTS.items()))
