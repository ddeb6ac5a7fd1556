"""Shadow accuracy against ray-traced visibility on a stress set: a long street, thin casters near the camera, a
scanned mesh (Duck) and a textured model (Milk Truck), each under suns from 60 down to 2.5 degrees.

Prints, per case, the shadow IoU and the share of grossly wrong pixels (|visibility - reference| > 0.5) between
``frame.visibility`` and trimesh/Embree shadow rays from the surface points the camera sees, then the mean IoU and
the worst wrong-pixel rate. Models come from ../shared/assets and are skipped when that folder is absent.

``--compare`` instead measures every cascade fit (tight, stable, depth) at shadow-map resolutions 512, 1024 and
2048 in one run: mean IoU and worst wrong-pixel rate on the stress set and, separately, on a second set of views
where the visible depth range is a small part of the shadow range (``EXTRA``: a plaza seen from 21 m with
max_distance 60 m, a town seen from above, a close-up on a large ground), then the frame time of each fit at
1280x720 (demo scene, camera swaying so the maps are redrawn every frame), interleaved and as a ratio to the
tight fit at the same resolution; and the shimmer of each fit (``benchmarks/shadow_shimmer.py``).

Run: ``.venv/bin/python benchmarks/shadow_accuracy.py [--size 512x288] [--shadow FIELD=VALUE ...] [--compare]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, os.path.join(HERE, ".."))  # this checkout's wgpu_csm, not an installed one

from reference import RayReference, compare  # noqa: E402

import wgpu_csm as wc  # noqa: E402

ASSETS = os.path.join(HERE, "..", "..", "shared", "assets")


def T(x, y, z, ry=0.0):
    t = np.eye(4)
    c, s = math.cos(ry), math.sin(ry)
    t[0, 0], t[0, 2], t[2, 0], t[2, 2] = c, s, -s, c
    t[:3, 3] = (x, y, z)
    return t


def street():
    s = wc.Scene()
    g = wc.Material(base_color=(0.5, 0.5, 0.5, 1))
    s.add(wc.plane((30.0, 400.0)), g, T(0, 0, -150))
    b = wc.box(1.0)
    rng = np.random.default_rng(1)
    for i in range(40):
        for side in (-1, 1):
            h, w = rng.uniform(4, 20), rng.uniform(4, 8)
            s.add(b, g, T(side * 12, h / 2, -i * 9.0) @ np.diag([w, h, 7.0, 1.0]))
    for i in range(30):  # lamp posts
        s.add(wc.box((0.15, 5, 0.15)), g, T(5, 2.5, -i * 12.0 - 3))
    return s, wc.Camera(position=(0, 1.7, 5), pitch=-0.05, far=1000)


def thin_near():
    s = wc.Scene()
    g = wc.Material()
    s.add(wc.plane(30.0), g)
    s.add(wc.box((0.02, 1.5, 0.02)), g, T(0.3, 0.75, 1.0))  # a wire near the camera
    s.add(wc.box((1.0, 0.01, 1.0)), g, T(-0.4, 0.8, 0.5))  # a thin sheet
    vertical = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])
    s.add(wc.plane(0.8), wc.Material(double_sided=True), T(0.6, 0.5, 0.0) @ vertical)  # one single-sided quad
    return s, wc.Camera(position=(0, 1.2, 2.5), pitch=-0.35)


def _with_ground(s, size):
    box = s.aabb
    s.add(wc.plane(size), wc.Material(), T(box.center[0], box.min[1], box.center[2]))
    return box


def duck():
    s = wc.load(os.path.join(ASSETS, "Duck.glb"))
    box = _with_ground(s, float(s.aabb.diagonal * 6))
    cam = wc.Camera(pitch=-0.5)
    cam.focus_on(s.aabb)
    cam.position = cam.position * 0.5 + box.center * 0.5
    return s, cam


def truck():
    s = wc.load(os.path.join(ASSETS, "CesiumMilkTruck.glb"))
    box = _with_ground(s, 60.0)
    cam = wc.Camera(position=(6, 2.0, 6))
    cam.look_at(box.center)
    return s, cam


def plaza():
    """The view of the issue: the camera 21 m from the origin, max_distance 60 m; nothing visible nearer than
    ~9 m, so PSSM's first cascade serves no pixel."""
    s = wc.Scene()
    g = wc.Material(base_color=(0.55, 0.55, 0.5, 1))
    s.add(wc.plane(120.0), g)
    rng = np.random.default_rng(3)
    for _ in range(36):  # columns, benches, railings
        x, z = rng.uniform(-14, 14), rng.uniform(-14, 14)
        s.add(wc.box((0.5, 6.0, 0.5)), g, T(x, 3.0, z))
        s.add(wc.box((2.0, 0.5, 0.6)), g, T(x + 1.5, 0.25, z + 1.0, ry=rng.uniform(0, 3)))
    for i in range(20):
        s.add(wc.box((0.05, 1.0, 0.05)), g, T(-10 + i, 0.5, 8.0))
    s.add(wc.box((20.0, 0.05, 0.05)), g, T(0, 1.0, 8.0))
    s.add(wc.sphere(1.5, 32, 16), g, T(3, 1.5, -3))
    cam = wc.Camera(position=(0, 7.0, 19.8), far=500)
    cam.look_at((0, 0, 0))
    return s, cam, {"max_distance": 60.0}


def town():
    """A grid of houses seen from 40 m up: the visible depth range is 35-90 m of a 250 m shadow range."""
    s = wc.Scene()
    g = wc.Material(base_color=(0.6, 0.55, 0.5, 1))
    s.add(wc.plane(200.0), g)
    b = wc.box(1.0)
    rng = np.random.default_rng(5)
    for i in range(-6, 7):
        for j in range(-6, 7):
            h = rng.uniform(3, 12)
            s.add(b, g, T(i * 14.0, h / 2, j * 14.0, ry=rng.uniform(0, 0.3)) @ np.diag([8.0, h, 8.0, 1.0]))
            s.add(wc.box((0.3, 6.0, 0.3)), g, T(i * 14.0 + 6, 3.0, j * 14.0 + 6))
    cam = wc.Camera(position=(0, 40, 45), far=1000)
    cam.look_at((0, 0, -10))
    return s, cam, {}


def close_up():
    """A lattice 1-2 m in front of the camera on a 300 m ground with far buildings: the depth range is wide, the
    area seen near the camera small."""
    s = wc.Scene()
    g = wc.Material(base_color=(0.5, 0.5, 0.5, 1))
    s.add(wc.plane(300.0), g)
    for i in range(6):
        s.add(wc.box((0.02, 0.8, 0.02)), g, T(-0.5 + 0.2 * i, 0.4, -1.5))
        s.add(wc.box((1.2, 0.02, 0.02)), g, T(0.0, 0.1 + 0.13 * i, -1.5))
    s.add(wc.box((0.6, 0.6, 0.6)), g, T(0.9, 0.3, -2.5))
    for i in range(8):
        s.add(wc.box((10.0, 25.0, 10.0)), g, T(-60 + 16 * i, 12.5, -120))
    cam = wc.Camera(position=(0, 1.1, 0.3), pitch=-0.3, far=1000)
    return s, cam, {}


EXTRA = [("plaza", plaza), ("town", town), ("close_up", close_up)]
SUNS = ((30, 60), (100, 20), (200, 6), (300, 2.5))


def stress_cases():
    cases = [("street", street), ("thin_near", thin_near)]
    if os.path.isdir(ASSETS):
        cases += [("duck", duck), ("truck", truck)]
    return cases


def _build(build):
    made = build()
    return made if len(made) == 3 else (*made, {})


def prepare(cases, w, h):
    """(name, scene, camera, config overrides, ray reference) per case."""
    out = []
    for name, build in cases:
        scene, cam, overrides = _build(build)
        cam.aspect = w / h
        out.append((name, scene, cam, overrides, RayReference(scene, cam, w, h)))
    return out


def accuracy(r, prepared, cfg, verbose=False) -> tuple[float, float]:
    """Mean IoU and worst wrong-pixel rate of ``cfg`` over the prepared cases and SUNS."""
    ious, worst = [], 0.0
    for name, scene, cam, overrides, ref in prepared:
        case_cfg = cfg.replace(**overrides) if overrides else cfg
        for az, el in SUNS:
            d = wc.sun_direction(math.radians(az), math.radians(el))
            f = r.render(scene, cam, [wc.DirectionalLight(direction=d)], shadows=case_cfg, outputs=("visibility",))
            c = compare(f.visibility[0], ref.visibility(d))
            ious.append(c["iou"])
            worst = max(worst, c["wrong_rate"])
            if verbose:
                print(f"{name:10s} sun az {az:3d} el {el:4.1f}  IoU {c['iou']:.4f}  "
                      f"wrong {c['wrong_rate'] * 100:.3f} %  (false shadow {c['false_shadow'] * 100:.3f} %, "
                      f"false light {c['false_lit'] * 100:.3f} %)")
    return float(np.mean(ious)), worst


FITS = ("tight", "stable", "depth")
RESOLUTIONS = (512, 1024, 2048)


def frame_times(base: wc.ShadowConfig, rounds: int, size=(1280, 720)) -> dict:
    """Per (fit, resolution) on the demo scene (the renderer's defaults, colour read back, maps redrawn: the
    camera sways): (median, min, max) wall seconds per frame and the median CPU seconds of this process (the
    driver's threads included: on a CPU adapter that is the frame's work, and steadier than wall time on a shared
    machine), each round visiting every configuration once (interleaved)."""
    sys.path.insert(0, HERE)
    from bench_frame import demo_view

    w, h = size
    scene, cam, sun = demo_view(w, h)
    r = wc.Renderer(w, h)
    configs = {(fit, res): base.replace(fit=fit, resolution=res) for fit in FITS for res in RESOLUTIONS}
    samples = {k: [] for k in configs}
    cpu = {k: [] for k in configs}
    sway = 1e-4
    for cfg in configs.values():  # warm-up: pipelines, maps
        r.render(scene, cam, [sun], shadows=cfg)
    for _ in range(rounds):
        for k, cfg in configs.items():
            sway = -sway
            cam.yaw = cam.yaw + sway
            t, c = time.perf_counter(), time.process_time()
            r.render(scene, cam, [sun], shadows=cfg)
            samples[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    r.release()
    out = {}
    for (fit, res), v in samples.items():
        # Paired: each round's ratio to the tight fit at the same resolution in the same round (slow drifts of
        # the machine's load cancel), then the median and quartiles over the rounds.
        ratio = np.array(cpu[(fit, res)]) / np.array(cpu[("tight", res)])
        out[(fit, res)] = (float(np.median(v)), float(np.median(cpu[(fit, res)])), float(np.median(ratio)),
                           float(np.percentile(ratio, 25)), float(np.percentile(ratio, 75)))
    return out


def compare_fits(w: int, h: int, base: wc.ShadowConfig, rounds: int) -> None:
    r = wc.Renderer(w, h)
    sets = [("stress set", prepare(stress_cases(), w, h)), ("extra views", prepare(EXTRA, w, h))]
    results = {}
    for fit in FITS:
        for res in RESOLUTIONS:
            cfg = base.replace(fit=fit, resolution=res)
            results[(fit, res)] = [accuracy(r, prepared, cfg) for _, prepared in sets]
    times = frame_times(base, rounds) if rounds else {}
    print(f"{w}x{h}, {base.shadow_mode.value}, {base.cascade_count} cascades; frame time: demo scene 1280x720, "
          f"renderer defaults, medians of {rounds} interleaved rounds of wall and CPU time; the CPU-time ratio to "
          f"tight at the same resolution in the same round")
    header = "".join(f" | {name}: mean IoU, worst wrong" for name, _ in sets)
    print(f"fit    res {header} | frame ms | CPU ms | CPU vs tight, paired median (quartiles)")
    for fit in FITS:
        for res in RESOLUTIONS:
            acc = "".join(f" | {iou:.4f}, {worst * 100:.3f} %" for iou, worst in results[(fit, res)])
            if times:
                wall, cpu, ratio, q1, q3 = times[(fit, res)]
                t = f" | {wall * 1e3:6.1f} | {cpu * 1e3:6.1f} | {ratio:.3f} ({q1:.3f}-{q3:.3f})"
            else:
                t = ""
            print(f"{fit:6s} {res:4d}{acc}{t}")


def main(argv=None) -> int:
    from wgpu_csm.cli import _parse_shadow_setting, _size

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=_size, default=(512, 288))
    ap.add_argument("--shadow", action="append", type=_parse_shadow_setting, metavar="FIELD=VALUE")
    ap.add_argument("--compare", action="store_true", help="every fit at 512, 1024, 2048: accuracy and frame time")
    ap.add_argument("--rounds", type=int, default=10, help="--compare: frame-time rounds (0: skip timing)")
    ap.add_argument("--extra", action="store_true", help="also the extra views (plaza, town, close-up)")
    args = ap.parse_args(argv)
    w, h = args.size
    cfg = wc.ShadowConfig(**dict(args.shadow or []))
    if args.compare:
        compare_fits(w, h, cfg, args.rounds)
        return 0
    r = wc.Renderer(w, h)
    cases = stress_cases() + (EXTRA if args.extra else [])
    iou, worst = accuracy(r, prepare(cases, w, h), cfg, verbose=True)
    print(f"mean IoU {iou:.4f}, worst wrong-pixel rate {worst * 100:.3f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
