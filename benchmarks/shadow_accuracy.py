"""Shadow accuracy against ray-traced visibility on a stress set: a long street, thin casters near the camera, a
scanned mesh (Duck) and a textured model (Milk Truck), each under suns from 60 down to 2.5 degrees.

Prints, per case, the shadow IoU and the share of grossly wrong pixels (|visibility - reference| > 0.5) between
``frame.visibility`` and trimesh/Embree shadow rays from the surface points the camera sees, then the mean IoU and
the worst wrong-pixel rate. Models come from ../shared/assets and are skipped when that folder is absent.

Run: ``.venv/bin/python benchmarks/shadow_accuracy.py [--size 512x288] [--shadow FIELD=VALUE ...]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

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


def main(argv=None) -> int:
    from wgpu_csm.cli import _parse_shadow_setting, _size

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=_size, default=(512, 288))
    ap.add_argument("--shadow", action="append", type=_parse_shadow_setting, metavar="FIELD=VALUE")
    args = ap.parse_args(argv)
    w, h = args.size
    cfg = wc.ShadowConfig(**dict(args.shadow or []))
    r = wc.Renderer(w, h)
    cases = [("street", street), ("thin_near", thin_near)]
    if os.path.isdir(ASSETS):
        cases += [("duck", duck), ("truck", truck)]
    ious, worst = [], 0.0
    for name, build in cases:
        scene, cam = build()
        cam.aspect = w / h
        ref = RayReference(scene, cam, w, h)
        for az, el in ((30, 60), (100, 20), (200, 6), (300, 2.5)):
            d = wc.sun_direction(math.radians(az), math.radians(el))
            f = r.render(scene, cam, [wc.DirectionalLight(direction=d)], shadows=cfg, outputs=("visibility",))
            c = compare(f.visibility[0], ref.visibility(d))
            ious.append(c["iou"])
            worst = max(worst, c["wrong_rate"])
            print(f"{name:10s} sun az {az:3d} el {el:4.1f}  IoU {c['iou']:.4f}  wrong {c['wrong_rate'] * 100:.3f} %  "
                  f"(false shadow {c['false_shadow'] * 100:.3f} %, false light {c['false_lit'] * 100:.3f} %)")
    print(f"mean IoU {np.mean(ious):.4f}, worst wrong-pixel rate {worst * 100:.3f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
