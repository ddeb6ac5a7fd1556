"""Contact shadows: a small object on a plane gets occlusion at its base that a coarse cascade misses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import translate
from reference import RayReference

import wgpu_csm as wc

W, H = 320, 240


def small_object_scene() -> wc.Scene:
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material())
    s.add(wc.box((0.3, 0.08, 0.3)), wc.Material(base_color=(0.8, 0.2, 0.2, 1)), translate(0, 0.04, 0))
    return s


@pytest.mark.parametrize(("azimuth", "elevation"), [(20, 30), (120, 15)])
def test_contact_shadows_recover_what_a_coarse_cascade_misses(renderers, azimuth, elevation):
    r = renderers(W, H)
    s = small_object_scene()
    cam = wc.Camera(position=(0, 0.8, 1.2), aspect=W / H)
    cam.look_at((0, 0, 0))
    d = wc.sun_direction(math.radians(azimuth), math.radians(elevation))
    sun = wc.DirectionalLight(direction=d)
    shadow_ref = RayReference(s, cam, W, H).visibility(d) < 0.5
    # A 512-texel map over 400 m: texels of ~20-80 cm against an 8 cm tall object (the tight fit without its clip
    # to the casters' footprint: clipped, as the depth fit, the map covers the 30 cm box and misses nothing).
    coarse = wc.ShadowConfig(fit="tight", resolution=512, max_distance=400.0, contact_shadows=True,
                             clip_to_scene=False)
    on = r.render(s, cam, [sun], shadows=coarse, outputs=("contact", "visibility", "hdr"))
    off = r.render(s, cam, [sun], shadows=coarse.replace(contact_shadows=False),
                   outputs=("contact", "visibility", "hdr"))
    csm = on.visibility[0] < 0.5
    contact = on.contact < 0.5
    missed = shadow_ref & ~csm  # occluded points the cascade map calls lit
    assert missed.sum() > 100, "the coarse map must miss part of the shadow for this test to mean anything"
    recovered = (missed & contact).sum() / missed.sum()
    false = (contact & ~shadow_ref).sum() / max(contact.sum(), 1)
    # Measured: 57-73 % of the missed pixels recovered, 0-0.5 % of contact hits outside the reference shadow.
    assert recovered > 0.3, recovered
    assert false < 0.05, false
    # The mask darkens the primary light in the image, and only there; with contact shadows off, nothing.
    assert np.all(off.contact == 1.0)
    np.testing.assert_array_equal(on.visibility, off.visibility)
    darker = on.hdr.sum(axis=-1) < off.hdr.sum(axis=-1) - 1e-3
    assert darker[contact & ~csm].mean() > 0.9
    assert not darker[~contact].any()


def test_contact_settings_are_validated():
    for field, bad in (("contact_steps", 1), ("contact_steps", 100), ("contact_distance", 0.0),
                       ("contact_thickness", 2.0), ("contact_shadows", "on")):
        with pytest.raises(ValueError, match=field):
            wc.ShadowConfig(**{field: bad})


@pytest.mark.parametrize("size", [(160, 90), (480, 270), (960, 540), (1920, 1080)])
def test_lit_faces_get_no_contact_hits_at_any_resolution(size):
    # Before the footprint term, a grazing ground far away speckled (990 of ~78,000 lit pixels at 480x270 with this
    # sun): a ray sample anywhere inside a pixel was compared with the depth at the pixel's centre. Now a hit must
    # lie behind the stored depth by more than the receiver's own depth step across a pixel. Lit = lit by the map,
    # facing the sun (N.L > 0.3); the few contact hits left on such pixels are at shadow edges and contacts (bound
    # 0.05 %: measured <= 10 pixels at 480x270 over 54 suns).
    w, h = size
    scene, cam, _ = wc.demo_view(aspect=w / h)
    r = wc.Renderer(w, h, msaa=1, environment=None, dither=False)
    worst = 0.0
    for az, el in ((80, 41), (-20, 41), (-100, 41), (160, 25)):
        sun = wc.DirectionalLight(direction=wc.sun_direction(math.radians(az), math.radians(el)))
        f = r.render(scene, cam, [sun], shadows=wc.ShadowConfig(shadow_mode="hard", contact_shadows=True),
                     outputs=("contact", "visibility", "normal", "depth"))
        lit = (f.visibility[0] > 0.99) & ((f.normal @ -np.asarray(sun.direction)) > 0.3) & np.isfinite(f.depth)
        worst = max(worst, float((lit & (f.contact < 0.5)).sum() / lit.sum()))
    r.release()
    assert worst < 5e-4, worst
