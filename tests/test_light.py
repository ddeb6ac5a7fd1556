"""DirectionalLight: normalisation, validation and the 32-byte GPU packing, byte for byte."""

import struct

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm.light import GPU_DIRECTIONAL_LIGHT, pack_lights


def test_direction_normalised_and_validated():
    light = wc.DirectionalLight(direction=(0, -3, 4))
    np.testing.assert_allclose(light.direction, (0, -0.6, 0.8))
    for bad in ((0, 0, 0), (np.nan, 1, 0), (1, 2)):
        with pytest.raises(ValueError, match="direction"):
            wc.DirectionalLight(direction=bad)
    with pytest.raises(ValueError, match="color"):
        wc.DirectionalLight(color=(1, -1, 0))
    with pytest.raises(ValueError, match="intensity"):
        wc.DirectionalLight(intensity=-1)


def test_packing_matches_std430_struct_byte_for_byte():
    assert GPU_DIRECTIONAL_LIGHT.itemsize == 32
    a = wc.DirectionalLight(direction=(0, -1, 0), color=(1.0, 0.5, 0.25), intensity=3.0, cast_shadows=True)
    b = wc.DirectionalLight(direction=(1, 0, 0), color=(0.1, 0.2, 0.3), intensity=0.5, cast_shadows=False)
    packed = pack_lights([a, b]).tobytes()
    expected = struct.pack("<8f", 0, -1, 0, 3.0, 1.0, 0.5, 0.25, 1.0) + struct.pack(
        "<8f", 1, 0, 0, 0.5, 0.1, 0.2, 0.3, 0.0
    )
    assert packed == expected


def test_sun_direction_points_down_from_the_sun():
    d = wc.sun_direction(azimuth=0.0, elevation=np.radians(30))
    np.testing.assert_allclose(d, (0, -0.5, np.sqrt(3) / 2), atol=1e-12)
