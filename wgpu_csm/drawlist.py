"""Grouping instances into instanced draws, vectorised (no wgpu).

Instances are sorted once per scene version by (alpha mode, double-sided, material, mesh), so that each
(material, mesh) pair is one contiguous group. Per frame, a visibility mask per view (camera, or one
shadow-cascade layer) selects instances; the survivors' ids go into one ``draw_ids`` array and each
non-empty group becomes one ``draw_indexed`` with ``first_instance`` pointing into it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shadow import box_plane_distances, frustum_planes

__all__ = ["DrawGroups", "Draw", "ViewDraws", "build_groups", "cull_view", "screen_cover"]


@dataclass(frozen=True)
class Draw:
    group: int
    first: int  # index into draw_ids (first_instance of the draw)
    count: int  # instance count


@dataclass(frozen=True)
class DrawGroups:
    order: np.ndarray  # (K,) instance ids sorted by group
    group_of_sorted: np.ndarray  # (K,) group index of order[i]
    mesh: np.ndarray  # (G,) mesh id per group
    material: np.ndarray  # (G,) material id per group
    mirrored: np.ndarray  # (G,) the group's transforms mirror (negative determinant): its winding is reversed

    @property
    def count(self) -> int:
        return len(self.mesh)

    def select(self, visible: np.ndarray, ids_out: np.ndarray, start: int) -> tuple[list[Draw], int]:
        """Append the ids of visible instances (grouped) to ``ids_out`` at ``start``; return draws and the new end."""
        keep = visible[self.order]
        ids = self.order[keep]
        n = len(ids)
        ids_out[start : start + n] = ids
        counts = np.bincount(self.group_of_sorted[keep], minlength=self.count)
        firsts = start + np.concatenate([[0], np.cumsum(counts)[:-1]])
        draws = [Draw(int(g), int(firsts[g]), int(counts[g])) for g in np.flatnonzero(counts)]
        return draws, start + n


def build_groups(mesh_ids: np.ndarray, material_ids: np.ndarray, sort_key: np.ndarray,
                 mirrored: np.ndarray | None = None) -> DrawGroups:
    """``sort_key`` (K,) orders the instances' groups (the scene's: alpha mode, then planar meshes after the others,
    then double-sidedness; ``SceneGpu``); ``mirrored`` (K,) marks the instances whose transform has a negative
    determinant, which get groups of their own (their triangles wind the other way on screen, so they cull the
    other face)."""
    mesh_ids = np.asarray(mesh_ids, np.int64)
    material_ids = np.asarray(material_ids, np.int64)
    if len(mesh_ids) == 0:
        empty = np.zeros(0, np.int64)
        return DrawGroups(empty, empty, empty, empty, np.zeros(0, bool))
    flip = np.zeros(len(mesh_ids), np.int64) if mirrored is None else np.asarray(mirrored, bool).astype(np.int64)
    keys = np.stack([np.asarray(sort_key, np.int64), material_ids, mesh_ids, flip], axis=1)
    order = np.lexsort((keys[:, 3], keys[:, 2], keys[:, 1], keys[:, 0]))
    sk = keys[order]
    new_group = np.concatenate([[True], np.any(sk[1:] != sk[:-1], axis=1)])
    group_of_sorted = np.cumsum(new_group) - 1
    starts = np.flatnonzero(new_group)
    return DrawGroups(order, group_of_sorted, sk[starts, 2], sk[starts, 1], sk[starts, 3].astype(bool))


@dataclass(frozen=True)
class ViewDraws:
    """The draws of one view: the camera's, then one list per shadow-map layer, all indexing ``ids``."""

    camera: list[Draw]
    layers: list[list[Draw]]
    ids: np.ndarray  # uint32 instance ids; each Draw's instances are ids[first : first + count]

    @property
    def camera_ids(self) -> np.ndarray:
        """The instances the camera draws (the first ids)."""
        return self.ids[:sum(d.count for d in self.camera)]


EMPTY_DRAWS = ViewDraws([], [], np.zeros(0, np.uint32))


def cull_view(groups: DrawGroups, lo: np.ndarray, hi: np.ndarray, casts_shadow: np.ndarray,
              camera_view_proj: np.ndarray, layer_view_projs, layer_planes=None, layer_volumes=None) -> ViewDraws:
    """Frustum-cull instance boxes (``lo``, ``hi``: (K, 3) world) against the camera and each shadow layer.

    Layers keep only shadow casters (``casts_shadow``: (K,) bool, or one such mask per layer), inside the layer's
    box and inside its extra planes (``layer_planes``: per layer, (P, 4) planes n.p + d >= 0, or None), and whose
    second box (``layer_volumes``: per layer, (planes, vlo, vhi) with (K, 3) boxes, e.g. the casters' shadow
    volumes, or None) is inside those planes. An
    instance may appear in several lists; ``ids`` holds them all, camera first.
    """
    n_layers = len(layer_view_projs)
    if len(lo) == 0:
        return ViewDraws([], [[] for _ in range(n_layers)], np.zeros(0, np.uint32))
    casters = np.broadcast_to(casts_shadow, (n_layers, len(lo)))
    # Every view's planes tested at once (this runs every frame): the camera's box, then each layer's with its
    # extra planes; then the layers' second boxes against theirs.
    boxes = frustum_planes(np.concatenate([np.asarray(camera_view_proj, np.float64)[None],
                                           np.asarray(layer_view_projs, np.float64).reshape(-1, 4, 4)]))
    sets = [boxes[0]] + [boxes[k + 1] if layer_planes is None or not len(layer_planes[k])
                         else np.concatenate([boxes[k + 1], layer_planes[k]]) for k in range(n_layers)]
    outside = outside_any(sets, lo, hi)
    masks = [~outside[0]] + [casters[k] & ~outside[k + 1] for k in range(n_layers)]
    if layer_volumes is not None:
        tested = [k for k in range(n_layers) if layer_volumes[k] is not None and len(layer_volumes[k][0])]
        if tested:
            apart = outside_any([layer_volumes[k][0] for k in tested], [layer_volumes[k][1] for k in tested],
                                 [layer_volumes[k][2] for k in tested])
            for row, k in enumerate(tested):
                masks[k + 1] = masks[k + 1] & ~apart[row]
    ids = np.zeros(int(sum(int(m.sum()) for m in masks)), np.uint32)
    lists, end = [], 0
    for mask in masks:
        draws, end = groups.select(mask, ids, end)
        lists.append(draws)
    return ViewDraws(lists[0], lists[1:], ids)


def screen_cover(view_proj: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Sum over the boxes ``lo``/``hi`` (K, 3) of the share of the screen their projected bounding rectangles cover
    (a box reaching behind the eye counts as the whole screen): an upper bound of the depth complexity they can
    add, for the depth prepass's choice (``ViewPlan.early_z``)."""
    if len(lo) == 0:
        return 0.0
    m = np.asarray(view_proj, np.float64)
    corners = np.stack(np.broadcast_arrays(*[np.where(np.array(b, bool), hi, lo) for b in np.ndindex(2, 2, 2)]),
                       axis=1)  # (K, 8, 3)
    clip = corners @ m[:3, :3].T + m[:3, 3]
    w = corners @ m[3, :3] + m[3, 3]
    front = np.all(w > 1e-9, axis=1)
    ndc = clip[..., :2] / np.where(w > 1e-9, w, 1.0)[..., None]
    span = np.clip(ndc.max(axis=1), -1.0, 1.0) - np.clip(ndc.min(axis=1), -1.0, 1.0)  # (K, 2)
    return float(np.sum(np.where(front, span[:, 0] * span[:, 1] / 4.0, 1.0)))


def outside_any(plane_sets, lo, hi) -> np.ndarray:
    """(S, K) bool: box k (``lo``/``hi`` (K, 3), or one such array per set) lies fully outside any plane of set s
    (``aabbs_outside_planes`` for every set in one product)."""
    starts = np.cumsum([0] + [len(p) for p in plane_sets[:-1]])
    if isinstance(lo, np.ndarray):
        dist = box_plane_distances(np.concatenate(plane_sets), lo, hi)  # (K, P)
    else:  # one box array per set
        dist = np.concatenate([box_plane_distances(p, a, b) for p, a, b in zip(plane_sets, lo, hi, strict=True)],
                              axis=1)
    return np.logical_or.reduceat(dist < 0, starts, axis=1).T
