"""Command line: ``python -m wgpu_csm info`` and ``python -m wgpu_csm demo [MODEL] [--out F.png] [--size WxH]``."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

__all__ = ["main"]


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 1280x720, got {text!r}") from None
    if not (1 <= w <= 8192 and 1 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"width and height must be in [1, 8192], got {text!r}")
    return w, h


def _cmd_info(_args) -> int:
    from .gpu.device import print_info

    print_info()
    return 0


def _cmd_demo(args) -> int:
    import wgpu_csm as wc

    t0 = time.perf_counter()
    if args.model:
        scene = wc.load(args.model)
    else:
        scene = wc.demo_scene()
    w, h = args.size
    cam = wc.Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=w / h)
    if args.model:
        cam.focus_on(scene.aabb)
        ground_under(scene, wc)
    else:
        cam.position = (-4.5, 4.5, 7.5)
        cam.look_at((0.0, 0.6, -0.5))
    # Sun behind the camera's left shoulder, so shadows fall to the right and toward the back.
    sun_dir = wc.sun_direction(cam.yaw + math.radians(140.0), math.radians(38.0))
    sun = wc.DirectionalLight(direction=sun_dir, intensity=3.0)
    renderer = wc.Renderer(w, h)
    frame = renderer.render(scene, cam, [sun], shadows=wc.ShadowConfig())
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    frame.save(out)
    print(f"wrote {out} ({w}x{h}, {time.perf_counter() - t0:.2f} s, adapter: {renderer.adapter_summary})")
    return 0


def ground_under(scene, wc) -> None:
    """Add a ground plane under a loaded model so its shadow has somewhere to fall."""
    import numpy as np

    box = scene.aabb
    size = float(max(box.size[0], box.size[2], 1e-3)) * 4.0
    t = np.eye(4)
    t[:3, 3] = (box.center[0], box.min[1], box.center[2])
    scene.add(wc.plane(size), wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.9, name="ground"), t)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="wgpu_csm", description="wgpu-csm: cascaded shadow maps on WebGPU")
    sub = parser.add_subparsers(dest="command", required=True)
    p_info = sub.add_parser("info", help="print the graphics adapter in use")
    p_info.set_defaults(func=_cmd_info)
    p_demo = sub.add_parser("demo", help="render the demo scene (or a model) to a PNG")
    p_demo.add_argument("model", nargs="?", help="glTF/GLB/OBJ/PLY file (framed automatically); default: demo scene")
    p_demo.add_argument("--out", default="demo.png", help="output PNG (default: demo.png)")
    p_demo.add_argument("--size", type=_size, default=(1280, 720), help="WxH (default 1280x720)")
    p_demo.set_defaults(func=_cmd_demo)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # NoAdapterError and friends
        print(f"error: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
