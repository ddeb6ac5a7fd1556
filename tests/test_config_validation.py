"""Bad numbers for ShadowConfig, the renderer and camera files: a ValueError naming the field (was an OverflowError,
or a value past float32 accepted)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc

NAN, INF = float("nan"), float("inf")


# ---- shadow config --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["cascade_count", "pcf_radius", "contact_steps", "resolution"])
@pytest.mark.parametrize("value", [INF, -INF, NAN, np.float32("inf"), 1e300])
def test_shadow_config_integer_fields_reject_non_finite(field, value):
    # int(inf) is an OverflowError and int(nan) a ValueError that names nothing: both must name the field.
    with pytest.raises(ValueError, match=field):
        wc.ShadowConfig(**{field: value})
    cfg = wc.ShadowConfig()
    with pytest.raises(ValueError, match=field):
        setattr(cfg, field, value)


# ---- integers past float's range, and colours and exposures past float32's ------------------------------------

HUGE = 10**400  # float(HUGE) is an OverflowError; every field must name itself instead


@pytest.mark.parametrize("field", ["cascade_count", "pcf_radius", "slope_bias", "max_distance", "blend_width",
                                   "light_angular_diameter", "contact_distance"])
def test_shadow_config_fields_name_themselves_for_an_integer_past_floats_range(field):
    for v in (HUGE, -HUGE):
        with pytest.raises(ValueError, match=field) as err:
            wc.ShadowConfig(**{field: v})
        assert len(str(err.value)) < 300, "the message shows the value cut short"


@pytest.mark.parametrize(("kw", "name"), [
    (dict(exposure=HUGE), "exposure"), (dict(exposure=1e39), "exposure"), (dict(exposure=True), "exposure"),
    (dict(exposure="2"), "exposure"), (dict(exposure=2.0**25), "exposure"),
    (dict(background=(HUGE, 0, 0)), "background"), (dict(background=(1e39, 0, 0)), "background"),
    (dict(ambient_sky=(1e39,) * 3), "ambient_sky"), (dict(ambient_ground=(HUGE, 0, 0)), "ambient_ground"),
])
def test_renderer_settings_past_the_float32_shading_are_refused(kw, name):
    """A colour or exposure past float32's range was accepted and made the HDR output inf (1e39 ambient) or raised
    an OverflowError (a huge int). The bounds: colours in [0, 1e6] (as a light's colour), the exposure within
    exposure_ev's 2**+-24."""
    with pytest.raises(ValueError, match=name):
        wc.Renderer(16, 16, environment=None, **kw)


@pytest.mark.parametrize("value", [(math.nan,) * 3, (1e39, 0, 0), "red", (1, 2)])
@pytest.mark.parametrize("name", ["ambient_sky", "ambient_ground"])
def test_renderer_ambient_is_checked_when_assigned_as_when_constructed(name, value):
    # Found by an outside check: assigning NaN after construction was accepted and made 65 % of the HDR pixels NaN
    # (white in the colour), "red" failed at render() naming no setting.
    r = wc.Renderer(16, 16, environment=None)
    before = getattr(r, name)
    with pytest.raises(ValueError, match=name):
        setattr(r, name, value)
    np.testing.assert_array_equal(getattr(r, name), before, "a refused value leaves the setting as it was")
    setattr(r, name, [0.5, 0.25, 0.0])
    np.testing.assert_array_equal(getattr(r, name), [0.5, 0.25, 0.0])
    assert isinstance(getattr(r, name), np.ndarray), "an array, as it was before it was checked"


def test_renderer_size_changes_only_through_resize():
    # Found by an outside check: `r.width = 320` was accepted; the next render failed in wgpu (MSAA) or, with
    # msaa=1, returned an image at the wrong aspect.
    r = wc.Renderer(16, 12, environment=None)
    for name in ("width", "height"):
        with pytest.raises(AttributeError, match="resize"):
            setattr(r, name, 32)
    assert (r.width, r.height) == (16, 12)
    r.resize(24, 8)
    assert (r.width, r.height) == (24, 8)


def test_renderer_default_shadows_are_checked_when_assigned():
    r = wc.Renderer(16, 16, environment=None)
    r.shadows = "default"
    assert r.shadows == wc.ShadowConfig()
    r.shadows = None
    with pytest.raises(TypeError, match="shadows"):
        r.shadows = "pcf"
    assert r.shadows is None


def test_boxes_compare_by_value():
    a = wc.AABB((0, 0, 0), (1, 1, 1))
    assert a == wc.AABB([0.0, 0, 0], np.ones(3)) and a != wc.AABB.empty() and a != "box"
    assert hash(wc.AABB((-0.0, 0, 0), (1, 1, 1))) == hash(a), "equal boxes hash alike (-0.0 == 0.0)"
    c = wc.compute_shadow_cascades(wc.Camera(), wc.DirectionalLight(direction=(0, -1, 0)), wc.ShadowConfig(), a)
    d = wc.compute_shadow_cascades(wc.Camera(), (0, -1, 0), wc.ShadowConfig(), a)
    np.testing.assert_array_equal(c.view_proj, d.view_proj)  # a light stands for its direction


def test_renderer_exposure_keeps_its_range_and_accepts_integers():
    r = wc.Renderer(16, 16, environment=None, exposure=2)
    assert r.exposure == 2.0
    r.exposure = 2.0**24
    with pytest.raises(ValueError, match="exposure"):
        r.exposure = 2.0**24 * 1.01
    assert r.exposure == 2.0**24, "a refused value leaves the setting as it was"


def test_a_camera_file_with_an_integer_past_floats_range_names_the_field(tmp_path):
    from wgpu_csm import cameras

    path = tmp_path / "cams.json"
    path.write_text('{"cameras": [{"position": [0, 1, 5], "yaw": 1' + "0" * 400 + "}]}")
    with pytest.raises(cameras.CameraFileError, match="yaw must be a finite number"):
        cameras.load_camera_file(str(path), 4 / 3)
    path.write_text('{"cameras": [{"position": [0, 1' + "0" * 400 + ', 5]}]}')
    with pytest.raises(cameras.CameraFileError, match="position must be 3 finite numbers"):
        cameras.load_camera_file(str(path), 4 / 3)


@pytest.mark.parametrize(("call", "name", "error"), [
    (lambda: wc.sun_direction("1", 0.5), "azimuth", TypeError),
    (lambda: wc.sun_direction(0.0, float("nan")), "elevation", ValueError),
    (lambda: wc.add_ground(wc.demo_scene(), size_factor="1"), "size_factor", TypeError),
    (lambda: wc.add_ground(wc.demo_scene(), size_factor=0), "size_factor", ValueError),
    (lambda: __import__("wgpu_csm.cameras").cameras.orbit((0, 0, 0), None, 3), "radius", TypeError),
    (lambda: wc.Renderer(8, 8, adapter=3), "adapter", TypeError),
    # These named the wrong thing: the camera's 'position' for the target, numpy's words for the seed, no frame.
    (lambda: __import__("wgpu_csm.cameras").cameras.orbit((0, float("nan"), 0), 5, 3), "^target must be 3 finite",
     ValueError),
    (lambda: __import__("wgpu_csm.cameras").cameras.random_views((0, 0, 0), 5, 3, seed=-1),
     "^seed must be an integer >= 0", ValueError),
    (lambda: __import__("wgpu_csm.cameras").cameras.look_at_path([(0, 0, 0), (1, 0, 0), (2, 0, 0)], 3,
                                                                 target=(1, 0, 0)),
     r"^look_at_path, camera 1 of 3 at \[1.0, 0.0, 0.0\]: target must differ from the camera position \(1, 0, 0\)",
     ValueError),
    # At 90 degrees every camera of the orbit was the same one
    (lambda: __import__("wgpu_csm.cameras").cameras.orbit((0, 0, 0), 5, 3, elevation=1.5707963267948966),
     r"^elevation must be in \(-1.5708, 1.5708\) radians", ValueError),
    # Found by an outside check: numpy's or Python's words from deep inside, or (NaN margin) a wrong answer.
    (lambda: wc.compute_shadow_cascades(wc.Camera(), (0, 1), wc.ShadowConfig(), None), "^light_dir must be 3",
     ValueError),
    (lambda: wc.compute_shadow_cascades(wc.Camera(), (0, 0, 0), wc.ShadowConfig(), None), "^light_dir .*not all zero",
     ValueError),
    (lambda: wc.compute_shadow_cascades(None, (0, -1, 0), wc.ShadowConfig(), None), "^camera must be", TypeError),
    (lambda: wc.compute_shadow_cascades(wc.Camera(), (0, -1, 0), None, None), "^config must be", TypeError),
    (lambda: wc.compute_shadow_cascades(wc.Camera(), (0, -1, 0), wc.ShadowConfig(), ((0, 0, 0), (1, 1, 1))),
     "^scene_aabb must be", TypeError),
    (lambda: wc.AABB((0, 0), (1, 1)), "^AABB min and max must be 3 numbers", ValueError),
    (lambda: wc.fit_box(wc.Camera(), wc.AABB((0, 0, 0), (1, 1, 1)), margin=float("nan")), "^margin", ValueError),
    (lambda: wc.fit_box(wc.Camera(), wc.AABB((0, 0, 0), (1, 1, 1)), margin="x"), "^margin", TypeError),
    (lambda: wc.fit_box(wc.Camera(), wc.AABB((0, 0, 0), (1, 1, 1)), (100, 100), (float("nan"), 0, 1, 1)),
     "^region must be 4 finite", ValueError),
    (lambda: wc.fit_box(wc.Camera(), None), "^box must be", TypeError),
    (lambda: wc.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.array([0, 1, 2**63], np.uint64)),
     r"indices must be in \[0, 2\*\*32 - 1\], got up to 9223372036854775808", ValueError),
    (lambda: wc.Environment.from_equirect(np.full((8, 16, 3), 1 + 5j)), "^radiance must be a real-valued array",
     ValueError),
])
def test_helpers_name_a_bad_argument(call, name, error):
    """These raised an AttributeError or TypeError naming nothing (found by an outside robustness check)."""
    with pytest.raises(error, match=name):
        call()


def test_shadow_map_layer_names_a_bad_layer():
    r = wc.Renderer(8, 8)
    with pytest.raises(TypeError, match="layer must be an integer"):
        r.shadow_map_layer("0")
