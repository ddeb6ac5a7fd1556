"""Command line: ``python -m wgpu_csm info | demo | render`` (``wgpu-csm`` when installed).

    python -m wgpu_csm demo [MODEL] [--out F.png] [--size WxH]
    python -m wgpu_csm render [MODEL] --orbit 36 --size 640x480 --outputs color,depth,visibility --out renders/
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

__all__ = ["main"]


def _size(text: str) -> tuple[int, int]:
    from ._validate import check_size

    parts = text.lower().split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        w, h = (int(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from None
    try:
        return check_size(w, h)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (in {text!r})") from None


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


def _cmd_view(args) -> int:
    import math

    import wgpu_csm as wc
    from wgpu_csm.viewer import Viewer

    scene = wc.load(args.model) if args.model else wc.demo_scene()
    cam = wc.Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=args.size[0] / args.size[1])
    if args.model:
        cam.focus_on(scene.aabb)  # the model, before the ground goes under it
        ground_under(scene, wc)
    else:
        cam.position = (-4.5, 4.5, 7.5)
        cam.look_at((0.0, 0.6, -0.5))
    viewer = Viewer(scene, camera=cam, size=args.size)
    try:
        import imgui_bundle  # noqa: F401
    except ImportError:
        print("imgui-bundle is not installed: no settings panel (pip install 'wgpu-csm[window]')", file=sys.stderr)
        viewer.run()
        return 0
    from wgpu_csm.window import run_window

    win = run_window(viewer, max_frames=args.frames)
    print(f"drew {win.frames} frames with the settings panel")
    return 0


def _parse_shadow_setting(text: str) -> tuple[str, object]:
    import dataclasses

    from .shadow import ShadowConfig

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--shadow takes FIELD=VALUE, got {text!r}")
    key, raw = (t.strip() for t in text.split("=", 1))
    fields = {f.name: f for f in dataclasses.fields(ShadowConfig) if f.init}
    if key not in fields:
        raise argparse.ArgumentTypeError(f"--shadow: unknown field {key!r}; fields: {', '.join(fields)}")
    default = fields[key].default
    low = raw.lower()
    if low in ("none", "null"):
        return key, None
    if isinstance(default, bool):
        if low not in ("true", "false", "1", "0", "yes", "no", "on", "off"):
            raise argparse.ArgumentTypeError(f"--shadow {key} takes true or false, got {raw!r}")
        return key, low in ("true", "1", "yes", "on")
    if isinstance(default, int) and not isinstance(default, bool):
        try:
            return key, int(raw)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--shadow {key} takes an integer, got {raw!r}") from None
    if isinstance(default, float) or default is None:
        try:
            return key, float(raw)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--shadow {key} takes a number, got {raw!r}") from None
    return key, raw


def _cmd_render(args) -> int:
    import math

    import wgpu_csm as wc
    from wgpu_csm import cameras as camsets
    from wgpu_csm.batch import render_batch

    w, h = args.size
    aspect = w / h
    scene = wc.load(args.model) if args.model else wc.demo_scene()
    box = scene.aabb  # frame the model itself, not the ground added under it
    if args.model and not args.no_ground:
        ground_under(scene, wc)
    settings = dict(args.shadow or [])
    shadows = None if args.no_shadows else wc.ShadowConfig(**settings)
    sun = wc.DirectionalLight(direction=wc.sun_direction(math.radians(args.sun[0]), math.radians(args.sun[1])))
    lights = [sun]
    chosen = [n for n in ("orbit", "turntable", "random", "cameras") if getattr(args, n)]
    if len(chosen) > 1:
        raise ValueError(f"choose one camera set, got --{' and --'.join(chosen)}")
    fov = math.radians(args.fov)
    if args.cameras:
        try:
            cams, file_lights = camsets.load_camera_file(args.cameras, aspect)
        except camsets.CameraFileError as exc:
            raise ValueError(f"--cameras {exc}") from None
        if file_lights is not None:
            lights = file_lights
    elif args.random:
        cams = camsets.random_views(box.center, _framing_radius(box, fov, aspect), args.random, seed=args.seed,
                                    fov=fov, aspect=aspect)
    else:
        n = args.orbit or args.turntable or 1
        cams = camsets.turntable(box, n, elevation=math.radians(args.elevation), fov=fov, aspect=aspect)
    if args.sun_sweep:
        lights = [[lt] for lt in camsets.time_of_day(args.sun_sweep)]
    formats = dict(f.split("=", 1) for f in args.format) if args.format else None
    manifest = render_batch(scene, cams, lights, shadows, outputs=args.outputs,
                            out_dir=args.out, size=(w, h), formats=formats, accumulate=args.accumulate,
                            seed=args.seed, jitter_light=args.jitter_light, progress=not args.no_progress,
                            resume=args.resume)
    print(f"wrote {manifest['completed_frames']} of {manifest['frames']} frames to {os.path.abspath(args.out)} "
          f"(manifest.json)")
    return 0


def _framing_radius(box, fov: float, aspect: float) -> float:
    import math

    half = min(fov / 2.0, math.atan(math.tan(fov / 2.0) * aspect))
    return max(box.diagonal / 2.0, 1e-3) / math.sin(half) * 1.1


def _add_render_parser(sub) -> None:
    from .batch import OUTPUT_FORMATS

    p = sub.add_parser(
        "render", help="render many views of a model (or the demo scene) to files with a manifest",
        description="Render a camera set to files: one file per output per frame, and manifest.json describing "
                    "every frame (camera, lights, config, files, timings). Frames are written atomically; "
                    "--resume skips the frames a previous run finished.",
    )
    p.add_argument("model", nargs="?", help="glTF/GLB/OBJ/PLY file; default: the demo scene")
    cams = p.add_argument_group("camera set (one of)")
    cams.add_argument("--orbit", type=int, metavar="N", help="N views on a circle around the scene")
    cams.add_argument("--turntable", type=int, metavar="N", help="same as --orbit (a turntable of the model)")
    cams.add_argument("--random", type=int, metavar="N", help="N random views on a sphere (uses --seed)")
    cams.add_argument("--cameras", metavar="FILE", help="JSON or YAML file with 'cameras' (and optional 'lights')")
    p.add_argument("--elevation", type=float, default=25.0, help="orbit elevation in degrees (default 25)")
    p.add_argument("--fov", type=float, default=50.0, help="vertical field of view in degrees (default 50)")
    p.add_argument("--sun", type=float, nargs=2, default=(215.0, 40.0), metavar=("AZ", "EL"),
                   help="sun azimuth and elevation in degrees (default 215 40)")
    p.add_argument("--sun-sweep", type=int, metavar="N", help="N suns over a day (sunrise to sunset), one per frame")
    p.add_argument("--size", type=_size, default=(640, 480), help="WxH (default 640x480)")
    p.add_argument("--outputs", default="color",
                   help=f"comma-separated outputs: {','.join(OUTPUT_FORMATS)} (default color)")
    p.add_argument("--format", action="append", metavar="OUTPUT=FMT",
                   help="file format for an output, e.g. depth=png16 (16-bit PNG in millimetres) or visibility=png")
    p.add_argument("--shadow", action="append", type=_parse_shadow_setting, metavar="FIELD=VALUE",
                   help="set any ShadowConfig field, e.g. --shadow shadow_mode=pcss --shadow cascade_count=3")
    p.add_argument("--no-shadows", action="store_true", help="render without shadows")
    p.add_argument("--accumulate", type=int, default=1, help="sub-frames averaged per frame (default 1)")
    p.add_argument("--jitter-light", action="store_true", help="with --accumulate: spread the sun over its disc")
    p.add_argument("--seed", type=int, default=0, help="seed for random views and accumulation (default 0)")
    p.add_argument("--out", default="renders", help="output folder (default renders/)")
    p.add_argument("--resume", action="store_true", help="skip frames already completed in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-ground", action="store_true", help="do not add a ground plane under a loaded model")
    p.set_defaults(func=_cmd_render)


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
    _add_render_parser(sub)
    p_view = sub.add_parser("view", help="open an interactive window (WASD, right-drag, F) on a model or the demo")
    p_view.add_argument("model", nargs="?", help="glTF/GLB/OBJ/PLY file; default: the demo scene")
    p_view.add_argument("--size", type=_size, default=(1280, 720), help="WxH (default 1280x720)")
    p_view.add_argument("--frames", type=int, help="close after this many frames (for scripted smoke tests)")
    p_view.set_defaults(func=_cmd_view)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (FileNotFoundError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # NoAdapterError and friends
        print(f"error: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
