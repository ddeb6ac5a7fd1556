"""Matched side-by-side benchmark: wgpu-csm against pygfx 0.17 on the same scene and the same work (issue 10).

Scene (built once from numpy arrays that both renderers receive): a 40 x 40 m ground, N boxes and icospheres
(320 triangles) of 0.8-1.2 m on a jittered grid, sun along normalize(-0.4, -1, -0.3), camera at (0, 8, 20)
looking at the origin, vertical fov 60 degrees, 1280x720, each frame rendered and read back to numpy.

Matched work:

- pygfx: ``pixel_scale=1`` and ``ppaa="none"`` (no supersampling, no post-process AA; we do neither), its one
  directional shadow map made 2048 x 2048 (pygfx 0.17 hard-codes 1024 in ``LightRenderState.__init__``;
  ``_setup_light_resources`` is wrapped to set ``shadow_map_size`` first) and its light frustum sized to
  60 x 60 m (``light.shadow.camera.width/height``). pygfx's ``fov`` is not the vertical one (its projection
  spreads ``2 tan(fov/2)`` over width + height), so it gets the fov that gives the same vertical 60 degrees.
- wgpu-csm: ``Renderer(msaa=1, environment=None, dither=False)`` with a flat background (``MATCHED``: no AA,
  hemisphere ambient as pygfx's ambient light, no dither), 4 cascades of 2048, ``max_distance=60``, the default
  tight fit (and one row with the depth fit, ``fit="depth"``); the camera moves 1 mm each frame (both renderers).
  pygfx draws its shadow map every frame. Ours draws a layer again only where its cascade's box moved
  (``passes/shadow_pass.py``), which a 1 mm step seldom does: those rows keep most maps, and the table says how
  many layers each frame drew. The 'maps redrawn' rows also turn the sun by 1e-4 rad every frame, which moves
  every cascade (checked with ``compute_shadow_cascades``), so every layer is drawn every frame as pygfx's map is:
  those rows are the matched work for the shadow maps. The 'still camera' row keeps every map.

Configurations are interleaved frame by frame (A B C ... A B C ...: each round times ``--frames`` frames of every
configuration in turn, after warm-up frames), so that the machine's drift, which on this shared 2-core machine moves
a frame's time by 20-50 % within a minute, falls on every configuration alike; each of ours renders with its own
Renderer, so that its maps stay as its own previous frame left them. A round's value is the median of its frames,
and ratios are taken within a round. ``--blocks`` times each configuration's frames in one block instead (A A A ...
B B B ...), as rounds of this script did before. The table prints the median over rounds and the min-max range of
ms and of each ratio.

Time to first image: a fresh interpreter (subprocess) builds the N=100 scene and renders + reads back one
frame; from just before the process is spawned to the image in numpy, ours (PCF, 4 cascades) and pygfx
(shadows on), alternating, ``--first-rounds`` times.

Run: ``.venv/bin/python benchmarks/bench_matched.py [--n 100 1000] [--rounds 3] [--frames 20]
[--size 1280x720] [--only ours,pygfx] [--no-first-image] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:  # this checkout's package, not whichever one is installed in the environment
    sys.path.insert(0, ROOT)

import wgpu_csm as wc  # noqa: E402
from wgpu_csm.shadow_epochs import EPOCHS  # noqa: E402

SUN = np.array([-0.4, -1.0, -0.3]) / np.linalg.norm([-0.4, -1.0, -0.3])
EYE = np.array([0.0, 8.0, 20.0])
FOV_DEG = 60.0
NEAR, FAR = 0.1, 1000.0
MAX_DISTANCE = 60.0
MAP_SIZE = 2048
LIGHT_EXTENT = 60.0
STEP = 1e-3  # camera motion per frame, metres
SUN_TURN = 1e-4  # the 'maps redrawn' rows' sun turn per frame, radians (about the y axis)
# Our renderer on pygfx's terms: no MSAA (pygfx: ppaa none, pixel_scale 1), no environment map (pygfx's scene has
# an ambient and a directional light), no dither.
MATCHED = dict(msaa=1, environment=None, background=(0.32, 0.42, 0.58, 1.0), dither=False)


# ---- the scene as plain arrays ---------------------------------------------------------------------------------

def icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Unit-radius icosphere: (positions (V, 3) float32, triangles (F, 3) uint32); 20 * 4**s faces, CCW outward."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
         [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6],
         [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
         [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int, cache=cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new
    return np.array(verts, np.float32), np.array(faces, np.uint32)


def box_arrays() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit box with flat normals: (positions (24, 3), normals (24, 3), triangles (12, 3)), CCW outward."""
    m = wc.box(1.0)
    return m.positions, m.normals, m.indices.reshape(-1, 3)


def scene_arrays(n: int, seed: int = 0) -> dict:
    """Everything both renderers draw, as numpy arrays."""
    rng = np.random.default_rng(seed)
    half = 20.0
    ground_pos = np.array([[-half, 0, -half], [-half, 0, half], [half, 0, half], [half, 0, -half]], np.float32)
    ground_nrm = np.tile(np.array([[0, 1, 0]], np.float32), (4, 1))
    ground = (ground_pos, ground_nrm, np.array([[0, 1, 2], [0, 2, 3]], np.uint32))
    bp, bn, bi = box_arrays()
    sp, si = icosphere(2)
    side = max(1, math.ceil(math.sqrt(n)))
    spacing = 36.0 / side
    cells = np.arange(n)
    gx = (cells % side - (side - 1) / 2.0) * spacing
    gz = (cells // side - (side - 1) / 2.0) * spacing
    size = rng.uniform(0.8, 1.2, n)
    jitter = rng.uniform(-0.5, 0.5, (n, 2)) * np.maximum(spacing - size[:, None], 0.0)
    yaw = rng.uniform(0, 2 * math.pi, n)
    kind = cells % 2  # 0 box, 1 icosphere
    colour = rng.integers(0, 3, n)
    transforms = np.zeros((n, 4, 4))
    c, s = np.cos(yaw), np.sin(yaw)
    # box: edge = size (unit box scaled); sphere: diameter = size (unit-radius sphere scaled by size / 2)
    scale = np.where(kind == 0, size, size / 2.0)
    transforms[:, 0, 0], transforms[:, 0, 2] = c * scale, s * scale
    transforms[:, 2, 0], transforms[:, 2, 2] = -s * scale, c * scale
    transforms[:, 1, 1] = scale
    transforms[:, 0, 3] = gx + jitter[:, 0]
    transforms[:, 1, 3] = size / 2.0
    transforms[:, 2, 3] = gz + jitter[:, 1]
    transforms[:, 3, 3] = 1.0
    return {
        "ground": ground,
        "box": (bp, bn, bi),
        "sphere": (sp, sp.copy(), si),
        "kind": kind,
        "colour": colour,
        "transforms": transforms,
        "palette": np.array([[0.8, 0.3, 0.2, 1.0], [0.2, 0.5, 0.8, 1.0], [0.85, 0.75, 0.3, 1.0]]),
        "ground_colour": np.array([0.45, 0.45, 0.42, 1.0]),
    }


def camera_position(frame: int) -> np.ndarray:
    """The camera alternates between two positions 1 mm apart."""
    return EYE + np.array([STEP if frame % 2 else 0.0, 0.0, 0.0])


# ---- wgpu-csm ------------------------------------------------------------------------------------------------

def ours_scene(a: dict, wc=wc) -> wc.Scene:
    """``wc``: the wgpu_csm module to build with (benchmarks/ab_versions.py passes another version's)."""
    scene = wc.Scene()
    gp, gn, gi = a["ground"]
    scene.add(wc.Mesh(gp, gi, gn, name="ground"), wc.Material(base_color=tuple(a["ground_colour"]), roughness=0.9))
    meshes = [wc.Mesh(p, i, nrm, name=name) for name, (p, nrm, i) in (("box", a["box"]), ("icosphere", a["sphere"]))]
    mats = [wc.Material(base_color=tuple(c), roughness=0.6) for c in a["palette"]]
    for k, col, t in zip(a["kind"], a["colour"], a["transforms"], strict=True):
        scene.add(meshes[int(k)], mats[int(col)], t)
    return scene


def ours_camera(w: int, h: int, frame: int = 0, wc=wc) -> wc.Camera:
    cam = wc.Camera(position=camera_position(frame), fov=math.radians(FOV_DEG), near=NEAR, far=FAR, aspect=w / h)
    cam.look_at((0.0, 0.0, 0.0))
    return cam


def turned_sun(frame: int) -> np.ndarray:
    """The 'maps redrawn' rows' sun: SUN on even frames, turned by SUN_TURN about +y on odd ones."""
    a = SUN_TURN if frame % 2 else 0.0
    c, s = math.cos(a), math.sin(a)
    return np.array([c * SUN[0] + s * SUN[2], SUN[1], -s * SUN[0] + c * SUN[2]])


def ours_configs(wc=wc) -> list[tuple[str, wc.ShadowConfig | None, str]]:
    """(row name, config, motion: 'still', 'camera' (1 mm a frame) or 'camera+sun' (and the sun turning))."""
    def cfg(**kw):
        return wc.ShadowConfig(resolution=MAP_SIZE, max_distance=MAX_DISTANCE, **kw)

    return [
        ("ours shadows off", None, "camera"),
        ("ours hard, 4 cascades", cfg(shadow_mode="hard"), "camera"),
        ("ours hard, 4 cascades, maps redrawn", cfg(shadow_mode="hard"), "camera+sun"),
        ("ours PCF r=1, 4 cascades", cfg(pcf_radius=1), "camera"),
        ("ours PCF r=1, 4 cascades, maps redrawn", cfg(pcf_radius=1), "camera+sun"),
        ("ours PCF r=1, 4 cascades, depth fit", cfg(pcf_radius=1, fit="depth"), "camera"),
        ("ours PCF r=1, 4 cascades, still camera", cfg(pcf_radius=1), "still"),
        ("ours PCF r=1, 1 cascade", cfg(pcf_radius=1, cascade_count=1), "camera"),
        ("ours PCSS medium, 4 cascades", cfg(shadow_mode="pcss", pcss_quality="medium"), "camera"),
    ]


def ours_runner(scene: wc.Scene, renderer, config, motion, w: int, h: int, wc=wc):
    """A function rendering (and reading back) one frame of ``motion`` (ours_configs); its ``maps_drawn`` lists the
    shadow-map layers each frame drew. (``motion`` True / False: 'camera' / 'still', as older callers pass.)"""
    motion = {True: "camera", False: "still"}.get(motion, motion)
    cams = [ours_camera(w, h, 0, wc), ours_camera(w, h, 1, wc)]
    suns = [wc.DirectionalLight(direction=turned_sun(k if motion == "camera+sun" else 0)) for k in (0, 1)]
    if motion == "camera+sun" and config is not None:
        # Every layer's matrix must change between the two frames, or the renderer would keep some maps.
        a, b = (wc.compute_shadow_cascades(c, s.direction, config, scene.aabb).view_proj
                for c, s in zip(cams, suns, strict=True))
        if any(np.array_equal(x, y) for x, y in zip(a, b, strict=True)):
            raise RuntimeError("the sun's turn leaves a cascade unchanged; its map would not be redrawn")
    state = [0]

    def frame():
        k = state[0] % 2 if motion != "still" else 0
        state[0] += 1
        f = renderer.render(scene, cams[k], [suns[k]], shadows=config)
        img = f.color
        assert img.shape[:2] == (h, w)
        frame.maps_drawn.append(getattr(f, "timings", {}).get("shadow_maps_drawn", 0))

    frame.maps_drawn = []

    return frame


# ---- pygfx ---------------------------------------------------------------------------------------------------

def patch_pygfx_map_size(size: int) -> None:
    """pygfx 0.17 fixes its shadow maps at 1024 in LightRenderState.__init__; set the size before they are made."""
    from pygfx.renderers.wgpu.engine.renderstate import LightRenderState

    if getattr(LightRenderState, "_bench_map_size", None) == size:
        return
    orig = getattr(LightRenderState, "_bench_orig_setup", LightRenderState._setup_light_resources)

    def setup(self):
        self.shadow_map_size = (size, size)
        orig(self)

    LightRenderState._bench_orig_setup = orig
    LightRenderState._setup_light_resources = setup
    LightRenderState._bench_map_size = size


def pygfx_fov_deg(vertical_deg: float, aspect: float) -> float:
    """pygfx's fov giving this vertical fov: it spreads 2 near tan(fov/2) over (1 + aspect) / 2 heights."""
    return math.degrees(2.0 * math.atan(math.tan(math.radians(vertical_deg) / 2.0) * (1.0 + aspect) / 2.0))


def pygfx_runner(a: dict, shadows: bool, w: int, h: int, keep: list | None = None):
    import pygfx as gfx
    from rendercanvas.offscreen import RenderCanvas

    patch_pygfx_map_size(MAP_SIZE)
    canvas = RenderCanvas(size=(w, h), pixel_ratio=1)
    renderer = gfx.WgpuRenderer(canvas, pixel_scale=1, ppaa="none")
    root = gfx.Scene()

    def geometry(arrs):
        p, nrm, i = arrs
        return gfx.Geometry(positions=np.ascontiguousarray(p, np.float32),
                            normals=np.ascontiguousarray(nrm, np.float32), indices=np.ascontiguousarray(i, np.uint32))

    ground = gfx.Mesh(geometry(a["ground"]), gfx.MeshStandardMaterial(color=tuple(a["ground_colour"]), roughness=0.9,
                                                                       metalness=0.0))
    ground.cast_shadow = ground.receive_shadow = shadows
    root.add(ground)
    geos = [geometry(a["box"]), geometry(a["sphere"])]
    mats = [gfx.MeshStandardMaterial(color=tuple(c), roughness=0.6, metalness=0.0) for c in a["palette"]]
    for k, col, t in zip(a["kind"], a["colour"], a["transforms"], strict=True):
        obj = gfx.Mesh(geos[int(k)], mats[int(col)])
        obj.local.matrix = t
        obj.cast_shadow = obj.receive_shadow = shadows
        root.add(obj)
    light = gfx.DirectionalLight(intensity=3.0)
    light.local.position = -SUN * LIGHT_EXTENT / 2.0
    light.target.local.position = (0.0, 0.0, 0.0)
    light.cast_shadow = shadows
    light.shadow.camera.width = light.shadow.camera.height = LIGHT_EXTENT
    root.add(light, light.target, gfx.AmbientLight(intensity=0.3))
    camera = gfx.PerspectiveCamera(pygfx_fov_deg(FOV_DEG, w / h), w / h, depth_range=(NEAR, FAR))
    state = [0]

    def draw():
        camera.local.position = tuple(camera_position(state[0]))
        camera.look_at((0.0, 0.0, 0.0))
        renderer.render(root, camera)

    canvas.request_draw(draw)

    def frame():
        state[0] += 1
        img = np.asarray(canvas.draw())
        assert img.shape[:2] == (h, w)
        if keep is not None:
            keep[:] = [img]

    return frame


# ---- timing --------------------------------------------------------------------------------------------------

def median_ms(fn, frames: int, warmup: int = 2) -> float:
    return measure(fn, frames, warmup)[0]


def measure(fn, frames: int, warmup: int = 2) -> tuple[float, float]:
    """(median wall ms, median process CPU ms) per frame. The CPU time counts every thread of this process,
    lavapipe's rasteriser threads included, so it is the work done whatever else the shared machine runs."""
    for _ in range(warmup):
        fn()
    if hasattr(fn, "maps_drawn"):  # count the timed frames only
        fn.maps_drawn.clear()
    wall, cpu = [], []
    for _ in range(frames):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


def fmt_range(values) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.2f}-{hi:.2f}"


def fmt_ms(values) -> str:
    lo, hi = min(values), max(values)
    return f"{statistics.median(values):.0f} ({lo:.0f}-{hi:.0f})"


def measure_interleaved(runners, frames: int) -> dict[str, tuple[float, float]]:
    """Per runner, (median wall ms, median process CPU ms) of ``frames`` frames timed in turn with the others'."""
    for _, fn in runners:  # a warm-up frame each, right before the timed ones
        fn()
        if hasattr(fn, "maps_drawn"):
            fn.maps_drawn.clear()
    wall: dict[str, list[float]] = {name: [] for name, _ in runners}
    cpu: dict[str, list[float]] = {name: [] for name, _ in runners}
    for _ in range(frames):
        for name, fn in runners:
            t, c = time.perf_counter(), time.process_time()
            fn()
            wall[name].append(time.perf_counter() - t)
            cpu[name].append(time.process_time() - c)
    return {name: (1e3 * statistics.median(wall[name]), 1e3 * statistics.median(cpu[name])) for name, _ in runners}


def run_table(n: int, rounds: int, frames: int, w: int, h: int, only: set[str],
              interleave: bool = True) -> tuple[dict, dict]:
    """Per configuration, the per-round medians: (wall ms, process CPU ms)."""
    a = scene_arrays(n)
    runners: list[tuple[str, object]] = []
    if "pygfx" in only:
        try:
            import pygfx  # noqa: F401
        except ImportError:
            print("  pygfx not installed (pip install -e '.[bench]'): its rows are skipped")
        else:
            runners += [("pygfx shadows on", pygfx_runner(a, True, w, h)),
                        ("pygfx shadows off", pygfx_runner(a, False, w, h))]
    if "ours" in only:
        scene = ours_scene(a)
        shared = None if interleave else wc.Renderer(w, h, **MATCHED)
        for name, cfg, motion in ours_configs():
            renderer = wc.Renderer(w, h, **MATCHED) if interleave else shared
            runners.append((name, ours_runner(scene, renderer, cfg, motion, w, h)))
    times: dict[str, list[float]] = {name: [] for name, _ in runners}
    cpu: dict[str, list[float]] = {name: [] for name, _ in runners}
    # Pipelines and the driver's per-state shader variants are built here; ours over a full cycle of shadow-map depth
    # epochs, whose caster pipelines differ in their bias clamp (shadow_epochs.stored_clamp_exponent).
    for name, fn in runners:
        for _ in range(3 if name.startswith("pygfx") else EPOCHS + 2):
            fn()
    for r in range(rounds):
        if interleave:
            for name, (wall, c) in measure_interleaved(runners, frames).items():
                times[name].append(wall)
                cpu[name].append(c)
        else:
            for name, fn in runners:
                wall, c = measure(fn, frames)
                times[name].append(wall)
                cpu[name].append(c)
        print(f"  N={n} round {r + 1}/{rounds}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in times.items()),
              flush=True)
    drawn = {name: statistics.mean(fn.maps_drawn) for name, fn in runners
             if getattr(fn, "maps_drawn", None) and name != "ours shadows off"}
    print(f"  N={n} shadow-map layers drawn per frame (mean over the timed frames): "
          + ", ".join(f"{k} {v:.2f}" for k, v in drawn.items()), flush=True)
    return times, cpu


def print_table(n: int, times: dict[str, list[float]], cpu: dict[str, list[float]]) -> None:
    base_p = times.get("pygfx shadows on")
    base_p_off = times.get("pygfx shadows off")
    base_o = times.get("ours shadows off")
    print(f"\nN={n}: ms = median over rounds (min-max); ratios per round, min-max over rounds")
    print("| config | ms | / pygfx shadows on | / pygfx shadows off | / our shadows off | process CPU ms |")
    print("|---|---|---|---|---|---|")
    for name, v in times.items():
        cols = [fmt_ms(v)]
        for base in (base_p, base_p_off, base_o):
            if base is None or base is v:
                cols.append("-" if base is None else "1.00")
            else:
                cols.append(fmt_range([x / b for x, b in zip(v, base, strict=True)]))
        cols.append(fmt_ms(cpu[name]))
        print(f"| {name} | " + " | ".join(cols) + " |")
    pcf = times.get("ours PCF r=1, 4 cascades")
    pcss = times.get("ours PCSS medium, 4 cascades")
    if pcf and pcss:  # the same motion, the same maps kept
        print(f"PCSS medium / PCF r=1 (4 cascades): {fmt_range([x / b for x, b in zip(pcss, pcf, strict=True)])}")


# ---- time to first image -------------------------------------------------------------------------------------

def first_image_child(who: str, w: int, h: int) -> None:
    """Run in a fresh process: build the N=100 scene, render and read back one frame, print the wall time."""
    a = scene_arrays(100)
    if who == "ours":
        renderer = wc.Renderer(w, h, **MATCHED)
        cfg = wc.ShadowConfig(resolution=MAP_SIZE, max_distance=MAX_DISTANCE)
        img = renderer.render(ours_scene(a), ours_camera(w, h), [wc.DirectionalLight(direction=SUN)],
                              shadows=cfg).color
        assert img.shape[:2] == (h, w)
    else:
        pygfx_runner(a, True, w, h)()
    print(f"FIRST_IMAGE_AT {time.time():.6f}")


def first_image_seconds(who: str, w: int, h: int) -> float:
    t0 = time.time()
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--first-image-child", who, "--size", f"{w}x{h}"],
                         capture_output=True, text=True, check=True)
    stamp = [ln for ln in out.stdout.splitlines() if ln.startswith("FIRST_IMAGE_AT")][-1]
    return float(stamp.split()[1]) - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[100, 1000], help="object counts (default 100 1000)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=20, help="frames per configuration per round (median)")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--only", default="ours,pygfx", help="comma list of 'ours', 'pygfx'")
    ap.add_argument("--first-rounds", type=int, default=3, help="fresh processes per renderer for the first image")
    ap.add_argument("--no-first-image", action="store_true")
    ap.add_argument("--blocks", action="store_true",
                    help="time each configuration's frames in one block instead of interleaved frame by frame")
    ap.add_argument("--json", help="also write all per-round values to this JSON file")
    ap.add_argument("--first-image-child", choices=("ours", "pygfx"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    if args.first_image_child:
        first_image_child(args.first_image_child, w, h)
        return 0
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    results: dict = {"size": [w, h], "frames": args.frames, "rounds": args.rounds, "interleaved": not args.blocks,
                     "tables": {}}

    from wgpu_csm.renderer import Renderer

    print(f"device: {Renderer(64, 64).adapter_summary}; {w}x{h}; {args.rounds} rounds x {args.frames} frames, "
          f"render + readback to numpy; configurations {'in blocks' if args.blocks else 'interleaved frame by frame'}")
    if not args.no_first_image:
        firsts: dict[str, list[float]] = {k: [] for k in ("ours", "pygfx") if k in only}
        for _ in range(args.first_rounds):
            for who in firsts:
                firsts[who].append(first_image_seconds(who, w, h))
        print("\ntime to first image from process start (N=100, PCF 4 cascades / pygfx shadows on):")
        for who, v in firsts.items():
            print(f"  {who:6s} {statistics.median(v):.2f} s ({min(v):.2f}-{max(v):.2f})")
        results["first_image_s"] = firsts
    for n in args.n:
        times, cpu = run_table(n, args.rounds, args.frames, w, h, only, interleave=not args.blocks)
        print_table(n, times, cpu)
        results["tables"][str(n)] = {"wall_ms": times, "cpu_ms": cpu}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
