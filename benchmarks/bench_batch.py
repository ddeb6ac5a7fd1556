"""Batch-rendering throughput: frames per second writing files, serial vs overlapped writers vs Dask workers.

For each size, image setting and filter, N frames of the demo scene on an orbit are rendered to a temporary folder
with outputs colour (PNG), depth (npy) and visibility (npy); image settings: the Renderer's defaults (4x MSAA, sky
environment) and ``render_batch(image={"msaa": 1, "environment": "hemisphere"})`` (no AA, flat ambient: the image
of the version the batch target was set for):
- serial: each frame is written before the next renders (writers=0), the baseline;
- overlapped: two writer threads encode and write while the GPU renders the next frame (the default);
- dask: a LocalCluster of 2 worker processes, each with its own renderer.
Also reported: the share of the serial run spent reading back and converting, and writing files.

Run: ``.venv/bin/python benchmarks/bench_batch.py [--frames 200] [--no-dask]``.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:  # this checkout's package, not whichever one is installed in the environment
    sys.path.insert(0, ROOT)

import wgpu_csm as wc  # noqa: E402
from wgpu_csm import cameras as camsets  # noqa: E402
from wgpu_csm.batch import render_batch  # noqa: E402

IMAGES = (("defaults", None), ("no AA, hemisphere", {"msaa": 1, "environment": "hemisphere"}))


def run(scene, cams, sun, cfg, size, frames_dir, **kw) -> tuple[float, dict]:
    t = time.perf_counter()
    m = render_batch(scene, cams, [sun], shadows=cfg, outputs=("color", "depth", "visibility"), out_dir=frames_dir,
                     size=size, progress=False, **kw)
    return time.perf_counter() - t, m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--sizes", default="640x480,1280x720")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--filters", default="PCF,PCSS")
    args = ap.parse_args(argv)
    scene = wc.demo_scene()
    sun = wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))
    client = cluster = None
    if not args.no_dask:
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=40)
        client = Client(cluster)
    print(f"{args.frames} frames per run, outputs colour PNG + depth npy + visibility npy")
    print("size      image             filter  mode         fps    ratio to serial   readback+convert  writing "
          "(share of serial)")
    try:
        for size_text in args.sizes.split(","):
            w, h = (int(v) for v in size_text.split("x"))
            cams = camsets.orbit((0, 0.5, 0), 10.0, args.frames, aspect=w / h)
            filters = [(n, c) for n, c in (("PCF", wc.ShadowConfig()), ("PCSS", wc.ShadowConfig(shadow_mode="pcss")))
                       if n in args.filters.split(",")]
            for (look, image), (name, cfg) in itertools.product(IMAGES, filters):
                kw = {"image": image}
                with tempfile.TemporaryDirectory() as d:
                    run(scene, cams[:2], sun, cfg, (w, h), d + "/warm", **kw)  # device, pipelines
                    t_serial, m = run(scene, cams, sun, cfg, (w, h), d + "/serial", writers=0, **kw)
                    recs = m["frame_records"]
                    readback = sum(r["timings"]["gpu_and_readback_s"] for r in recs)
                    convert = sum(r["timings"]["convert_s"] for r in recs)
                    writing = sum(r["timings"]["write_s"] for r in recs)
                    rows = [("serial", t_serial)]
                    t_over, _ = run(scene, cams, sun, cfg, (w, h), d + "/overlap", writers=2, **kw)
                    rows.append(("overlapped", t_over))
                    if client is not None:
                        run(scene, cams[:4], sun, cfg, (w, h), d + "/dwarm", client=client, chunk_size=2, **kw)
                        t_dask, _ = run(scene, cams, sun, cfg, (w, h), d + "/dask", client=client, **kw)
                        rows.append(("2 dask", t_dask))
                    for mode, t in rows:
                        extra = ""
                        if mode == "serial":
                            extra = f"   GPU wait+readback {readback / t:5.1%}, convert {convert / t:5.1%}, " \
                                    f"write {writing / t:5.1%}"
                        print(f"{w}x{h:<5d} {look:16s}  {name:6s}  {mode:10s} {args.frames / t:6.1f}   "
                              f"{t_serial / t:6.2f}{extra}")
    finally:
        if client is not None:
            client.close()
            cluster.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
