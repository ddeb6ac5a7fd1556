"""Image quality (issue 13): MSAA and accumulated sub-pixel jitter with exact data outputs, environment lighting
(furnace, mirror, sky), tone maps, exposure in EV and the output dither. Small images; renderers made here with
every option explicit (the session-wide ``renderers`` fixture keeps the library defaults)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import translate

import wgpu_csm as wc
import wgpu_csm.outputs
from wgpu_csm.environment import direction_to_equirect, equirect_directions, preetham_sky
from wgpu_csm.imaging import subpixel_offsets

FLAT = dict(environment=None, background=(1.0, 1.0, 1.0, 1.0), dither=False, ambient_sky=(0, 0, 0),
            ambient_ground=(0, 0, 0))


def _renderer(w, h, **kw):
    return wc.Renderer(w, h, **kw)


def _pole_scene() -> wc.Scene:
    """A thin black pole leaning 30 degrees, in front of nothing (the flat white background)."""
    s = wc.Scene()
    a = math.radians(30.0)
    rot = np.eye(4)
    rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1] = math.cos(a), -math.sin(a), math.sin(a), math.cos(a)
    s.add(wc.box((0.05, 4.0, 0.05)), wc.Material(base_color=(0.0, 0.0, 0.0, 1.0), roughness=1.0), rot)
    return s


def _front_camera(aspect=1.0, distance=4.0, fov=40.0) -> wc.Camera:
    return wc.Camera(position=(0.0, 0.0, distance), fov=math.radians(fov), aspect=aspect, near=0.1, far=100.0)


def _demo():
    cam = wc.Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=4 / 3)
    cam.position = (-4.5, 4.5, 7.5)
    cam.look_at((0.0, 0.6, -0.5))
    sun = wc.DirectionalLight(direction=wc.sun_direction(cam.yaw + math.radians(140.0), math.radians(38.0)))
    return wc.demo_scene(), cam, sun


# ---- anti-aliasing ------------------------------------------------------------------------------------------

def test_thin_pole_edges_are_intermediate_with_msaa_and_binary_without():
    scene, cam = _pole_scene(), _front_camera()
    levels = {}
    for msaa in (1, 4):
        color = _renderer(48, 48, msaa=msaa, **FLAT).render(scene, cam, [], shadows=None).color[..., 0]
        levels[msaa] = color
    assert set(np.unique(levels[1])) == {0, 255}, "without AA every pixel is the pole or the background"
    mid = (levels[4] > 10) & (levels[4] < 245)
    assert mid.sum() >= 40, f"4x MSAA gives intermediate edge colours (got {mid.sum()} pixels)"
    # The same pole: the AA image's mean coverage matches the aliased one's within a few percent.
    assert abs(levels[4].mean() - levels[1].mean()) < 0.05 * 255


def test_data_outputs_stay_exact_at_pixel_centres_under_msaa():
    scene, cam, sun = _demo()
    data = [o for o in ("depth", "normal", "visibility", "cascade", "instance_id", "material_id", "albedo")
            if o in wc.outputs.OUTPUTS]
    outs = ("color", "hdr", *data)
    ref = _renderer(64, 48, msaa=1, environment=None, dither=False).render(scene, cam, [sun], outputs=outs)
    aa = _renderer(64, 48, msaa=4, environment="sky").render(scene, cam, [sun], outputs=outs)
    for name in data:
        np.testing.assert_array_equal(getattr(aa, name), getattr(ref, name), err_msg=name)
    assert np.any(aa.color != ref.color)


def test_accumulated_jitter_converges_to_a_supersampled_reference():
    scene, cam = _pole_scene(), _front_camera()
    scene.add(wc.sphere(0.5), wc.Material(base_color=(0.9, 0.5, 0.2, 1.0), roughness=0.6), translate(0.8, 0.4, 0))
    sun = wc.DirectionalLight(direction=(-0.3, -0.5, -1.0), intensity=2.0, cast_shadows=False)
    opts = dict(msaa=1, environment=None, dither=False, ambient_sky=(0.3, 0.3, 0.3), ambient_ground=(0.1, 0.1, 0.1),
                background=(1.0, 1.0, 1.0, 1.0))
    n = 24
    big = _renderer(4 * n, 4 * n, **opts).render(scene, cam, [sun], shadows=None, outputs=("hdr",)).hdr
    reference = big.reshape(n, 4, n, 4, 3).mean(axis=(1, 3))  # 16 samples per pixel on a 4x4 grid
    r = _renderer(n, n, **opts)
    errors = {}
    for count in (1, 4, 16, 64):
        frame = r.render(scene, cam, [sun], shadows=None, outputs=("hdr", "depth"), accumulate=count, seed=0)
        errors[count] = float(np.abs(frame.hdr - reference).mean())
        # The data outputs of an accumulation are the unjittered pixel centres.
        single = r.render(scene, cam, [sun], shadows=None, outputs=("depth",))
        np.testing.assert_array_equal(frame.depth, single.depth)
    assert errors[4] < 0.7 * errors[1] and errors[16] < 0.7 * errors[4] and errors[64] < errors[16], errors
    # Without jitter the accumulation is the aliased image.
    still = r.render(scene, cam, [sun], shadows=None, outputs=("hdr",), accumulate=4, jitter_pixels=False).hdr
    assert float(np.abs(still - reference).mean()) > 2 * errors[16]


def test_subpixel_offsets_are_low_discrepancy_and_seeded():
    a, b = subpixel_offsets(16, 0), subpixel_offsets(16, 5)
    assert a.shape == (16, 2) and np.all(np.abs(a) <= 0.5) and not np.allclose(a, b)
    np.testing.assert_array_equal(a, subpixel_offsets(16, 0))
    # Low discrepancy: each quarter of the pixel gets 4 +- 1 of the 16 (uniform random points often get 1 or 7).
    for pts in (a, b):
        quads = (pts[:, 0] > 0).astype(int) * 2 + (pts[:, 1] > 0)
        assert np.all(np.abs(np.bincount(quads, minlength=4) - 4) <= 1)


# ---- environment lighting -----------------------------------------------------------------------------------

@pytest.mark.parametrize("roughness, metallic", [(1.0, 0.0), (0.5, 0.0), (0.6, 1.0)])
def test_white_furnace(roughness, metallic):
    """A white sphere in a uniform white environment reflects radiance 1 everywhere (energy conservation with
    multiple-scattering compensation); the dielectric is the issue's test, the metal a bonus."""
    scene = wc.Scene()
    scene.add(wc.sphere(1.0), wc.Material(base_color=(1, 1, 1, 1), roughness=roughness, metallic=metallic))
    r = _renderer(64, 64, msaa=4, environment=wc.Environment.uniform((1, 1, 1)), dither=False)
    frame = r.render(scene, _front_camera(distance=3.2), [], shadows=None, outputs=("hdr", "depth"))
    covered = np.isfinite(frame.depth)
    assert covered.sum() > 1000
    error = np.abs(frame.hdr[covered] - 1.0)
    assert error.max() < 0.02, f"furnace: worst {error.max():.4f}, mean {error.mean():.5f}"


def _spot_map(direction, rows=128, size_deg=4.0):
    """A dim grey map with one bright red spot toward ``direction``."""
    dirs = equirect_directions(rows, 2 * rows)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    m = np.full((rows, 2 * rows, 3), 0.05, np.float32)
    spot = dirs @ d > math.cos(math.radians(size_deg))
    m[spot] = (20.0, 0.0, 0.0)
    return m


def test_mirror_sphere_reflects_the_environment_direction_at_the_right_pixel():
    target = np.array([0.5, 0.6, 0.62])
    target /= np.linalg.norm(target)
    env = wc.Environment.from_equirect(_spot_map(target), specular_size=128)
    scene = wc.Scene()
    scene.add(wc.sphere(1.0, segments=96, rings=48), wc.Material(base_color=(1, 1, 1, 1), roughness=0.0,
                                                                 metallic=1.0))
    cam = _front_camera(distance=4.0, fov=35.0)
    w = h = 96
    r = _renderer(w, h, msaa=1, environment=env, dither=False)
    frame = r.render(scene, cam, [], shadows=None, outputs=("hdr", "depth", "normal"))
    red = np.where(np.isfinite(frame.depth), frame.hdr[..., 0] - frame.hdr[..., 1], -1)
    py, px = np.unravel_index(np.argmax(red), red.shape)
    # The reflection direction at that pixel's centre, from the camera ray and the rendered (exact) normal.
    ndc = np.array([(px + 0.5) / w * 2 - 1, 1 - (py + 0.5) / h * 2])
    inv = cam.inv_view_projection
    near = inv @ np.array([*ndc, 1.0, 1.0])
    far = inv @ np.array([*ndc, 0.5, 1.0])
    ray = far[:3] / far[3] - near[:3] / near[3]
    ray /= np.linalg.norm(ray)
    n = frame.normal[py, px] / np.linalg.norm(frame.normal[py, px])
    reflected = ray - 2 * np.dot(ray, n) * n
    angle = math.degrees(math.acos(np.clip(reflected @ target, -1, 1)))
    assert angle < 4.0, f"brightest red at pixel {(px, py)} reflects {reflected}, {angle:.1f} deg off the spot"


def test_sky_brightest_direction_is_the_sun():
    env = wc.Environment.sky()
    for az, el in ((0.3, 10.0), (2.0, 38.0), (4.0, 70.0)):
        travel = wc.sun_direction(az, math.radians(el))
        got = env.brightest_direction(travel)
        assert math.degrees(math.acos(np.clip(got @ -travel, -1, 1))) < 2.0, (az, el, got)
    # And preetham_sky's own maximum, on a fine grid around the sun, is at the sun.
    to_sun = -wc.sun_direction(1.0, math.radians(30.0))
    dirs = equirect_directions(256, 512)
    lum = preetham_sky(dirs, to_sun, 3.0) @ np.array([0.2126, 0.7152, 0.0722])
    best = dirs[np.unravel_index(np.argmax(lum), lum.shape)]
    assert math.degrees(math.acos(np.clip(best @ to_sun, -1, 1))) < 1.0


def test_sky_follows_the_primary_light_and_shows_its_sun_disc():
    scene = wc.Scene()
    travel = wc.sun_direction(0.0, math.radians(20.0))  # the sun straight ahead of a camera looking along -Z
    sun = wc.DirectionalLight(direction=travel, intensity=3.0)
    cam = wc.Camera(position=(0, 0, 0), pitch=math.radians(20.0), fov=math.radians(30.0), aspect=1.0)
    r = _renderer(48, 48, msaa=1, environment="sky", dither=False)
    frame = r.render(scene, cam, [sun], shadows=None, outputs=("hdr",))
    lum = frame.hdr @ np.array([0.2126, 0.7152, 0.0722])
    py, px = np.unravel_index(np.argmax(lum), lum.shape)
    assert abs(px - 23.5) <= 1.5 and abs(py - 23.5) <= 1.5, (px, py)
    built = r.environment_pass.environments_built
    r.render(scene, cam, [sun], shadows=None)
    assert r.environment_pass.environments_built == built, "a still sun reuses the prefiltered sky"
    sun.direction = wc.sun_direction(1.0, math.radians(40.0))
    moved = r.render(scene, cam, [sun], shadows=None, outputs=("hdr",))
    assert r.environment_pass.environments_built == built + 1, "a moved sun gives a new sky"
    assert not np.allclose(moved.hdr, frame.hdr)


def test_environment_lights_metals_and_the_hemisphere_stays_available():
    scene = wc.Scene()
    scene.add(wc.sphere(1.0), wc.Material(base_color=(1.0, 0.78, 0.34, 1.0), metallic=1.0, roughness=0.3))
    cam = _front_camera(distance=3.5)
    sky = _renderer(32, 32, msaa=1, environment="sky", dither=False).render(scene, cam, [], shadows=None,
                                                                              outputs=("hdr", "depth"))
    hemi = _renderer(32, 32, msaa=1, environment=None, dither=False).render(scene, cam, [], shadows=None,
                                                                             outputs=("hdr", "depth"))
    on = np.isfinite(sky.depth)
    assert sky.hdr[on].mean() > 2 * hemi.hdr[on].mean(), "the environment lights a metal sphere"


def test_load_hdr_and_exr_and_extract_the_sun(tmp_path):
    imagecodecs = pytest.importorskip("imagecodecs")
    openexr = pytest.importorskip("OpenEXR")
    rows = 64
    m = np.full((rows, 2 * rows, 3), 0.5, np.float32)
    travel = wc.sun_direction(0.7, math.radians(35.0))
    dirs = equirect_directions(rows, 2 * rows)
    disc = dirs @ -travel > math.cos(math.radians(3.0))
    m[disc] = (4000.0, 3600.0, 3000.0)
    hdr = tmp_path / "sky.hdr"
    hdr.write_bytes(imagecodecs.rgbe_encode(m))
    exr = tmp_path / "sky.exr"
    openexr.File({"compression": openexr.ZIP_COMPRESSION, "type": openexr.scanlineimage}, {"RGB": m}).write(str(exr))
    for path, tol in ((hdr, 0.01), (exr, 0.0)):
        env = wc.Environment.load(path, extract_sun=True)
        got = env.background_map()
        assert got.shape == m.shape and np.allclose(got, m, rtol=tol, atol=tol)
        sun = env.sun
        assert sun is not None
        assert math.degrees(math.acos(np.clip(sun.direction @ travel, -1, 1))) < 1.5
        omega = (2 * math.pi / (2 * rows)) * (math.pi / rows) * np.sin(np.arccos(dirs[..., 1]))
        expected = float(((m[..., 1] - 0.5) * disc * omega).sum() * 0.7152 + ((m[..., 0] - 0.5) * disc * omega).sum()
                         * 0.2126 + ((m[..., 2] - 0.5) * disc * omega).sum() * 0.0722)
        assert sun.intensity == pytest.approx(expected, rel=0.05)
        assert env.lighting_map().max() < 1.0, "the sun is taken out of the lighting map"
    u, v = direction_to_equirect(-travel)
    assert 0 <= u < 1 and 0 <= v <= 1


def test_environment_rotation_turns_the_map():
    travel = np.array([0.0, 0.0, -1.0])
    m = _spot_map(-travel)  # spot straight behind... i.e. toward +Z
    env = wc.Environment.from_equirect(m, rotation=math.pi / 2)
    # Turned a quarter about +Y (-Z toward +X): the spot toward +Z moves to -X.
    assert env.radiance(np.array([[-1.0, 0.0, 0.0]]))[0, 0] > 10
    assert env.radiance(np.array([[0.0, 0.0, 1.0]]))[0, 0] < 1


# ---- output ------------------------------------------------------------------------------------------------

def _gradient_view():
    rows = 64
    v = (np.arange(rows) + 0.5) / rows
    m = np.repeat((0.18 + 0.03 * (1 - v))[:, None, None], 2 * rows, axis=1).repeat(3, axis=2).astype(np.float32)
    env = wc.Environment.from_equirect(m, specular_size=16)
    cam = wc.Camera(position=(0, 0, 0), fov=math.radians(60.0), aspect=1.0)
    return env, cam


def test_dither_removes_banding_and_is_fixed_per_frame_index():
    env, cam = _gradient_view()
    scene = wc.Scene()
    results = {}
    for dither in (False, True):
        r = _renderer(64, 64, msaa=1, environment=env, tonemap="linear", dither=dither)
        f = r.render(scene, cam, [], outputs=("color", "hdr"), frame_index=3)
        results[dither] = f
        if dither:
            again = r.render(scene, cam, [], outputs=("color",), frame_index=3).color
            np.testing.assert_array_equal(again, f.color)
            other = r.render(scene, cam, [], outputs=("color",), frame_index=4).color
            assert np.any(other != f.color)
    hdr = results[True].hdr.astype(np.float64)[..., 1]
    srgb = np.where(hdr <= 0.0031308, hdr * 12.92, 1.055 * np.power(np.clip(hdr, 0, 1), 1 / 2.4) - 0.055) * 255
    plain = results[False].color[..., 1].astype(np.float64)
    dithered = results[True].color[..., 1].astype(np.float64)
    assert np.abs(dithered - srgb).max() <= 1.05, "+-0.5 LSB of noise, then rounding"

    def block_error(img):  # 8x8 block means against the true (unquantised) value
        return np.abs((img - srgb).reshape(8, 8, 8, 8).mean(axis=(1, 3))).mean()

    assert block_error(dithered) < 0.5 * block_error(plain), (block_error(dithered), block_error(plain))


def test_tonemaps_and_exposure_in_ev():
    scene, cam, sun = _demo()
    base = dict(msaa=1, environment=None, dither=False)
    colors = {t: _renderer(32, 24, tonemap=t, **base).render(scene, cam, [sun]).color
              for t in ("aces", "agx", "linear")}
    assert np.any(colors["aces"] != colors["agx"]) and np.any(colors["aces"] != colors["linear"])
    a = _renderer(32, 24, exposure=2.0, **base).render(scene, cam, [sun]).color
    b = _renderer(32, 24, exposure_ev=1.0, **base).render(scene, cam, [sun]).color
    np.testing.assert_array_equal(a, b)
    r = _renderer(8, 8, **base)
    r.exposure_ev = -1.0
    assert r.exposure == 0.5 and r.exposure_ev == -1.0


def test_accumulated_colour_uses_the_tone_map_and_dither():
    scene, cam, sun = _demo()
    r = _renderer(32, 24, msaa=1, environment=None, dither=True, tonemap="agx")
    a = r.render(scene, cam, [sun], accumulate=2, seed=1).color
    np.testing.assert_array_equal(a, r.render(scene, cam, [sun], accumulate=2, seed=1).color)
    r.tonemap = "aces"
    assert np.any(r.render(scene, cam, [sun], accumulate=2, seed=1).color != a)


# ---- validation --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(msaa=2), "msaa must be 1"),
    (dict(msaa=True), "msaa must be 1"),
    (dict(tonemap="filmic"), "tonemap must be one of"),
    (dict(exposure_ev=40), r"exposure_ev must be in \[-24, 24\] stops"),
    (dict(exposure_ev="x"), "exposure_ev"),
    (dict(exposure=2.0, exposure_ev=1.0), "not both"),
    (dict(background="sky"), "background must be 'environment'"),
])
def test_renderer_rejects_bad_quality_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        wc.Renderer(8, 8, **kwargs)


def test_bad_types_and_environment_arguments():
    with pytest.raises(TypeError, match="environment must be"):
        wc.Renderer(8, 8, environment=3)
    with pytest.raises(TypeError, match="dither must be True or False"):
        wc.Renderer(8, 8, dither="yes")
    r = wc.Renderer(8, 8)
    with pytest.raises(TypeError, match="jitter_pixels must be True or False"):
        r.render(wc.Scene(), _front_camera(), [], jitter_pixels=1)
    with pytest.raises(ValueError, match=r"turbidity must be in \[2, 10\]"):
        wc.Environment.sky(turbidity=1.0)
    with pytest.raises(ValueError, match=r"ground_albedo must be in \[0, 1\]"):
        wc.Environment.sky(ground_albedo=2)
    with pytest.raises(TypeError, match="sun_disc must be True or False"):
        wc.Environment.sky(sun_disc="no")
    with pytest.raises(ValueError, match="sun_direction must be None or 3 finite numbers"):
        wc.Environment.sky(sun_direction=(0, 0, 0))
    with pytest.raises(ValueError, match=r"intensity must be in \[0, 1e\+06\]"):
        wc.Environment.uniform((1, 1, 1), intensity=-1)
    with pytest.raises(ValueError, match="rgb must be 3 finite values >= 0"):
        wc.Environment.uniform((-1, 0, 0))
    with pytest.raises(ValueError, match="radiance must be an"):
        wc.Environment.from_equirect(np.zeros((4, 4)))
    with pytest.raises(ValueError, match=r"with H >= 2 and W >= 4, got shape \(2, 2, 3\)"):  # said only '(H, W, 3)'
        wc.Environment.from_equirect(np.zeros((2, 2, 3)))
    with pytest.warns(UserWarning, match="radiance is 5 x 3, not 2:1"):  # stretched in silence before
        wc.Environment.from_equirect(np.zeros((3, 5, 3)))
    with pytest.raises(ValueError, match="specular_size must be one of"):
        wc.Environment.from_equirect(np.zeros((4, 8, 3)), specular_size=100)
    with pytest.raises(ValueError, match="sun_cone must be"):
        wc.Environment.from_equirect(np.zeros((4, 8, 3)), sun_cone=2.0)
    with pytest.raises(FileNotFoundError):
        wc.Environment.load("/nonexistent/map.hdr")
    with pytest.raises(AttributeError, match="immutable"):
        wc.Environment.sky().turbidity = 3


def test_extract_sun_on_a_map_without_one_or_too_bright_says_so():
    """A uniform or black map has no sun: env.sun was None without a word and `render(..., [env.sun])` then failed on
    a NoneType light; a sun brighter than a DirectionalLight's 1e6 failed naming 'intensity', which the caller had
    given as 1 (found by an outside robustness check)."""
    for value in (0.0, 1.0):
        with pytest.warns(UserWarning, match="extract_sun: the map has no region 4x brighter.*env.sun is None") as w:
            assert wc.Environment.from_equirect(np.full((8, 16, 3), value, np.float32), extract_sun=True).sun is None
        assert w[0].filename == __file__  # attributed to the caller, here and through Environment.load
    m = np.ones((16, 32, 3), np.float32)
    m[3, 10] = 1e9
    with pytest.raises(ValueError, match=r"extract_sun: the map's sun has an illuminance of .* \(x intensity 1\), more "
                                         r"than a DirectionalLight's 1e\+06: pass intensity <= "):
        wc.Environment.from_equirect(m, extract_sun=True)
    assert 0.9e6 < wc.Environment.from_equirect(m, extract_sun=True, intensity=0.04).sun.intensity <= 1e6  # as told


def test_extract_sun_warning_through_load_names_the_callers_line(tmp_path):
    openexr = pytest.importorskip("OpenEXR")
    path = tmp_path / "grey.exr"
    grey = np.full((8, 16, 3), 0.5, np.float32)
    header = {"compression": openexr.ZIP_COMPRESSION, "type": openexr.scanlineimage}
    openexr.File(header, {"RGB": grey}).write(str(path))
    with pytest.warns(UserWarning, match="env.sun is None") as w:
        wc.Environment.load(path, extract_sun=True)
    assert w[0].filename == __file__
