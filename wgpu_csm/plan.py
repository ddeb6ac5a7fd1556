"""ViewPlan: everything one frame (or one sub-frame of an accumulation) draws, decided before anything is recorded.

``plan_view`` is a pure function of the scene, camera, lights, shadow config and render settings (no wgpu): it
picks the render origin, the shadow frame (``shadow.plan_shadows``), the culled draw lists
(``drawlist.cull_view``), the targets the forward pass writes and the ones read back. The passes then read the
plan and nothing else, in a fixed order (see ``Renderer``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .bounds import AABB
from .camera import Camera
from .drawlist import EMPTY_DRAWS, ViewDraws, cull_view, outside_any, screen_cover
from .imaging import NO_IMAGING, Imaging
from .light import DirectionalLight
from .outputs import TARGETS, targets_for
from .scene import axis_aligned
from .shadow import (
    ShadowConfig,
    ShadowFrame,
    cascade_depth_ranges,
    filter_reach_texels,
    plan_shadows,
    planes_behind,
    shadow_slots,
    shadow_volume_boxes,
    slice_planes,
    slices_with_receivers,
)
from .shadow_fit import translucent_bounds

__all__ = ["ViewPlan", "plan_view", "render_origin", "ORIGIN_GRID"]

# The render origin is the camera position rounded to this grid (metres): positions on the GPU are then within
# ~ORIGIN_GRID of the camera plus the distance seen, and instance transforms are re-uploaded only when the camera
# crosses a grid line, not on every move. float32 keeps ~3e-5 m steps at 256 m.
ORIGIN_GRID = 256.0
# The depth prepass pays for itself (ViewPlan.early_z) only where the objects' projected boxes cover more than this
# many screens: below, they cannot hide much of one another.
EARLY_Z_MIN_COVER = 1.0


def render_origin(camera_position) -> np.ndarray:
    """The camera position snapped to ORIGIN_GRID (the origin is (0, 0, 0) while the camera is near it)."""
    return np.round(np.asarray(camera_position, np.float64) / ORIGIN_GRID) * ORIGIN_GRID + 0.0


@dataclass(frozen=True)
class ViewPlan:
    camera: Camera  # aspect matched to the image
    origin: np.ndarray  # render origin (world metres), subtracted on the CPU in float64
    lights: tuple[DirectionalLight, ...]
    shadow: ShadowFrame | None  # None: no shadows this frame
    draws: ViewDraws
    forward_targets: frozenset[str]  # targets the forward pass writes (colour always)
    readback: frozenset[str]  # targets copied back to the CPU
    contact: bool  # contact shadows (depth prepass + ray march) this frame
    debug_view: str | None
    frame_index: int
    scene_version: int
    size: tuple[int, int]
    exposure: float
    ambient_sky: np.ndarray
    ambient_ground: np.ndarray
    background: tuple[float, float, float, float]
    subframe: tuple[int, int] | None = None  # (i, n) inside an accumulation of n sub-frames
    imaging: Imaging = NO_IMAGING  # MSAA, sub-pixel jitter, environment, tone map, dither (imaging.py)
    shadow_stats: bool = False  # gather Frame.shadow_stats (docs/design.md, "Depth fit")
    translucent_box: AABB | None = None  # depth fit: world box of the translucent surfaces in view
    idle_layers: frozenset[int] = frozenset()  # shadow layers no visible surface reads (idle_shadow_layers)
    occluder_cover: float = np.inf  # screens the camera's non-planar instances' boxes cover (drawlist.screen_cover)

    @property
    def early_z(self) -> bool:
        """Whether the single-sample forward pass of this frame (the whole frame without MSAA or jitter, else the
        data pass) depth-tests equal against the prepass: each pixel is then shaded once, and fragments hidden by
        nearer ones never run the shading (and the shadow filter). Only where the objects can hide one another
        much (``occluder_cover`` above EARLY_Z_MIN_COVER screens): else the prepass costs more than the overdraw it
        saves, since the forward pass draws planar meshes (a ground) after the objects and the hardware's own
        depth test already skips the ground they hide. Measured on the matched benchmark (PCF, maps redrawn /
        shadows off, prepass dropped against kept): N=100 (cover 0.31) 0.87-0.95x / 0.84-0.89x; N=1000 (cover
        2.95) 1.03-1.05x / 0.88-0.92x, so the prepass stays there."""
        if not self.draws.camera or not (self.occluder_cover > EARLY_Z_MIN_COVER or self._prepass_read):
            return False  # (a prepass drawn for its readers anyway is free to test against)
        return not self.imaging.split_data_pass or bool(self.forward_targets - {"color", "hdr"})

    @property
    def _prepass_read(self) -> bool:
        """Whether something reads the camera's depth prepass: contact shadows, the depth fit, the statistics."""
        return self.contact or self.shadow_stats or (self.shadow is not None and self.shadow.depth_fit is not None)

    @property
    def prepass(self) -> bool:
        """Whether the camera's depth prepass runs: contact shadows, the depth fit and the statistics read it, and
        the forward pass's early-z test."""
        return self._prepass_read or self.early_z


def layer_casters(scene, scene_gpu, directions, lo, hi) -> tuple[np.ndarray, list]:
    """(slots, K) shadow casters per shadow slot (``directions``: each slot's light direction): planes with every
    other instance on their light's side (a ground under the objects) cast nothing under that light and are left
    out of its maps (exact: ``shadow.planes_behind``); and per slot the planes' (facing, behind) of that test, for
    ``caster_boxes`` (None where it was not run). (The plane test is (planes x instances); past a few million
    pairs it would cost more than it saves, and every instance that may cast is kept.)"""
    out = np.repeat(scene_gpu.casts_shadow[None, :], len(directions), axis=0)
    if not 0 < len(scene_gpu.plane_owners) * len(lo) <= 4_000_000:
        return out, [None] * len(directions)
    tol = 1e-6 * max(scene.aabb.diagonal, 1e-30)
    tests = []
    for slot, direction in enumerate(directions):
        facing, behind = planes_behind(scene_gpu.plane_points, scene_gpu.plane_normals, scene_gpu.plane_owners,
                                       lo, hi, direction, tol)
        reaching = np.flatnonzero(np.any(behind, axis=0))
        turned = reaching[~axis_aligned(scene.transforms[reaching, :3, :3])] if len(reaching) else reaching
        if len(turned):
            # A turned instance's box is inflated (a truck's rotated wheels reached 7 cm under the ground that
            # add_ground put under their vertices): its own vertices' box decides (computed once per transform).
            tlo, thi = scene.turned_vertex_boxes(turned)
            behind[:, turned] = planes_behind(scene_gpu.plane_points, scene_gpu.plane_normals, scene_gpu.plane_owners,
                                              tlo, thi, direction, tol, others=turned)[1]
        out[slot, scene_gpu.plane_owners[facing & ~np.any(behind, axis=1)]] = False  # planes_casting_nothing
        tests.append((facing, behind))
    return out, tests


def caster_boxes(scene_gpu, lo, hi, slot_casters, plane_tests) -> list[tuple]:
    """Per shadow slot, its casters' world boxes (lo, hi) and what stands for them in the cascades' footprint
    (``shadow._cascade_footprints``): None, or (lo, hi, owner) where a plane with something reaching behind it
    (a pole through the ground, a foundation below it) is replaced by the boxes it can shadow. Such a plane is
    drawn (its shadow on them is real), but its own box, the whole ground, took every cascade's footprint to the
    scene's size: a railing near the camera on an 800 m ground lost its shadows (IoU 0.13-0.67, found by an
    outside accuracy check). Its shadow falls only on those boxes, which a shadow keeps in light-space XY.
    (Each ``owner`` is a column of the slot's casters, whose per-cascade masks then pick the box.)"""
    out = []
    owners = scene_gpu.plane_owners
    for slot, mask in enumerate(slot_casters):
        ids = np.flatnonzero(mask)
        entry = (lo[mask], hi[mask], None)
        drawn = mask[owners] if len(owners) else np.zeros(0, bool)
        if drawn.any() and plane_tests[slot] is not None:
            facing, behind = (v[drawn] for v in plane_tests[slot])
            planes = owners[drawn][facing]
            if len(planes):
                # A box the plane can shadow follows its own caster column where it casts too (so a cascade takes
                # it only where its slice tests keep it: a receiver inside a slice passes them), else the plane's.
                column = np.full(len(lo), -1, np.int64)
                column[ids] = np.arange(len(ids))
                kept = ~np.isin(ids, planes)
                rows, own = [ids[kept]], [np.flatnonzero(kept)]
                size = np.linalg.norm(hi - lo, axis=1)
                for plane, targets in zip(planes, behind[facing], strict=True):
                    # The plane's shadow falls on each target inside the plane's own light-space footprint too: a
                    # target larger than the plane (the ground behind a wall) is taken by the plane's own box.
                    t = np.flatnonzero(targets)
                    small = t[size[t] < size[plane]]
                    rows.append(small)
                    own.append(np.where(column[small] >= 0, column[small], column[plane]))
                    if len(small) < len(t):
                        rows.append(np.array([plane]))
                        own.append(np.array([column[plane]]))
                rows = np.concatenate(rows)
                entry = (lo[mask], hi[mask], (lo[rows], hi[rows], np.concatenate(own)))
        out.append(entry)
    return out


def slice_caster_tests(camera, shadow, lo, hi, scene_box):
    """Per shadow layer, what a caster (instance boxes ``lo``/``hi``) must pass to shadow its cascade's slice, as
    (box planes, (volume planes, volume lo, volume hi)), or (None, None): its box inside the slice faces the light
    leaves through (``shadow.caster_planes``), and the box of its shadow volume inside the faces the light enters
    through (``shadow.shadow_volume_boxes``). The filter reads texels up to ``margin`` texels from a receiver, so the
    faces are pushed out by that footprint and the volumes run to the edge of ``scene_box`` grown by it (a tap next
    to a receiver on the box's floor reads where the caster's rays pass below the floor). Only for fits whose
    cascade c serves the receivers of slice c (tight, stable): the depth fit moves the slices on the GPU."""
    if shadow is None or shadow.depth_fit is not None:
        return None, None
    config = shadow.config
    margin = filter_reach_texels(config)
    box_planes, volume_tests = [], []
    for sc, direction in zip(shadow.cascades, shadow.directions, strict=True):
        planes = slice_planes(camera, sc, direction, margin, config.blend_width)
        vlo, vhi = shadow_volume_boxes(lo, hi, direction, scene_box.min, scene_box.max,
                                       margin * np.asarray(sc.texel_world_size, np.float64))
        for c, (leaving, entering) in enumerate(planes):
            box_planes.append(leaving)
            volume_tests.append((entering, vlo[c], vhi[c]))
    return box_planes, volume_tests


def slice_caster_masks(box_planes, volume_tests, lo, hi) -> np.ndarray:
    """(layers, K): the instances (boxes ``lo``/``hi``) that pass each layer's slice tests (``slice_caster_tests``):
    inside the faces the light leaves its slice through, and with a shadow volume inside the faces it enters
    through."""
    always = np.array([[0.0, 0.0, 0.0, 1.0]])  # a set without planes leaves every box inside
    masks = ~outside_any([p if len(p) else always for p in box_planes], lo, hi)
    tested = [k for k, (planes, _, _) in enumerate(volume_tests) if len(planes)]
    if tested:
        apart = outside_any([volume_tests[k][0] for k in tested], [volume_tests[k][1] for k in tested],
                            [volume_tests[k][2] for k in tested])
        masks[tested] &= ~apart
    return masks


def plan_view(scene, scene_gpu, camera: Camera, lights, config: ShadowConfig | None, outputs, *, size,
              debug_view, frame_index: int, exposure: float, ambient_sky, ambient_ground, background,
              subframe: tuple[int, int] | None = None, readback: bool = True,
              imaging: Imaging | None = None, shadow_stats: bool = False) -> ViewPlan:
    """The plan of one view. ``scene_gpu`` supplies the draw groups and per-instance shadow-caster flags."""
    lights = tuple(lights)
    slot_casters = None  # (slots, K): what may cast a shadow under each shadow slot's light
    if scene.instance_count:
        lo, hi = scene.instance_aabbs()
        slots = shadow_slots(lights, warn=True) if config is not None else ()
        if slots:
            directions = np.array([lights[i].direction for i in slots], np.float64)
            slot_casters, plane_tests = layer_casters(scene, scene_gpu, directions, lo, hi)
    # The cascades are clipped to the light-space footprint of each light's casters (compute_shadow_cascades).
    aabb = scene.aabb if scene.instance_count else None
    receivers = None if slot_casters is None else (lo, hi)
    boxes = None
    if slot_casters is not None:
        clips = config.clip_to_scene and config.fit.value != "stable"  # else no footprint is taken
        boxes = caster_boxes(scene_gpu, lo, hi, slot_casters, plane_tests) if clips else \
            [(lo[m], hi[m]) for m in slot_casters]
    shadow = plan_shadows(camera, lights, config, aabb, boxes, receivers)
    if scene.instance_count:
        tests = slice_caster_tests(camera, shadow, lo, hi, scene.aabb)
        casters = scene_gpu.casts_shadow
        if shadow is not None:
            casters = np.repeat(slot_casters, shadow.cascade_count, axis=0)
            if shadow.config.clip_to_scene and shadow.config.fit.value != "stable":
                # Fitted again, each cascade to the footprint of the casters that can shadow its slice (a lattice
                # near the camera, not the buildings 100 m away), inside its first box: the tests' margins come from
                # the first fit's texels, no smaller than the second's, so they keep every caster the second fit
                # needs. (With the
                # depth fit, for the tight cascades it starts from and keeps for an empty view; its culling takes
                # no slice tests, since the GPU moves the slices.)
                n = shadow.cascade_count
                tight = tests if tests[0] is not None else slice_caster_tests(
                    camera, dataclasses.replace(shadow, depth_fit=None), lo, hi, scene.aabb)
                fitted = casters & slice_caster_masks(*tight, lo, hi)
                shadow = plan_shadows(camera, lights, config, aabb, boxes, receivers,
                                      [fitted[s * n:(s + 1) * n][:, m] for s, m in enumerate(slot_casters)])
                if tests[0] is not None:
                    casters = fitted
        layers = shadow.cull_view_proj if shadow is not None else ()
        draws = cull_view(scene_gpu.groups, lo, hi, casters, camera.view_projection, layers, *tests)
        seen = draws.camera_ids
        seen = seen[~scene_gpu.planar[seen]]
        cover = screen_cover(camera.view_projection, lo[seen], hi[seen])
    else:
        draws, cover = EMPTY_DRAWS, 0.0
    translucent = None
    idle = idle_shadow_layers(scene, camera, shadow, draws)
    if shadow is not None and shadow.depth_fit is not None:
        translucent = translucent_bounds(scene, scene_gpu, draws)
    wanted = targets_for(outputs)
    forward = {t for t in wanted if TARGETS[t].written_by == "forward"}
    if subframe is None:
        forward |= {"color"}  # the forward pass always draws colour (attachment 0), read back or not
    else:
        # The accumulation averages HDR (and visibility, when asked for) and resolves colour itself.
        forward = (forward - {"color"}) | {"hdr"}
        if subframe[0] < subframe[1] - 1:
            wanted = set()  # only the last sub-frame is read back
    return ViewPlan(
        camera=camera,
        origin=render_origin(camera.position),
        lights=lights,
        shadow=shadow,
        draws=draws,
        forward_targets=frozenset(forward),
        readback=frozenset(wanted) if readback else frozenset(),
        contact=shadow is not None and shadow.config.contact_shadows,
        debug_view=debug_view,
        frame_index=int(frame_index),
        scene_version=scene.version,
        size=tuple(size),
        exposure=exposure,
        ambient_sky=ambient_sky,
        ambient_ground=ambient_ground,
        background=background,
        subframe=subframe,
        imaging=NO_IMAGING if imaging is None else imaging,
        shadow_stats=bool(shadow_stats) and shadow is not None,
        translucent_box=translucent,
        idle_layers=idle,
        occluder_cover=cover,
    )


def idle_shadow_layers(scene, camera, shadow, draws) -> frozenset[int]:
    """Shadow layers whose cascade slice holds none of the camera's drawn surfaces (``shadow.slices_with_receivers``
    on their world boxes): no pixel reads them, so the shadow pass neither clears nor draws them. In a view looking
    down from above, the first cascades often lie wholly in the air between the eye and the nearest surface. Not
    with the depth fit, whose slices the GPU places."""
    if shadow is None or shadow.depth_fit is not None or not draws.camera:
        return frozenset()
    ids = draws.camera_ids
    lo, hi = scene.instance_aabbs()
    lo, hi = lo[ids], hi[ids]
    idle = set()
    for slot, sc in enumerate(shadow.cascades):
        ranges = cascade_depth_ranges(camera.near, sc.splits, shadow.config.blend_width)
        used = slices_with_receivers(camera, ranges, lo, hi)
        idle.update(slot * shadow.cascade_count + c for c in np.flatnonzero(~used))
    return frozenset(idle)
