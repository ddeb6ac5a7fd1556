"""Adapter and device selection.

By default the first Vulkan adapter is used, preferring a discrete GPU, then an integrated one, then anything
else, and Mesa's CPU driver (lavapipe / llvmpipe) last. Choose another with the ``adapter`` argument or the
``WGPU_CSM_ADAPTER`` environment variable: ``"cpu"``, ``"gpu"``, or a case-insensitive substring of the
adapter's name (e.g. ``"llvmpipe"``, ``"nvidia"``). ``WGPU_CSM_BACKEND`` (default ``Vulkan``) picks the
backend: ``Vulkan``, ``Metal``, ``D3D12`` or ``All``. wgpu's OpenGL backend is a downlevel one (no float32 render
targets, which the depth and normal outputs are), so ``GL`` is refused with that reason and ``All`` never picks an
OpenGL adapter.
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass

import wgpu

from .allocator import retain_freed_memory
from .cffi_types import prime_struct_types

__all__ = ["GpuContext", "NoAdapterError", "get_context", "describe_adapters"]

INSTALL_HINT = (
    "No Vulkan adapter was found. Install a Vulkan driver: on Debian/Ubuntu "
    "'apt-get install mesa-vulkan-drivers' (Mesa's lavapipe CPU driver works everywhere), or your GPU vendor's "
    "driver. Set WGPU_CSM_BACKEND=All to allow other backends."
)

_TYPE_RANK = {"DiscreteGPU": 0, "IntegratedGPU": 1, "VirtualGPU": 2, "Unknown": 3, "CPU": 4}


class NoAdapterError(RuntimeError):
    """No usable graphics adapter (the message says how to install a driver)."""


@dataclass
class GpuContext:
    """One adapter and the device created on it with the limits the renderer needs."""

    adapter: wgpu.GPUAdapter
    device: wgpu.GPUDevice
    retains_freed_memory: bool = False  # allocator.retain_freed_memory applied (CPU adapters under glibc)

    @property
    def info(self) -> dict:
        return dict(self.adapter.info)

    @property
    def is_cpu(self) -> bool:
        return self.adapter.info.get("adapter_type") == "CPU"

    @property
    def fine_derivatives(self) -> bool:
        """Whether WGSL's dpdxFine / dpdyFine are fine derivatives here (PCSS's quad-shared blocker search needs
        them): SPIR-V (Vulkan) and D3D12 have them; naga writes plain dfdx for Metal and dFdx where GL lacks
        derivative control, which a driver may compute per quad."""
        return self.adapter.info.get("backend_type") in ("Vulkan", "D3D12")

    def summary(self) -> str:
        i = self.adapter.info
        return f"{i.get('device')} ({i.get('adapter_type')}, {i.get('backend_type')}, {i.get('description')})"


_instance_configured = False
_contexts: dict[str, GpuContext] = {}


def _quiet_headless_wsi() -> None:
    # Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid" on headless machines (their Wayland
    # WSI looks for it). Offscreen rendering never uses it; give them a private directory so users are not
    # alarmed by an error that is none. An existing setting is left alone.
    if os.environ.get("XDG_RUNTIME_DIR") or not hasattr(os, "getuid"):
        return
    path = os.path.join(tempfile.gettempdir(), f"wgpu-csm-runtime-{os.getuid()}")
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        os.environ["XDG_RUNTIME_DIR"] = path
    except OSError:
        pass


def _configure_instance() -> str:
    global _instance_configured
    _quiet_headless_wsi()
    prime_struct_types()  # ~1.2 s of cffi type parsing saved before the first image (cffi_types.py)
    backend = os.environ.get("WGPU_CSM_BACKEND", "Vulkan").strip() or "Vulkan"
    names = {"vulkan": "Vulkan", "metal": "Metal", "d3d12": "DX12", "dx12": "DX12", "gl": "GL", "all": "All"}
    if backend.lower() not in names:
        raise ValueError(f"WGPU_CSM_BACKEND must be one of Vulkan, Metal, D3D12, All; got {backend!r}")
    if names[backend.lower()] == "GL":
        raise ValueError(f"WGPU_CSM_BACKEND={backend} is not supported: {_GL_REASON}")
    if not _instance_configured:
        try:
            from wgpu.backends.wgpu_native.extras import set_instance_extras

            # Probing only the wanted backend keeps start-up fast and avoids GL/EGL noise on headless machines.
            set_instance_extras(backends=[names[backend.lower()]])
        except Exception:  # noqa: BLE001 - the instance already exists (another library made it); use it as is
            pass
        _instance_configured = True
    return names[backend.lower()]


# What wgpu-native reports as an adapter's backend_type for each WGPU_CSM_BACKEND value.
_REPORTED_BACKEND = {"Vulkan": ("Vulkan",), "Metal": ("Metal",), "DX12": ("D3D12",)}
_OPENGL = ("OpenGL", "GL")
_GL_REASON = ("wgpu's OpenGL backend is a downlevel one (no float32 render targets, which the depth and normal "
              "outputs are); use Vulkan (Mesa's lavapipe CPU driver runs anywhere), Metal or D3D12")


def _adapters() -> list[wgpu.GPUAdapter]:
    backend = _configure_instance()
    adapters = wgpu.gpu.enumerate_adapters_sync()
    if backend != "All":
        adapters = [a for a in adapters if a.info.get("backend_type") in _REPORTED_BACKEND[backend]]
    return adapters


def _no_adapter_message() -> str:
    backend = os.environ.get("WGPU_CSM_BACKEND", "Vulkan").strip() or "Vulkan"
    if backend.lower() == "vulkan":
        return INSTALL_HINT
    return (f"No adapter of the {backend!r} backend was found (WGPU_CSM_BACKEND={backend}). "
            "'python -m wgpu_csm info' with WGPU_CSM_BACKEND=All lists every adapter this machine has.")


def describe_adapters() -> list[str]:
    """One line per adapter that the current backend setting can see."""
    return [
        f"{a.info.get('device')} [{a.info.get('adapter_type')}, {a.info.get('backend_type')}] "
        f"{a.info.get('description')}{' (not supported: downlevel)' if a.info.get('backend_type') in _OPENGL else ''}"
        for a in _adapters()
    ]


def _choose(adapters: list[wgpu.GPUAdapter], choice: str | None) -> wgpu.GPUAdapter:
    usable = [a for a in adapters if a.info.get("backend_type") not in _OPENGL]
    if adapters and not usable:
        raise NoAdapterError(f"only OpenGL adapters were found, and {_GL_REASON}")
    adapters = usable
    if not adapters:
        raise NoAdapterError(_no_adapter_message())
    ranked = sorted(adapters, key=lambda a: _TYPE_RANK.get(a.info.get("adapter_type", "Unknown"), 3))
    if not choice:
        return ranked[0]
    c = choice.strip().lower()
    if c == "cpu":
        pick = [a for a in ranked if a.info.get("adapter_type") == "CPU"]
    elif c == "gpu":
        pick = [a for a in ranked if a.info.get("adapter_type") != "CPU"]
    else:
        pick = [
            a for a in ranked
            if c in f"{a.info.get('device')} {a.info.get('vendor')} {a.info.get('description')}".lower()
        ]
    if not pick:
        names = "; ".join(describe_adapters())
        raise NoAdapterError(f"no adapter matches {choice!r} (WGPU_CSM_ADAPTER / adapter=). Available: {names}")
    return pick[0]


def get_context(adapter: str | None = None) -> GpuContext:
    """The process-wide device for ``adapter`` (see module docs); created once, then shared."""
    if adapter is not None and not isinstance(adapter, str):
        raise TypeError(f"adapter must be a str (an adapter kind or name, see wgpu_csm.gpu.device) or None, got "
                        f"{adapter!r} ({type(adapter).__name__})")
    choice = adapter if adapter is not None else os.environ.get("WGPU_CSM_ADAPTER")
    key = (choice or "").lower()
    ctx = _contexts.get(key)
    if ctx is not None:
        return ctx
    chosen = _choose(_adapters(), choice)
    limits = chosen.limits
    required_limits = {
        # Colour + depth/normal + visibility + cascade + HDR targets together need more than the 32-byte default.
        "max-color-attachment-bytes-per-sample": min(int(limits["max-color-attachment-bytes-per-sample"]), 128),
        "max-storage-buffer-binding-size": int(limits["max-storage-buffer-binding-size"]),
        "max-buffer-size": int(limits["max-buffer-size"]),
    }
    device = chosen.request_device_sync(label="wgpu-csm", required_limits=required_limits)
    ctx = GpuContext(chosen, device)
    if ctx.is_cpu:  # its buffers live in this process's heap: keep freed memory rather than fault it in each frame
        ctx.retains_freed_memory = retain_freed_memory()
    _contexts[key] = ctx
    return ctx


def print_info(file=sys.stdout) -> None:
    ctx = get_context()
    print(f"wgpu-csm adapter: {ctx.summary()}", file=file)
    print(f"wgpu-py {wgpu.__version__}", file=file)
    for line in describe_adapters():
        print(f"  available: {line}", file=file)
