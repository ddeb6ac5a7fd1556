"""Command line: ``python -m wgpu_csm info | demo | render`` (``wgpu-csm`` when installed).

    python -m wgpu_csm demo [MODEL] [--out F.png] [--size WxH]
    python -m wgpu_csm render [MODEL] --orbit 36 --size 640x480 --outputs color,depth,visibility --out renders/
"""

from __future__ import annotations

import argparse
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
    from wgpu_csm.framing import demo_view, model_view, sun_for

    t0 = time.perf_counter()
    w, h = args.size
    if args.model:
        scene = wc.load(args.model)
        box = scene.aabb  # the model itself, before the ground goes under it
        wc.add_ground(scene)
        cam = model_view(box, aspect=w / h)
        sun = sun_for(cam)
    else:
        scene, cam, sun = demo_view(aspect=w / h)
    renderer = wc.Renderer(w, h)
    frame = renderer.render(scene, cam, [sun], shadows=wc.ShadowConfig())
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    frame.save(out)
    print(f"wrote {out} ({w}x{h}, {time.perf_counter() - t0:.2f} s, adapter: {renderer.adapter_summary})")
    return 0


def ground_under(scene, wc=None) -> int:
    """Add a ground plane under a loaded model so its shadow has somewhere to fall; returns its instance index.
    (Kept for the render command; the public helper is ``wgpu_csm.add_ground``.)"""
    from .ground import add_ground

    return add_ground(scene)


def _cmd_view(args) -> int:
    import wgpu_csm as wc
    from wgpu_csm.framing import demo_view
    from wgpu_csm.viewer import Viewer

    if args.model:
        viewer = Viewer(wc.load(args.model), size=args.size)  # a ground, a three-quarter view, a sun to match
    else:
        scene, cam, sun = demo_view(aspect=args.size[0] / args.size[1])
        viewer = Viewer(scene, camera=cam, lights=[sun], size=args.size)
    try:
        import imgui_bundle  # noqa: F401
    except ImportError:
        print("imgui-bundle is not installed: no settings panel (pip install 'wgpu-csm[window]')", file=sys.stderr)
        viewer.run()
        return 0
    from wgpu_csm.window import run_window

    win = run_window(viewer, max_frames=args.frames)
    print(f"drew {win.frames} frames ({win.scene_renders} scene renders) with the settings panel")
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


def _load_camera_file(path: str, aspect: float):
    """Cameras (and optionally per-frame lights) from JSON or YAML:
    {"cameras": [{"position": [x, y, z], "look_at": [x, y, z] | "yaw": r, "pitch": r, "fov_deg": 50}],
     "lights": [{"direction": [...], "intensity": 3}] or [[...], [...]] one list per frame}"""
    import json
    import math

    import wgpu_csm as wc

    if not os.path.isfile(path):
        raise FileNotFoundError(f"camera file not found: {path}")
    with open(path) as fh:
        text = fh.read()
    if path.lower().endswith((".yaml", ".yml")):
        try:
            import yaml
        except ImportError:
            raise ValueError("YAML camera files need PyYAML: pip install pyyaml (or use JSON)") from None
        data = yaml.safe_load(text)
    else:
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("cameras"), list) or not data["cameras"]:
        raise ValueError(f"{path}: expected an object with a non-empty 'cameras' list")
    cams = []
    for i, c in enumerate(data["cameras"]):
        if not isinstance(c, dict) or "position" not in c:
            raise ValueError(f"{path}: cameras[{i}] needs a 'position'")
        cam = wc.Camera(position=c["position"], yaw=c.get("yaw", 0.0), pitch=c.get("pitch", 0.0),
                        fov=math.radians(c.get("fov_deg", 50.0)), near=c.get("near", 0.1), far=c.get("far", 1000.0),
                        aspect=aspect)
        if "look_at" in c:
            cam.look_at(c["look_at"])
        cams.append(cam)

    def light(d):
        return wc.DirectionalLight(direction=d["direction"], color=d.get("color", (1, 1, 1)),
                                   intensity=d.get("intensity", 3.0), cast_shadows=d.get("cast_shadows", True))

    lights = None
    if "lights" in data:
        raw = data["lights"]
        lights = [[light(x) for x in s] for s in raw] if raw and isinstance(raw[0], list) else [light(x) for x in raw]
    return cams, lights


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
    config = None if args.no_shadows else wc.ShadowConfig(**settings)
    sun = wc.DirectionalLight(direction=wc.sun_direction(math.radians(args.sun[0]), math.radians(args.sun[1])))
    lights = [sun]
    chosen = [n for n in ("orbit", "turntable", "random", "cameras") if getattr(args, n)]
    if len(chosen) > 1:
        raise ValueError(f"choose one camera set, got --{' and --'.join(chosen)}")
    fov = math.radians(args.fov)
    if args.cameras:
        cams, file_lights = _load_camera_file(args.cameras, aspect)
        lights = file_lights or lights
    elif args.random:
        cams = camsets.random_views(box.center, _framing_radius(box, fov, aspect), args.random, seed=args.seed,
                                    fov=fov, aspect=aspect)
    else:
        n = args.orbit or args.turntable or 1
        cams = camsets.turntable(box, n, elevation=math.radians(args.elevation), fov=fov, aspect=aspect)
    if args.sun_sweep:
        lights = [[lt] for lt in camsets.time_of_day(args.sun_sweep)]
    formats = dict(f.split("=", 1) for f in args.format) if args.format else None
    manifest = render_batch(scene, cams, lights, config if config is not None else False, outputs=args.outputs,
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
    p_view = sub.add_parser("view", help="open an interactive window (orbit, fly, F) on a model or the demo")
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
