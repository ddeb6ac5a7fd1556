"""Property-based checks (hypothesis) of every public constructor a user feeds numbers to.

For any arguments, either the constructor raises ValueError or TypeError whose message names an argument that was
given, or the object is valid and a tiny real render with it (32x24, the demo scene) has no NaN in 'hdr'.
Each property draws every argument either from its documented valid range or from a wild pool (None, bools,
strings, NaN, inf, huge and tiny numbers, wrong lengths), so both halves are exercised. Examples are bounded
(30 per property, no deadline: lavapipe renders take ~40 ms) so the file runs in well under a minute.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import wgpu_csm as wc
from wgpu_csm.renderer import MAX_SIZE

# 30 fixed (derandomised) examples per property by default, so every run checks the same inputs; set
# WGPU_CSM_HYPOTHESIS_EXAMPLES=500 for a longer, randomised search.
_DEEP = os.environ.get("WGPU_CSM_HYPOTHESIS_EXAMPLES")
SETTINGS = settings(max_examples=int(_DEEP or 30), deadline=None, suppress_health_check=[HealthCheck.too_slow],
                    derandomize=_DEEP is None, database=None)
W, H = 32, 24

any_float = st.floats(allow_nan=True, allow_infinity=True)
extreme = st.sampled_from([0.0, -0.0, 1e-320, 1e-300, 1e-40, 1e-13, 1e-7, 1e6, 1e15, 1e16, 1e39, 1e200, 1e308,
                           -1e308, float("inf"), float("-inf"), float("nan")])
junk = st.one_of(
    st.none(), st.booleans(), st.text(max_size=4), any_float, extreme,
    st.integers(min_value=-10**30, max_value=10**30),
    st.lists(any_float, max_size=4), st.lists(extreme, min_size=3, max_size=3),
    st.tuples(st.text(max_size=2), st.integers(), any_float),
)


def wild_or(valid: st.SearchStrategy) -> st.SearchStrategy:
    """(is_wild, value): the value from the valid range, or from the wild pool."""
    return st.one_of(valid.map(lambda v: (False, v)), junk.map(lambda v: (True, v)))


def _note(what: str) -> None:
    try:
        event(what)  # hypothesis statistics: how many examples were rejected / rendered
    except Exception:  # noqa: BLE001 - outside @given (the plain test below) there is nothing to record
        pass


def named(exc: Exception, keys) -> set[str]:
    msg = str(exc)
    return {k for k in keys if re.search(rf"(?<![A-Za-z_]){re.escape(k)}(?![A-Za-z_])", msg)}


@pytest.fixture(scope="module")
def scene():
    return wc.demo_scene()


def no_nan_render(renderers, scene, camera=None, lights=None, shadows="default"):
    cam = camera or wc.Camera(position=(0.0, 3.0, 8.0), pitch=-0.3, aspect=W / H)
    lights = lights if lights is not None else [wc.DirectionalLight()]
    _note("rendered")
    f = renderers(W, H).render(scene, cam, lights, shadows=shadows, outputs=("hdr",))
    assert not np.isnan(f.hdr).any(), "NaN in the HDR output"


vec3 = st.tuples(*[st.floats(-50, 50)] * 3)


@st.composite
def camera_args(draw):
    near = draw(st.floats(1e-3, 1.0))
    valid = {
        "position": vec3, "yaw": st.floats(-10, 10), "pitch": st.floats(-1.5, 1.5), "fov": st.floats(0.05, 3.0),
        "near": st.just(near), "far": st.floats(2.0, 1e5).map(lambda k: near * k), "aspect": st.floats(0.1, 10),
    }
    keys = draw(st.sets(st.sampled_from(sorted(valid)), min_size=1))
    args, wild = {}, set()
    all_valid = draw(st.booleans())  # half the examples render, half probe the checks
    for k in sorted(keys):
        if all_valid:
            args[k] = draw(valid[k])
            continue
        is_wild, v = draw(wild_or(valid[k]) if k != "position" else
                          st.one_of(vec3.map(lambda v: (False, v)), junk.map(lambda v: (True, v)),
                                    st.tuples(extreme, extreme, extreme).map(lambda v: (True, v))))
        args[k] = v
        if is_wild:
            wild.add(k)
    return args, wild


@SETTINGS
@given(camera_args())
def test_camera_rejects_with_a_name_or_renders(renderers, scene, drawn):
    args, wild = drawn
    try:
        cam = wc.Camera(**args)
    except (ValueError, TypeError) as exc:
        _note("rejected")
        names = named(exc, args)
        assert names, f"{exc!r} names none of {sorted(args)}"
        assert names & wild or "far" in names, f"{exc!r} blames a valid argument (wild: {sorted(wild)})"
        return
    no_nan_render(renderers, scene, camera=cam)


@st.composite
def light_args(draw):
    unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: max(map(abs, v)) > 1e-3)
    valid = {"direction": unit, "color": st.tuples(*[st.floats(0, 1e6)] * 3), "intensity": st.floats(0, 1e6),
             "cast_shadows": st.booleans()}
    keys = draw(st.sets(st.sampled_from(sorted(valid)), min_size=1))
    args, wild = {}, set()
    all_valid = draw(st.booleans())
    for k in sorted(keys):
        if all_valid:
            args[k] = draw(valid[k])
            continue
        is_wild, v = draw(st.one_of(wild_or(valid[k]), st.tuples(extreme, extreme, extreme).map(lambda v: (True, v))))
        args[k] = v
        if is_wild:
            wild.add(k)
    return args, wild


@SETTINGS
@given(light_args())
def test_light_rejects_with_a_name_or_renders(renderers, scene, drawn):
    args, wild = drawn
    try:
        light = wc.DirectionalLight(**args)
    except (ValueError, TypeError) as exc:
        _note("rejected")
        assert named(exc, args) & wild, f"{exc!r} names no wild argument of {sorted(wild)} (given {args})"
        return
    assert np.linalg.norm(light.direction) == pytest.approx(1.0, abs=1e-12)
    no_nan_render(renderers, scene, lights=[light, wc.DirectionalLight(direction=(0.3, -1, 0.2))])


SHADOW_VALID = {
    "cascade_count": st.integers(1, 4), "split_lambda": st.floats(0, 1),
    "max_distance": st.one_of(st.none(), st.floats(0.01, 1e7)),
    # Larger maps are valid too; they only cost lavapipe time, and the wild pool still reaches them.
    "resolution": st.sampled_from([512, 1024]),
    "pcf_radius": st.integers(0, 5), "shadow_mode": st.sampled_from(["hard", "pcf", "pcss", wc.ShadowMode.PCSS]),
    "slope_bias": st.floats(0, 10), "normal_offset": st.floats(0, 5), "blend_width": st.floats(0, 0.5),
    "distance_fade_width": st.floats(0, 1), "light_angular_diameter": st.floats(1e-6, 0.2),
    "pcss_quality": st.sampled_from(["low", "medium", "high"]), "fit": st.sampled_from(["tight", "stable"]),
    "clip_to_scene": st.booleans(), "caster_cull": st.sampled_from(["auto", "none", "material"]),
    "receiver_plane_bias": st.booleans(), "pcss_blocker_early_out": st.booleans(),
    "contact_shadows": st.booleans(), "contact_steps": st.integers(2, 64), "contact_distance": st.floats(0.01, 10),
    "contact_thickness": st.floats(1e-4, 1),
}


@st.composite
def shadow_args(draw):
    keys = draw(st.sets(st.sampled_from(sorted(SHADOW_VALID)), min_size=1, max_size=6))
    args, wild = {}, set()
    all_valid = draw(st.booleans())
    for k in sorted(keys):
        if all_valid:
            args[k] = draw(SHADOW_VALID[k])
            continue
        pool = st.one_of(junk, st.integers(-3, 5000), st.floats(-2, 2), st.sampled_from(["hard", "soft", "auto"]))
        is_wild, v = draw(st.one_of(SHADOW_VALID[k].map(lambda v: (False, v)), pool.map(lambda v: (True, v))))
        args[k] = v
        if is_wild:
            wild.add(k)
    return args, wild


@SETTINGS
@given(shadow_args())
def test_shadow_config_rejects_with_a_name_or_renders(renderers, scene, drawn):
    args, wild = drawn
    try:
        cfg = wc.ShadowConfig(**args)
    except (ValueError, TypeError) as exc:
        _note("rejected")
        assert named(exc, args) & wild, f"{exc!r} names no wild argument of {sorted(wild)} (given {args})"
        return
    no_nan_render(renderers, scene, shadows=cfg)


size_valid = st.integers(1, 40)
size_wild = st.one_of(st.integers(-3, 0), st.integers(MAX_SIZE + 1, MAX_SIZE + 3), st.floats(1, 40), junk)


@st.composite
def sizes(draw):
    if draw(st.booleans()):  # half the examples: both sides valid (and small, so the render is cheap)
        return (False, draw(size_valid)), (False, draw(size_valid))
    side = st.one_of(size_valid.map(lambda v: (False, v)), size_wild.map(lambda v: (True, v)))
    return draw(side), draw(side)


@SETTINGS
@given(sizes())
def test_renderer_size_rejects_with_a_name_or_renders(renderers, scene, drawn):
    (wild_w, w), (wild_h, h) = drawn
    wild = {n for n, is_wild in (("width", wild_w), ("height", wild_h)) if is_wild}
    try:
        r = wc.Renderer(w, h)
    except (ValueError, TypeError) as exc:
        _note("rejected")
        assert named(exc, ("width", "height")) & wild, f"{exc!r} names no wild size of {sorted(wild)}"
        return
    # Only small valid sizes are drawn (the wild pool's big integers are all above MAX_SIZE), so this is cheap.
    assert (r.width, r.height) == (int(w), int(h))
    _note("rendered")
    cam = wc.Camera(position=(0.0, 3.0, 8.0), pitch=-0.3)
    f = r.render(scene, cam, [wc.DirectionalLight()], outputs=("hdr",))
    assert f.hdr.shape == (int(h), int(w), 3) and not np.isnan(f.hdr).any()


def test_extreme_but_valid_inputs_render_without_nan(renderers, scene):
    """The corners of the documented ranges, together: the brightest light, the longest and shortest planes."""
    light = wc.DirectionalLight(direction=(1e-300, -1e-300, 0), color=(1e6, 1e6, 1e6), intensity=1e6)
    no_nan_render(renderers, scene, lights=[light])
    cam = wc.Camera(position=(0, 3, 8), pitch=-0.3, near=1e-12, far=1e15, fov=math.pi - 1e-6)
    no_nan_render(renderers, scene, camera=cam)
    cam = wc.Camera(position=(0, 3, 8), pitch=-0.3, fov=1e-6)
    no_nan_render(renderers, scene, camera=cam)


def test_view_along_the_light_has_no_nan(renderers, scene):
    # Found by the size property above: wgsl/brdf.wgsl now clamps v.h to [0, 1] before pow(1 - v.h, 5).
    # A 1-pixel-wide image samples the x = 0 column exactly, where the ground point (0, 0, 5) sees the camera at
    # (0, 3, 8) along the default light's reverse direction (0, 0.707, 0.707): v = l, h = l, v.h = 1 + 1 ulp.
    r = renderers(1, 1370)
    f = r.render(scene, wc.Camera(position=(0.0, 3.0, 8.0), pitch=-0.3), [wc.DirectionalLight()], shadows=None,
                 outputs=("hdr",))
    assert not np.isnan(f.hdr).any()


@st.composite
def render_args(draw):
    """Keyword arguments of Renderer.render, each valid or wild (a wild one is always given)."""
    valid = {
        "outputs": st.lists(st.sampled_from(["color", "depth", "hdr", "visibility", "cascade", "instance_id"]),
                            min_size=1, max_size=3),
        "debug_view": st.sampled_from([None, "cascades", "visibility", "normals", "texel_density"]),
        "frame_index": st.one_of(st.none(), st.integers(0, 2**40)),
        "accumulate": st.integers(1, 3),
        "seed": st.integers(0, 2**40),
        "jitter_light": st.booleans(),
        "readback": st.just(True),
    }
    args, wild = {}, set()
    for name, strategy in valid.items():
        if draw(st.booleans()):
            is_wild, value = draw(wild_or(strategy))
            args[name] = value
            if is_wild:
                wild.add(name)
    return args, wild


@SETTINGS
@given(render_args())
def test_render_arguments_reject_with_a_name_or_render(renderers, scene, drawn):
    # The wild pool holds values that are valid for some arguments (None for frame_index, a bool for
    # jitter_light), so the property is the issue's: a refusal names an argument that was given, an acceptance
    # renders without NaN.
    args, wild = drawn
    call = dict(args)
    if "outputs" not in wild:
        call["outputs"] = tuple(dict.fromkeys(("hdr", *args.get("outputs", ()))))
    cam = wc.Camera(position=(0.0, 3.0, 8.0), pitch=-0.3, aspect=W / H)
    try:
        f = renderers(W, H).render(scene, cam, [wc.DirectionalLight()], **call)
    except (ValueError, TypeError) as exc:
        _note("rejected")
        assert named(exc, args), f"{exc!r} names no argument of {sorted(args)}"
        return
    _note("rendered")
    for name, value in f.arrays.items():
        if value.dtype.kind == "f":
            assert not np.isnan(value).any(), f"NaN in {name}"
