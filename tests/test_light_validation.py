"""DirectionalLight inputs: each bad one raises ValueError (TypeError for a wrong type) naming the argument and
its range; directions are normalised without overflow or underflow."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc

NAN, INF = float("nan"), float("inf")


# ---- lights ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "error", "message"),
    [(1e39, ValueError, r"intensity must be in \[0, 1e\+06\]"),
     (1e6 * (1 + 1e-9), ValueError, r"\[0, 1e\+06\]"),
     (-1.0, ValueError, "intensity"),
     (NAN, ValueError, "intensity must be a finite number"),
     (INF, ValueError, "intensity"),
     (None, TypeError, "intensity must be a finite number"),
     ("bright", TypeError, "intensity"),
     (True, TypeError, "intensity"),
     ([3.0], TypeError, "intensity"),
     (10**400, ValueError, "intensity")],
)
def test_light_intensity(value, error, message):
    with pytest.raises(error, match=message):
        wc.DirectionalLight(intensity=value)
    light = wc.DirectionalLight(intensity=2.0)
    with pytest.raises(error, match="intensity"):
        light.intensity = value
    assert light.intensity == 2.0


def test_light_intensity_bounds_are_valid():
    assert wc.DirectionalLight(intensity=0).intensity == 0.0
    assert wc.DirectionalLight(intensity=1e6).intensity == 1e6
    assert wc.DirectionalLight(intensity=np.float32(2.5)).intensity == 2.5


@pytest.mark.parametrize(
    ("value", "expected"),
    [((1e200, 1e200, 1e200), np.full(3, 1 / math.sqrt(3))),  # its plain norm overflows to inf
     ((1e-300, 0.0, 0.0), (1.0, 0.0, 0.0)),  # its plain norm underflows to 0
     ((5e-324, -5e-324, 0.0), (1 / math.sqrt(2), -1 / math.sqrt(2), 0.0)),  # subnormal
     ((0, -3, 4), (0.0, -0.6, 0.8)),
     (np.array([0, -2, 0], np.int64), (0.0, -1.0, 0.0))],
)
def test_light_direction_normalised_robustly(value, expected):
    d = wc.DirectionalLight(direction=value).direction
    np.testing.assert_allclose(d, expected, rtol=1e-15, atol=1e-15)
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize(
    ("value", "error", "message"),
    [((0, 0, 0), ValueError, "direction must be non-zero"),
     ((0.0, -0.0, 0.0), ValueError, "non-zero"),
     ((NAN, 1, 0), ValueError, "direction must be 3 finite"),
     ((INF, 1, 0), ValueError, "direction"),
     ((1e400, 1, 0), ValueError, "direction"),
     ((1, 2), ValueError, "direction must be 3"),
     ("abc", TypeError, "direction"),
     (None, TypeError, "direction"),
     ((True, False, False), TypeError, "direction"),
     (("1", "2", "3"), TypeError, "direction"),
     ((1 + 2j, 0, 0), TypeError, "direction")],
)
def test_light_direction_rejects(value, error, message):
    with pytest.raises(error, match=message):
        wc.DirectionalLight(direction=value)


@pytest.mark.parametrize("value", ["no", "false", 0, 1, 1.0, None, [True]])
def test_cast_shadows_takes_only_booleans(value):
    with pytest.raises(TypeError, match="cast_shadows must be True or False"):
        wc.DirectionalLight(cast_shadows=value)
    # WrongTypeError is also a ValueError, so `except ValueError` callers (CLI, batch) report it as bad input.
    with pytest.raises(ValueError, match="cast_shadows"):
        wc.DirectionalLight(cast_shadows=value)


def test_cast_shadows_accepts_numpy_bools():
    assert wc.DirectionalLight(cast_shadows=np.bool_(False)).cast_shadows is False
    assert wc.DirectionalLight(cast_shadows=np.array([1, 0])[0] == 1).cast_shadows is True


@pytest.mark.parametrize(
    ("value", "message"),
    [((1, -1, 0), "color"), ((NAN, 0, 0), "color"), ((1e7, 1, 1), r"color.*\[0, 1e\+06\]"), ((1, 1), "color"),
     ("white", "color"), (None, "color")],
)
def test_light_color(value, message):
    with pytest.raises(ValueError, match=message):
        wc.DirectionalLight(color=value)
