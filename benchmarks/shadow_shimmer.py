"""Temporal stability of the cascade fits: how many pixels change their shadow between two frames of a small camera
move in a static scene under a fixed sun.

For every view of ``shadow_accuracy.py`` (the stress set and the extra views) and its four suns, each fit (tight,
stable, depth) renders the view and the view moved by 1 cm (along the camera's right, forward and up axes, one at a
time) and turned by 0.05 degrees of yaw. Per pair of frames over the pixels both see:

- ``flip``: the share whose visibility crosses 0.5 (lit <-> shadowed);
- ``shimmer``: the share that flips although the ray-cast visibility of the same two frames does not: flips the
  geometry does not explain (a real shadow edge moves by a sub-pixel amount, and a few pixels flip with it);
- ``changed``: the share whose visibility changes by more than 0.1 (PCF edges included).

Prints the mean and the worst pair per fit and move, and the ray-cast reference's own flip rate.

Run: ``.venv/bin/python benchmarks/shadow_shimmer.py [--size 512x288] [--resolution 2048] [--shadow FIELD=VALUE]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, os.path.join(HERE, ".."))

import shadow_accuracy as sa  # noqa: E402
from reference import RayReference  # noqa: E402

import wgpu_csm as wc  # noqa: E402

FITS = ("tight", "stable", "depth")


def moves(cam: wc.Camera):
    """(name, camera) for each small move of ``cam``."""
    out = []
    for name, axis in (("1 cm right", cam.right()), ("1 cm forward", cam.forward()), ("1 cm up", cam.up())):
        c = cam.copy()
        c.position = cam.position + 0.01 * np.asarray(axis)
        out.append((name, c))
    c = cam.copy()
    c.yaw = cam.yaw + math.radians(0.05)
    out.append(("0.05 deg yaw", c))
    return out


def pair_stats(v0, v1, r0, r1) -> dict:
    ok = ~np.isnan(r0) & ~np.isnan(r1)
    flip = ((v0 > 0.5) != (v1 > 0.5)) & ok
    ref_flip = ((r0 > 0.5) != (r1 > 0.5)) & ok
    n = max(int(ok.sum()), 1)
    return {"flip": flip.sum() / n, "shimmer": (flip & ~ref_flip).sum() / n,
            "changed": ((np.abs(v0 - v1) > 0.1) & ok).sum() / n, "ref_flip": ref_flip.sum() / n}


def measure(w: int, h: int, base: wc.ShadowConfig, cases) -> dict:
    """{(fit, move): [pair_stats, ...]} over every case and sun."""
    r = wc.Renderer(w, h)
    results: dict = {}
    for _name, build in cases:
        scene, cam, overrides = sa._build(build)
        cam.aspect = w / h
        ref0 = RayReference(scene, cam, w, h)
        moved = [(m, c, RayReference(scene, c, w, h)) for m, c in moves(cam)]
        for az, el in sa.SUNS:
            d = wc.sun_direction(math.radians(az), math.radians(el))
            light = [wc.DirectionalLight(direction=d)]
            vr0 = ref0.visibility(d)
            for fit in FITS:
                cfg = base.replace(fit=fit, **overrides)
                v0 = r.render(scene, cam, light, shadows=cfg, outputs=("visibility",)).visibility[0]
                for m, c, ref1 in moved:
                    v1 = r.render(scene, c, light, shadows=cfg, outputs=("visibility",)).visibility[0]
                    results.setdefault((fit, m), []).append(pair_stats(v0, v1, vr0, ref1.visibility(d)))
    r.release()
    return results


def main(argv=None) -> int:
    from wgpu_csm.cli import _parse_shadow_setting, _size

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=_size, default=(512, 288))
    ap.add_argument("--resolution", type=int, default=2048)
    ap.add_argument("--shadow", action="append", type=_parse_shadow_setting, metavar="FIELD=VALUE")
    args = ap.parse_args(argv)
    w, h = args.size
    base = wc.ShadowConfig(resolution=args.resolution, **dict(args.shadow or []))
    cases = sa.stress_cases() + sa.EXTRA
    results = measure(w, h, base, cases)
    print(f"{w}x{h}, resolution {args.resolution}, {base.shadow_mode.value}; {len(cases)} views x {len(sa.SUNS)} suns;"
          f" % of the pixels seen in both frames (mean, worst pair)")
    print("fit    move          | flip             | shimmer (flips the ray cast does not have) | changed > 0.1"
          "    | ray-cast flips")
    for fit in FITS:
        for m in ("1 cm right", "1 cm forward", "1 cm up", "0.05 deg yaw"):
            rows = results[(fit, m)]

            def col(key, rows=rows):
                v = np.array([x[key] for x in rows]) * 100
                return f"{v.mean():6.3f} ({v.max():6.3f})"

            print(f"{fit:6s} {m:13s} | {col('flip')} | {col('shimmer')}                      | {col('changed')} | "
                  f"{col('ref_flip')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
