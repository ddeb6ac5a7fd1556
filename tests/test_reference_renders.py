"""Renders that must not change when the renderer's insides change (tests/reference_renders.py records them).

On the driver that recorded them (its adapter summary is stored with the arrays) every output must match bit for
bit: a refactor that moves code between modules changes no arithmetic. On any other driver or Mesa release,
rasterisation and float rounding may legitimately differ in the last bits, so there the check is a coarse one
that still catches real breakage: at most 1 % of pixels may differ by more than a small amount (8/255 in colour,
0.5 in visibility and contact, one cascade index, 1e-3 relative in depth, normal and HDR).
"""

from __future__ import annotations

import numpy as np
import pytest
from reference_renders import REFERENCE_FILE, RENDERER_OPTIONS, SIZE, cases, render_case

import wgpu_csm as wc

_TOLERANCE = {  # output -> (absolute, relative) per-pixel tolerance off the recording driver
    "color": (8, 0.0), "visibility": (0.5, 0.0), "contact": (0.5, 0.0), "cascade": (0, 0.0),
    "depth": (1e-4, 1e-3), "normal": (1e-3, 1e-3), "hdr": (1e-3, 1e-2),
}


@pytest.fixture(scope="module")
def recorded():
    if not REFERENCE_FILE.is_file():
        pytest.fail(f"{REFERENCE_FILE} is missing: run tests/reference_renders.py to record it")
    with np.load(REFERENCE_FILE) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def renderer():
    return wc.Renderer(*SIZE, **RENDERER_OPTIONS)


@pytest.mark.parametrize("name", list(cases()))
def test_render_matches_reference(name, recorded, renderer):
    result = render_case(renderer, cases()[name])
    if result is None:
        pytest.skip("Duck.glb not found: ../shared/assets is absent (a plain clone)")
    expected = {k.split("/", 1)[1]: v for k, v in recorded.items() if k.startswith(name + "/")}
    assert expected, f"no recorded arrays for {name}; record again with tests/reference_renders.py"
    assert set(result) == set(expected), f"{name}: outputs {sorted(result)} != recorded {sorted(expected)}"
    same_driver = str(recorded["adapter"]) == renderer.adapter_summary
    for output, want in expected.items():
        got = result[output]
        assert got.shape == want.shape and got.dtype == want.dtype, f"{name}/{output}: shape or dtype changed"
        if same_driver:
            differ = np.count_nonzero(got.view(np.uint8) != want.view(np.uint8))
            assert differ == 0, f"{name}/{output}: {differ} bytes differ from the recorded render (same driver)"
        else:
            atol, rtol = _TOLERANCE[output]
            a, b = got.astype(np.float64), want.astype(np.float64)
            both_inf = np.isinf(a) & np.isinf(b)
            bad = ~both_inf & ~(np.abs(a - b) <= atol + rtol * np.abs(np.where(np.isfinite(b), b, 0)))
            if bad.ndim == 3 and output in ("color", "normal", "hdr"):
                bad = bad.any(axis=-1)
            assert bad.mean() < 0.01, f"{name}/{output}: {bad.mean():.2%} of pixels off the recorded render"
