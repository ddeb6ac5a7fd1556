"""gpu/cffi_types.prime_struct_types: every type string it pre-resolves is the very ctype cffi's own parser makes."""

from __future__ import annotations

import pathlib
import subprocess
import sys

from wgpu_csm.gpu.cffi_types import _PRIMITIVE_ARRAYS, prime_struct_types
from wgpu_csm.gpu.device import get_context


def _parsed_by_cffi(ffi, cdecl):
    """The ctype cffi's parser gives ``cdecl`` (what ffi.typeof does on a miss), bypassing the cache."""
    tp = ffi._parser.parse_type(cdecl)
    with ffi._lock:
        return ffi._get_cached_btype(tp)


def test_primed_types_are_the_parser_s_own():
    from wgpu.backends.wgpu_native._ffi import ffi

    get_context()  # the device's creation primes the types
    assert prime_struct_types() == 0  # once per process
    primed = sorted(k for k in ffi._parsed_types if k.startswith("WGPU"))
    assert len(primed) > 500  # pointers and arrays of every WGPU typedef
    # The judge is cffi's parser (pycparser), ~20 ms a string: every 15th of them, and the names wgpu-py used
    # for the first frame in the measurement of the module's docs, and the primitive arrays.
    sample = set(primed[::15]) | set(_PRIMITIVE_ARRAYS) | {
        "WGPURenderPipelineDescriptor *", "WGPUBindGroupEntry[]", "WGPUAdapter[]", "WGPUCommandBuffer[]",
        "WGPUTexelCopyTextureInfo *", "WGPUConstantEntry[]", "WGPUColorTargetState[]", "WGPUStringView *"}
    for cdecl in sorted(sample):
        assert ffi._parsed_types[cdecl] == (_parsed_by_cffi(ffi, cdecl), False), cdecl


def test_first_image_renders_the_same_without_priming():
    # A fresh interpreter with priming switched off renders the same bytes as one with it on.
    code = (
        "import sys, hashlib, numpy as np\n"
        "import wgpu_csm.gpu.cffi_types as ct\n"
        "if sys.argv[1] == 'off': ct._primed = True\n"
        "import wgpu_csm as wc\n"
        "s = wc.demo_scene()\n"
        "r = wc.Renderer(96, 64, msaa=1, environment=None, dither=False)\n"
        "cam = wc.Camera(position=(6, 4, 8), aspect=1.5); cam.look_at((0, 0.5, 0))\n"
        "f = r.render(s, cam, [wc.DirectionalLight(direction=(-0.4, -1, -0.3))], shadows=wc.ShadowConfig())\n"
        "print(hashlib.sha256(np.ascontiguousarray(f.color).tobytes()).hexdigest())\n"
    )
    digests = [subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, check=True,
                              cwd=pathlib.Path(__file__).resolve().parents[1])
               .stdout.split()[-1] for mode in ("on", "off")]
    assert digests[0] == digests[1]
