"""A/B of two versions of wgpu-csm in one process (issue 10): this checkout against a base commit, on
bench_matched.py's scene, configurations interleaved over rounds (base A, new A, base B, new B, ...).

The base commit's ``wgpu_csm/`` and ``wgsl/`` are exported (``git archive``) to a temporary folder and imported
as the package ``wgpu_csm_base`` (the package imports itself relatively, so both versions live side by side,
each with its own device). Prints, per configuration, wall ms and process CPU ms (all threads, so lavapipe's
work whatever else the shared machine runs) of both versions and the per-round ratio new / base (min-max).

Both versions render on pygfx-matched settings where they have them (``bench_matched.MATCHED``: no MSAA, no
environment, no dither); older versions had none of these.

Run: ``.venv/bin/python benchmarks/ab_versions.py BASE_COMMIT [--n 100] [--rounds 3] [--frames 15]
[--configs off,hard,pcf,still,pcf1,pcss]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

import bench_matched as bm  # noqa: E402

import wgpu_csm as wc_new  # noqa: E402

CONFIGS = {
    "off": "ours shadows off",
    "hard": "ours hard, 4 cascades",
    "pcf": "ours PCF r=1, 4 cascades",
    "hard_redrawn": "ours hard, 4 cascades, maps redrawn",
    "pcf_redrawn": "ours PCF r=1, 4 cascades, maps redrawn",
    "still": "ours PCF r=1, 4 cascades, still camera",
    "pcf1": "ours PCF r=1, 1 cascade",
    "pcss": "ours PCSS medium, 4 cascades",
}


def import_base(commit: str):
    tmp = tempfile.mkdtemp(prefix="wgpu_csm_base_")
    archive = subprocess.run(["git", "-C", ROOT, "archive", "--format=tar", commit, "wgpu_csm", "wgsl"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
    os.rename(os.path.join(tmp, "wgpu_csm"), os.path.join(tmp, "wgpu_csm_base"))
    sys.path.insert(0, tmp)
    mod = importlib.import_module("wgpu_csm_base")
    return mod, tmp


def measure(libs: dict, keys: list[str], n: int, rounds: int, frames: int, w: int, h: int):
    """Wall and process-CPU ms per (config, label) and round for the packages ``libs`` ({label: module}), on
    bench_matched's scene of ``n`` objects: configurations in turn, the versions alternating frame by frame so drift
    hits them alike; each round's value is the median of ``frames`` frames."""
    a = bm.scene_arrays(n)
    runners = []
    for label, lib in libs.items():
        scene = bm.ours_scene(a, lib)
        try:  # versions with image settings get pygfx-matched ones (bench_matched.MATCHED)
            r = lib.Renderer(w, h, **bm.MATCHED)
        except TypeError:
            r = lib.Renderer(w, h)
        cfgs = {name: (cfg, moving) for name, cfg, moving in bm.ours_configs(lib)}
        for k in keys:
            cfg, moving = cfgs[CONFIGS[k]]
            runners.append((k, label, bm.ours_runner(scene, r, cfg, moving, w, h, lib)))
    for _k, _l, fn in runners:  # a full cycle of the depth epochs (their caster pipelines) before timing
        for _ in range(18):
            fn()
    by_key: dict = {}
    for k, lab, fn in runners:
        by_key.setdefault(k, {})[lab] = fn
    wall = {(k, lab): [] for k, lab, _ in runners}
    cpu = {(k, lab): [] for k, lab, _ in runners}
    for rnd in range(rounds):
        for k in keys:
            samples = {lab: ([], []) for lab in libs}
            for _ in range(frames):
                for lab in libs:
                    t, c = time.perf_counter(), time.process_time()
                    by_key[k][lab]()
                    samples[lab][0].append(1e3 * (time.perf_counter() - t))
                    samples[lab][1].append(1e3 * (time.process_time() - c))
            for lab, (ws, cs) in samples.items():
                wall[(k, lab)].append(statistics.median(ws))
                cpu[(k, lab)].append(statistics.median(cs))
        print(f"  N={n} round {rnd + 1}/{rounds} done", flush=True)
    return wall, cpu


def report(wall, cpu, keys: list[str], base: str, labels: list[str]) -> None:
    """One table row per configuration and version: ms median (min-max) and the per-round ratio to ``base``."""
    print("| config | version | wall ms | / base wall | CPU ms | / base CPU |")
    print("|---|---|---|---|---|---|")
    for k in keys:
        bw, bc = wall[(k, base)], cpu[(k, base)]
        for lab in labels:
            nw, nc = wall[(k, lab)], cpu[(k, lab)]
            rw = [x / y for x, y in zip(nw, bw, strict=True)]
            rc = [x / y for x, y in zip(nc, bc, strict=True)]
            print(f"| {k} | {lab} | {bm.fmt_ms(nw)} | {bm.fmt_range(rw)} | {bm.fmt_ms(nc)} | {bm.fmt_range(rc)} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="commit to compare against (e.g. HEAD~1)")
    ap.add_argument("--n", type=int, nargs="+", default=[100])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=15)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--configs", default="off,hard,pcf,still,pcf1,pcss")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    wc_base, tmp = import_base(args.base)
    try:
        keys = [k.strip() for k in args.configs.split(",") if k.strip()]
        for n in args.n:
            wall, cpu = measure({"base": wc_base, "new": wc_new}, keys, n, args.rounds, args.frames, w, h)
            print(f"\nN={n}: base {args.base} vs this checkout; {args.rounds} rounds x {args.frames} frames; "
                  "ms median (min-max); ratio to base per round (min-max)")
            report(wall, cpu, keys, "base", ["base", "new"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
