"""Frame-time benchmark: wgpu-csm against itself (shadow settings, instance counts).

Every figure is a ratio to a baseline measured in the same run, on the same device:

- time to first image: a fresh process, from its start to a rendered, read-back frame;
- steady state: median of N frames of ``Renderer.render`` with colour readback at 1280x720;
- shadow settings: off / hard / PCF r=1 / PCF r=3 and 1-4 cascades, as ratios to shadows off;
- soft shadows: PCSS low / medium / high, contact shadows, accumulate=4/16, as ratios to PCF r=1;
- instances: 1 to 10,000 instances of one mesh, as ratios to 1 instance.

The comparison with pygfx lives in ``bench_matched.py``, on matched work (no AA on either side, the same scene
arrays, map size and light frustum); with their defaults the two renderers do different work.

Run: ``.venv/bin/python benchmarks/bench_frame.py [--frames 20] [--size 1280x720] [--quick]``.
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

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:  # this checkout's package, not whichever one is installed in the environment
    sys.path.insert(0, ROOT)

import wgpu_csm as wc  # noqa: E402
from wgpu_csm.shadow_epochs import EPOCHS  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def demo_view(w: int, h: int) -> tuple[wc.Scene, wc.Camera, wc.DirectionalLight]:
    """The demo scene, camera and sun of ``wgpu-csm demo`` and ``view`` (``wgpu_csm.demo_view``)."""
    return wc.demo_view(aspect=w / h)


def instances_scene(n: int) -> wc.Scene:
    """n instances of one box on a grid over a ground plane (one instanced draw)."""
    scene = wc.Scene()
    scene.add(wc.plane(60.0), wc.Material(base_color=(0.4, 0.4, 0.38, 1.0)))
    side = max(1, math.ceil(math.sqrt(n)))
    cube = wc.box(0.4)
    mat = wc.Material(base_color=(0.8, 0.3, 0.2, 1.0))
    spacing = 40.0 / side
    for i in range(n):
        t = np.eye(4)
        t[:3, 3] = ((i % side - side / 2) * spacing, 0.2, (i // side - side / 2) * spacing)
        scene.add(cube, mat, t)
    return scene


def timed(fn, frames: int) -> float:
    for _ in range(EPOCHS + 2):  # warm-up over a cycle of shadow-map depth epochs (one caster pipeline each)
        fn()
    samples = []
    for _ in range(frames):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples)


def first_image_seconds(w: int, h: int) -> float:
    """From just before a fresh interpreter starts to its first read-back frame."""
    code = (
        f"import time, sys; sys.path.insert(0, {HERE!r}); import bench_frame as b; import wgpu_csm as wc; "
        f"s, c, l = b.demo_view({w}, {h}); r = wc.Renderer({w}, {h}); r.render(s, c, [l]); print(time.time())"
    )
    t0 = time.time()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1]) - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--quick", action="store_true", help="fewer frames and settings (a smoke run)")
    ap.add_argument("--json", help="also write the results to this JSON file")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    frames = 5 if args.quick else args.frames
    results: dict[str, float] = {}

    results["first_image_s"] = first_image_seconds(w, h)
    scene, cam, sun = demo_view(w, h)
    r = wc.Renderer(w, h)
    print(f"device: {r.adapter_summary}; {w}x{h}; median of {frames} frames with colour readback")
    print(f"time to first image (fresh process): {results['first_image_s']:.2f} s")

    # The camera sways by 1e-4 rad between frames, so every frame redraws its shadow maps (a still view reuses
    # them; that case has its own row below).
    sway = [1e-4]

    def moving():
        sway[0] = -sway[0]
        cam.yaw = cam.yaw + sway[0]
        return cam

    def run(cfg, sc=scene):
        return lambda: r.render(sc, moving(), [sun], shadows=cfg)

    base = timed(run(None), frames)
    results["demo_no_shadows_s"] = base
    rows = [("shadows off", base)]
    settings = [("hard, 4 cascades", wc.ShadowConfig(shadow_mode="hard")),
                ("PCF r=1, 4 cascades", wc.ShadowConfig(pcf_radius=1)),
                ("PCF r=3, 4 cascades", wc.ShadowConfig(pcf_radius=3))]
    if not args.quick:
        settings += [(f"PCF r=1, {n} cascade{'s' if n > 1 else ''}", wc.ShadowConfig(cascade_count=n))
                     for n in (1, 2, 3)]
    for name, cfg in settings:
        t = timed(run(cfg), frames)
        rows.append((name, t))
        results[f"demo {name}"] = t
    t_static = timed(lambda: r.render(scene, cam, [sun], shadows=wc.ShadowConfig()), frames)
    rows.append(("PCF r=1, still view (maps kept)", t_static))
    results["demo PCF r=1, still view"] = t_static
    print("\ndemo scene                      ms/frame   ratio to shadows off")
    for name, t in rows:
        print(f"  {name:28s} {t * 1e3:8.1f}   {t / base:6.2f}")

    pcf1 = results["demo PCF r=1, 4 cascades"]
    soft = [("PCSS low", wc.ShadowConfig(shadow_mode="pcss", pcss_quality="low"), 1),
            ("PCSS medium", wc.ShadowConfig(shadow_mode="pcss"), 1),
            ("PCSS high", wc.ShadowConfig(shadow_mode="pcss", pcss_quality="high"), 1),
            ("PCF r=1 + contact shadows", wc.ShadowConfig(contact_shadows=True), 1),
            ("PCSS medium + contact shadows", wc.ShadowConfig(shadow_mode="pcss", contact_shadows=True), 1),
            ("PCSS medium, accumulate=4", wc.ShadowConfig(shadow_mode="pcss"), 4)]
    if not args.quick:
        soft.append(("PCSS medium, accumulate=16", wc.ShadowConfig(shadow_mode="pcss"), 16))
    print("\nsoft shadows (demo scene)        ms/frame   ratio to PCF r=1")
    for name, cfg, acc in soft:
        t = timed(lambda cfg=cfg, acc=acc: r.render(scene, moving(), [sun], shadows=cfg, accumulate=acc),
                  max(3, frames // acc))
        results[f"demo {name}"] = t
        print(f"  {name:30s} {t * 1e3:8.1f}   {t / pcf1:6.2f}")

    counts = (1, 100, 1000) if args.quick else (1, 100, 1000, 10000)
    inst_rows = []
    for n in counts:
        sc = instances_scene(n)
        c = wc.Camera(position=(0, 18, 30), aspect=w / h)
        c.look_at((0, 0, 0))

        def frame(sc=sc, c=c):
            c.yaw = c.yaw + (1e-4 if c.yaw <= 0 else -1e-4)  # sway: redraw the shadow maps every frame
            return r.render(sc, c, [sun], shadows=wc.ShadowConfig())

        t = timed(frame, frames)
        inst_rows.append((n, t, r.last_timings["cpu_record_s"]))
        results[f"instances_{n}_s"] = t
    print("\ninstances of one mesh (PCF r=1)  ms/frame   ratio to 1 instance   CPU recording ms (ratio)")
    for n, t, cpu in inst_rows:
        print(f"  {n:>6d}                       {t * 1e3:8.1f}   {t / inst_rows[0][1]:6.2f}"
              f"                {cpu * 1e3:6.2f} ({cpu / inst_rows[0][2]:.2f})")

    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
