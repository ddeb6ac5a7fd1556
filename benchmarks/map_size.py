"""What the shadow maps' size costs on the matched scene (issue 10): PCF r=1 with 4 cascades at each map size, with
every map redrawn each frame ('maps redrawn': bench_matched.py's sun turning by 1e-4 rad a frame) and with a still
camera, against the shadow-free frame, all in one process, configurations interleaved frame by frame, ratios taken
within a round.

It bounds what the map side of a frame can give: fewer texels mean fewer depth writes when the maps are drawn and
fewer distinct texels for the lookup's gathers to read, but the lookup's arithmetic stays. Measured on 76b0676 (Mesa
22.3.6, 2 cores, N=100, 5 rounds x 8 frames; ms, medians over rounds; the shadow-free frame 19.4 ms):

| map size | maps redrawn | / shadows off | still camera | / shadows off |
|---|---|---|---|---|
| 2048 | 35.5 | 1.70-1.96 | 31.1 | 1.53-1.67 |
| 1024 | 33.1 | 1.60-1.72 | 30.0 | 1.44-1.58 |
| 512 | 31.6 | 1.52-1.65 | 28.9 | 1.38-1.54 |

So with maps of 512 texels, a sixteenth of the texels, every map redrawn still took the frame to 1.5-1.65x the
shadow-free one: the 1.5x of the issue's goal is not in the maps alone.

Run: ``.venv/bin/python benchmarks/map_size.py [--sizes 2048 1024 512] [--rounds 4] [--frames 8] [--n 100]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

import bench_matched as bm  # noqa: E402

import wgpu_csm as wc  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[2048, 1024, 512])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--n", type=int, default=100)
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.frames < 1 or args.n < 1:
        ap.error("--rounds, --frames and --n must be at least 1")
    try:
        configs = {size: wc.ShadowConfig(resolution=size, max_distance=bm.MAX_DISTANCE, pcf_radius=1)
                   for size in args.sizes}
    except ValueError as e:
        ap.error(f"--sizes: {e}")
    w, h = 1280, 720
    scene = bm.ours_scene(bm.scene_arrays(args.n))
    runners = {"shadows off": bm.ours_runner(scene, wc.Renderer(**bm.MATCHED), None, "camera", w, h)}
    for size, cfg in configs.items():
        for motion, label in (("camera+sun", "maps redrawn"), ("still", "still camera")):
            runners[f"PCF {size}, {label}"] = bm.ours_runner(scene, wc.Renderer(**bm.MATCHED), cfg, motion, w, h)
    for frame in runners.values():  # a whole cycle of the depth epochs, every pipeline built, before timing
        for _ in range(18):
            frame()
    ms: dict[str, list[float]] = {k: [] for k in runners}
    for _ in range(args.rounds):  # frame by frame in turn (A B C ... A B C ...), so drift falls on all alike
        for name, (wall, _cpu) in bm.measure_interleaved(list(runners.items()), args.frames).items():
            ms[name].append(wall)
    off = ms["shadows off"]
    print(f"N={args.n}, {w}x{h}, {args.rounds} rounds x {args.frames} frames: ms, median (min-max) over rounds; "
          "ratio to the shadow-free frame of the same round (min-max)")
    print("| config | ms | / shadows off |\n|---|---|---|")
    for name, values in ms.items():
        ratios = [v / o for v, o in zip(values, off, strict=True)]
        print(f"| {name} | {statistics.median(values):.1f} ({min(values):.1f}-{max(values):.1f}) | "
              f"{min(ratios):.2f}-{max(ratios):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
