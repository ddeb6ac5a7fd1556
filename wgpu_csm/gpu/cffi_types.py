"""Resolve wgpu-py's C struct types before their first use, without cffi's C parser (the time to the first image).

wgpu-py (wgpu_native backend) builds every descriptor with ``ffi.new("WGPUSomething *")``. cffi turns each new
type string into a type by running pycparser over a small C snippet that re-declares all ~900 typedef names of
wgpu's header, ~20 ms per string on this project's machine; a first frame meets ~60 such strings, so 1.2 of the
1.7 s from creating a Renderer to the first image went into parsing type strings (measured with lavapipe,
wgpu-py 0.32, cffi 1.17). The parse ends in ``model.PointerType(<the typedef's type>)`` (or an ``ArrayType``)
looked up among the declarations cffi already holds from wgpu-py's ``cdef``. ``prime_struct_types`` builds those
same model types directly for every ``WGPU*`` typedef, as ``"NAME *"`` and ``"NAME[]"``, and stores them where
``ffi.typeof`` / ``ffi.new`` look first (``ffi._parsed_types``), which takes ~15 ms for all of them.

This reaches into cffi's private state (``_parser._declarations``, ``_parsed_types``, ``_get_cached_btype``,
``_lock``). Anything unexpected leaves cffi as it was: priming is an optimisation, never a requirement.
tests/test_cffi_types.py checks that each primed type is the very object cffi's own parser gives.
"""

from __future__ import annotations

import logging

__all__ = ["prime_struct_types"]

_log = logging.getLogger(__name__)
# Element types wgpu-py allocates as arrays by name (strings as it spells them).
_PRIMITIVE_ARRAYS = ("char []", "uint32_t []", "uint8_t []", "int32_t []", "uint64_t []", "float []", "double []",
                     "size_t []")
_primed = False


def prime_struct_types() -> int:
    """Pre-resolve ``"WGPU* *"`` and ``"WGPU*[]"`` type strings in wgpu-py's FFI; returns how many were added
    (0 when already done or when cffi's internals are not as expected)."""
    global _primed
    if _primed:
        return 0
    _primed = True
    try:
        from cffi import model
        from wgpu.backends.wgpu_native._ffi import ffi

        declarations = ffi._parser._declarations
        parsed = ffi._parsed_types
        lock = ffi._lock
        get_btype = ffi._get_cached_btype
    except (ImportError, AttributeError) as exc:
        _log.debug("cffi type priming skipped: %s", exc)
        return 0
    wanted: dict[str, object] = {}
    for key, (tp, quals) in list(declarations.items()):
        if not key.startswith("typedef WGPU") or isinstance(tp, model.RawFunctionType):
            continue  # a raw function type parses to a function pointer, not a PointerType: leave it to cffi
        name = key[len("typedef "):]
        wanted[name + " *"] = model.PointerType(tp, quals)
        wanted[name + "[]"] = model.ArrayType(tp, None)
    for cdecl in _PRIMITIVE_ARRAYS:
        wanted[cdecl] = model.ArrayType(model.PrimitiveType(cdecl.split()[0]), None)
    added = 0
    try:
        with lock:  # _get_cached_btype asserts that the caller holds it, as ffi.typeof does
            for cdecl, tp in wanted.items():
                if cdecl not in parsed:
                    parsed[cdecl] = (get_btype(tp), False)
                    added += 1
    except Exception as exc:  # noqa: BLE001 - an optimisation: whatever cffi thinks, fall back to its parser
        _log.debug("cffi type priming stopped after %d types: %s", added, exc)
    return added
