"""Frame-time cost of the image-quality features (issue 13), as ratios to a baseline measured in the same run.

    .venv/bin/python benchmarks/bench_quality.py [--size 1280x720] [--frames 7]

Baseline: msaa=1, hemisphere ambient, flat background, no dither, PCF shadows, colour only. Each variant
changes one thing; the last rows are the library defaults (4x MSAA + sky + dither) and the one-off cost of
prefiltering a new sky (a moved sun).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:  # this checkout's package, not whichever one is installed in the environment
    sys.path.insert(0, ROOT)

import wgpu_csm as wc  # noqa: E402


def demo_view(w, h):
    scene = wc.demo_scene()
    cam = wc.Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=w / h)
    cam.position = (-4.5, 4.5, 7.5)
    cam.look_at((0.0, 0.6, -0.5))
    sun = wc.DirectionalLight(direction=wc.sun_direction(cam.yaw + math.radians(140.0), math.radians(38.0)))
    return scene, cam, sun


def timed(renderer, scene, cam, sun, frames, **kw):
    renderer.render(scene, cam, [sun], **kw)  # pipelines, environment
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        renderer.render(scene, cam, [sun], **kw)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--frames", type=int, default=7)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    scene, cam, sun = demo_view(w, h)
    base = dict(msaa=1, environment=None, background=(0.32, 0.42, 0.58, 1.0), dither=False)
    data = ("color", "depth", "normal", "visibility")
    variants = [
        ("baseline (msaa=1, hemisphere, colour)", base, {}),
        ("msaa=4", {**base, "msaa": 4}, {}),
        ("sky environment (+ background)", {**base, "environment": "sky", "background": "environment"}, {}),
        ("sky environment, flat background", {**base, "environment": "sky"}, {}),
        ("dither", {**base, "dither": True}, {}),
        ("tonemap=agx", {**base, "tonemap": "agx"}, {}),
        ("defaults (msaa=4, sky, dither)", {}, {}),
        ("baseline + data outputs", base, {"outputs": data}),
        ("msaa=4 + data outputs (extra data pass)", {**base, "msaa": 4}, {"outputs": data}),
        ("accumulate=8, no pixel jitter", base, {"accumulate": 8, "jitter_pixels": False}),
        ("accumulate=8, pixel jitter", base, {"accumulate": 8}),
    ]
    # Round robin (one frame of each variant per round, the fastest of the rounds): the shared machine's load drifts
    # over a run, and interleaving keeps the ratios fair.
    renderers = [wc.Renderer(w, h, **opts) for _, opts, _ in variants]
    for r, (_, _, kw) in zip(renderers, variants, strict=True):
        r.render(scene, cam, [sun], **kw)  # pipelines, environment
    samples = [[] for _ in variants]
    for _ in range(args.frames):
        for i, (r, (_, _, kw)) in enumerate(zip(renderers, variants, strict=True)):
            t = time.perf_counter()
            r.render(scene, cam, [sun], **kw)
            samples[i].append(time.perf_counter() - t)
    results = [(name, min(ts)) for (name, _, _), ts in zip(variants, samples, strict=True)]
    for r in renderers:
        r.release()
    t0 = results[0][1]
    print(f"{w}x{h}, {args.frames} frames each, fastest; adapter: {wc.Renderer(8, 8).adapter_summary}")
    ref = {"baseline + data outputs": results[7][1], "accumulate=8, no pixel jitter": results[9][1]}
    for name, t in results:
        line = f"  {name:42s} {t * 1000:8.1f} ms  {t / t0:5.2f}x baseline"
        if name.startswith("msaa=4 + data"):
            line += f"  ({t / ref['baseline + data outputs']:.2f}x baseline + data outputs)"
        if name == "accumulate=8, pixel jitter":
            line += f"  ({t / ref['accumulate=8, no pixel jitter']:.2f}x without jitter)"
        print(line)
    # A new sun: the sky is re-made and prefiltered once (then kept).
    r = wc.Renderer(w, h)
    timed(r, scene, cam, sun, 1)
    costs = []
    for i in range(args.frames):
        moved = wc.DirectionalLight(direction=wc.sun_direction(0.3 * i, math.radians(20 + 5 * i)))
        t = time.perf_counter()
        r.render(scene, cam, [moved])
        costs.append(time.perf_counter() - t)
    steady = timed(r, scene, cam, moved, args.frames)
    print(f"  defaults with a new sun every frame        {statistics.median(costs) * 1000:8.1f} ms  "
          f"{statistics.median(costs) / steady:5.2f}x the same sun (sky made and prefiltered each frame)")


if __name__ == "__main__":
    main()
