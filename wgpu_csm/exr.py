"""OpenEXR files of float outputs, through the OpenEXR Python bindings (the ``openexr`` package).

Channel names follow the usual conventions so compositors and other tools recognise them: ``R, G, B`` for
radiance, ``Z`` for depth, ``N.X, N.Y, N.Z`` for normals, ``albedo.R/G/B``, ``visibility.L<k>`` per light.
"""

from __future__ import annotations

import numpy as np

__all__ = ["write_exr", "read_exr"]


def _module():
    try:
        import OpenEXR
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise RuntimeError("EXR output needs the OpenEXR bindings: pip install 'wgpu-csm[batch]' "
                           "(or pip install openexr)") from e
    return OpenEXR


def write_exr(path: str, channels: dict[str, np.ndarray]) -> None:
    """Write (H, W) arrays as the named channels of one scan-line EXR (ZIP compression). float16 arrays become
    HALF channels, float32 FLOAT, uint32 UINT."""
    exr = _module()
    header = {"compression": exr.ZIP_COMPRESSION, "type": exr.scanlineimage}
    data = {name: np.ascontiguousarray(a) for name, a in channels.items()}
    with exr.File(header, data) as f:
        f.write(path)


def read_exr(path: str) -> dict[str, np.ndarray]:
    """The channels of an EXR file as (H, W) arrays."""
    exr = _module()
    with exr.File(path, separate_channels=True) as f:
        return {name: np.array(ch.pixels) for name, ch in f.channels().items()}
