"""Command line: ``python -m wgpu_csm info | demo | render`` (``wgpu-csm`` when installed).

    python -m wgpu_csm demo [MODEL] [--out F.png] [--size WxH]
    python -m wgpu_csm render [MODEL] --orbit 36 --size 640x480 --outputs color,depth,visibility --out renders/
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import threading
import time

from ._validate import check_accumulation
from .camera import MAX_FOV, MIN_FOV

__all__ = ["main", "UsageError"]

MAX_FRAMES = 100_000  # file names carry five digits: 00000 .. 99999


class UsageError(ValueError):
    """Bad command-line input found after parsing (a combination of options, a file's content): exit 2."""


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


def _int_in(lo: int, hi: int | None = None, what: str = "an integer"):
    """An argparse type: an integer in [lo, hi] (hi None: no upper limit)."""
    rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what} {rng}, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"must be {what} {rng}, got {text!r}")
        return v

    return parse


def _degrees_in(lo: float | None, hi: float | None):
    """An argparse type: a finite number of degrees in the open interval (lo, hi) (None: unbounded)."""
    rng = "" if lo is None else f" in ({lo:g}, {hi:g})"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not math.isfinite(v) or (lo is not None and not lo < v < hi):
            raise argparse.ArgumentTypeError(f"must be a finite number of degrees{rng}, got {text!r}")
        return v

    return parse


_COUNT = _int_in(1, MAX_FRAMES, "a frame count")


def _number_in(lo: float, hi: float, unit: str):
    """An argparse type: a finite number in the closed interval [lo, hi]."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and lo <= v <= hi):
            raise argparse.ArgumentTypeError(f"must be a finite number of {unit} in [{lo:g}, {hi:g}], got {text!r}")
        return v

    return parse


def _positive_metres(text: str) -> float:
    """An argparse type: a finite number of metres > 0."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of metres > 0, got {text!r}")
    return v


def _outputs_list(text: str) -> tuple[str, ...]:
    from .batch import BatchError, _check_outputs

    try:
        return _check_outputs(text, None)[0]
    except BatchError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _format_setting(text: str) -> tuple[str, str]:
    from .batch import OUTPUT_FORMATS

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"takes OUTPUT=FORMAT, e.g. depth=png16, got {text!r}")
    out, fmt = (t.strip() for t in text.split("=", 1))
    if out not in OUTPUT_FORMATS:
        raise argparse.ArgumentTypeError(f"unknown output {out!r} in {text!r}; outputs: {', '.join(OUTPUT_FORMATS)}")
    if fmt not in OUTPUT_FORMATS[out]:
        raise argparse.ArgumentTypeError(f"{out} can be written as {' or '.join(OUTPUT_FORMATS[out])}, "
                                         f"got {fmt!r}")
    return out, fmt


# render_batch's parameters that are render options of another spelling, for its messages.
_OPTION_OF = {name: "--" + name.replace("_", "-") for name in (
    "transforms_json", "exr_multichannel", "png_compression", "depth_png_scale", "jitter_light", "exposure_ev",
    "seed", "accumulate")}


def _option_names(message: str) -> str:
    """A render_batch message in the command's terms: the parameter it starts with as the option that sets it
    (only there: a folder or a settings record later in the message keeps its own spelling)."""
    return re.sub(r"^(?:image: )?(" + "|".join(_OPTION_OF) + r")\b", lambda m: _OPTION_OF[m.group(1)], message)


def _missing_folders(path: str) -> list[str]:
    """The folders of ``path`` (itself included) that do not exist yet, innermost first."""
    missing, folder = [], os.path.abspath(path)
    while not os.path.exists(folder) and os.path.dirname(folder) != folder:
        missing.append(folder)
        folder = os.path.dirname(folder)
    return missing


def _cmd_info(_args) -> int:
    from .gpu.device import print_info

    print_info()
    return 0


def _cmd_demo(args) -> int:
    import wgpu_csm as wc
    from wgpu_csm.frame import check_png_path
    from wgpu_csm.framing import demo_view, model_view, sun_for

    t0 = time.perf_counter()
    w, h = args.size
    out = os.path.abspath(args.out)
    made = _missing_folders(os.path.dirname(out))  # removed again (if still empty) when the demo fails
    try:
        try:
            os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
        except OSError as exc:
            where = exc.filename or os.path.dirname(out)
            why = f"{where} is a file, not a folder" if os.path.isfile(where) else f"{exc.strerror or exc}: {where}"
            raise UsageError(f"--out {args.out}: cannot make its folder ({why})") from None
        try:
            check_png_path(out)  # before the render, not after it
        except ValueError as exc:
            raise UsageError(f"--out {args.out}: {exc}") from None
        if args.model:
            scene = wc.load(args.model)
            box = wc.model_bounds(scene, exclude=None)  # the model itself, before the ground goes under it
            wc.add_ground(scene)
            cam = model_view(box, aspect=w / h)
            sun = sun_for(cam)
        else:
            scene, cam, sun = demo_view(aspect=w / h)
        renderer = wc.Renderer(w, h)
        frame = renderer.render(scene, cam, [sun], shadows=wc.ShadowConfig())
        frame.save(out)
    except BaseException:
        for folder in made:
            with contextlib.suppress(OSError):  # (only if empty)
                os.rmdir(folder)
        raise
    print(f"wrote {out} ({w}x{h}, {time.perf_counter() - t0:.2f} s, adapter: {renderer.adapter_summary})")
    return 0


def _has_display() -> bool:
    """Whether a desktop window can open here (X11 or Wayland on Linux; other systems always have one)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _cmd_view(args) -> int:
    import wgpu_csm as wc
    from wgpu_csm.framing import demo_view
    from wgpu_csm.viewer import Viewer

    if args.model is not None and not os.path.isfile(args.model):
        raise UsageError(f"model {'path is a folder' if os.path.isdir(args.model) else 'file not found'}: "
                         f"{args.model}")
    if not _has_display():
        print("wgpu_csm view: no display (DISPLAY / WAYLAND_DISPLAY unset): use the Jupyter viewer "
              "(wgpu_csm.viewer.Viewer(scene).show()) or render offscreen (demo, render)", file=sys.stderr)
        return 2

    if args.model:
        viewer = Viewer(wc.load(args.model), size=args.size)  # a ground, a three-quarter view, a sun to match
    else:
        scene, cam, sun = demo_view(aspect=args.size[0] / args.size[1])
        viewer = Viewer(scene, camera=cam, lights=[sun], size=args.size)
    from wgpu_csm.viewer import WindowError

    try:
        import imgui_bundle  # noqa: F401
    except ImportError:
        print("imgui-bundle is not installed: no settings panel (pip install 'wgpu-csm[window]')", file=sys.stderr)
        try:
            viewer.run()
        except WindowError as exc:
            print(f"wgpu_csm view: {exc}", file=sys.stderr)
            return 2
        return 0
    from wgpu_csm.window import run_window

    try:
        win = run_window(viewer, max_frames=args.frames)
    except WindowError as exc:
        print(f"wgpu_csm view: {exc}", file=sys.stderr)
        return 2
    print(f"drew {win.frames} frames ({win.scene_renders} scene renders) with the settings panel")
    return 0


def _parse_shadow_setting(text: str) -> tuple[str, object]:
    import dataclasses

    from .shadow import ShadowConfig

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"takes FIELD=VALUE, e.g. shadow_mode=pcss, got {text!r}")
    key, raw = (t.strip() for t in text.split("=", 1))
    fields = {f.name: f for f in dataclasses.fields(ShadowConfig) if f.init}
    if key not in fields:
        raise argparse.ArgumentTypeError(f"unknown field {key!r}; fields: {', '.join(fields)}")
    default = fields[key].default
    low = raw.lower()
    if low in ("none", "null"):
        return key, None
    if isinstance(default, bool):
        if low not in ("true", "false", "1", "0", "yes", "no", "on", "off"):
            raise argparse.ArgumentTypeError(f"{key} takes true or false, got {raw!r}")
        return key, low in ("true", "1", "yes", "on")
    if isinstance(default, int) and not isinstance(default, bool):
        try:
            return key, int(raw)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key} takes an integer, got {raw!r}") from None
    if isinstance(default, float) or default is None:
        try:
            return key, float(raw)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key} takes a number, got {raw!r}") from None
    return key, raw


def _file_sha256(path: str) -> str:
    from .batch import _file_sha256 as digest

    return digest(path)


def _check_render_args(args) -> None:
    """Every combination of options that cannot work, or would be silently ignored, is an error (exit 2)."""
    if not args.out.strip():
        raise UsageError("--out must name a folder, got an empty one")
    chosen = [n for n in ("orbit", "turntable", "random", "cameras") if getattr(args, n)]
    if len(chosen) > 1:
        raise UsageError(f"choose one camera set, got --{' and --'.join(chosen)}")
    if args.fov is not None and args.cameras:
        raise UsageError("--fov has no effect with --cameras: give fov_deg per camera in the file")
    if args.fov is not None and not MIN_FOV <= math.radians(args.fov) <= MAX_FOV:
        raise UsageError(f"--fov must be in [{math.degrees(MIN_FOV):.3g}, {math.degrees(MAX_FOV):.7g}] degrees "
                         f"(vertical), got {args.fov:g}")
    try:
        check_accumulation(args.accumulate, args.seed)
    except ValueError as exc:
        raise UsageError(_option_names(str(exc))) from None
    if "contact" in args.outputs and (args.no_shadows or dict(args.shadow or []).get("contact_shadows") is not True):
        raise UsageError("--outputs contact needs contact shadows: add --shadow contact_shadows=true (without them "
                         "the mask is 1 everywhere)")
    if args.elevation is not None and (args.cameras or args.random):
        raise UsageError(f"--elevation only applies to --orbit / --turntable, not --{chosen[0]}")
    if args.sun is not None:
        if args.sun_sweep:
            raise UsageError("--sun and --sun-sweep both set the sun: choose one")
        if not -90.0 <= args.sun[1] <= 90.0:
            raise UsageError(f"--sun: elevation must be in [-90, 90] degrees, got {args.sun[1]:g}")
    if args.no_shadows and args.shadow:
        raise UsageError("--shadow has no effect with --no-shadows: choose one")
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite: choose one (--resume keeps this job's verified frames, "
                         "--overwrite removes another job's frames and starts over)")
    if args.transforms_json and "color" not in args.outputs:
        raise UsageError("--transforms-json needs the color output (its frames' file_path): add color to --outputs")
    if args.jitter_light and args.accumulate == 1:
        raise UsageError("--jitter-light needs --accumulate N with N >= 2 (it spreads the sun over the sub-frames)")
    formats: dict[str, str] = {}
    for out, fmt in args.format or []:
        if out not in args.outputs:
            raise UsageError(f"--format {out}={fmt}: {out} is not among --outputs ({','.join(args.outputs)})")
        if formats.get(out, fmt) != fmt:
            raise UsageError(f"--format gives {out} twice: {formats[out]} and {fmt}")
        formats[out] = fmt
    args.format = formats or None
    if args.model is not None:
        if os.path.isdir(args.model):
            raise UsageError(f"MODEL {args.model} is a folder, not a model file")
        if not os.path.isfile(args.model):
            raise UsageError(f"model file not found: {args.model}")


def _shadow_config(args):
    from .shadow import ShadowConfig

    if args.no_shadows:
        return None
    settings = dict(args.shadow or [])
    try:
        return ShadowConfig(**settings)
    except (TypeError, ValueError) as exc:
        given = " ".join(f"{k}={v}" for k, v in settings.items())
        raise UsageError(f"--shadow {given}: {exc}") from None


def _cameras_and_lights(args, box, aspect):
    import wgpu_csm as wc
    from wgpu_csm import cameras as camsets

    sun_az, sun_el = args.sun if args.sun is not None else (215.0, 40.0)
    lights = [wc.DirectionalLight(direction=wc.sun_direction(math.radians(sun_az), math.radians(sun_el)))]
    fov = math.radians(args.fov if args.fov is not None else 50.0)
    if args.cameras:
        try:
            cams, file_lights = camsets.load_camera_file(args.cameras, aspect)
        except camsets.CameraFileError as exc:
            raise UsageError(f"--cameras {exc}") from None
        if file_lights is not None:
            if args.sun is not None:
                raise UsageError(f"--sun has no effect: {args.cameras} gives the lights")
            if args.sun_sweep:
                raise UsageError(f"--sun-sweep has no effect: {args.cameras} gives the lights (it replaced them)")
            lights = file_lights
    elif args.random:
        cams = camsets.random_views(box.center, _framing_radius(box, fov, aspect), args.random, seed=args.seed,
                                    fov=fov, aspect=aspect)
    else:
        n = args.orbit or args.turntable or 1
        elevation = args.elevation if args.elevation is not None else 25.0
        cams = camsets.turntable(box, n, elevation=math.radians(elevation), fov=fov, aspect=aspect)
    if args.sun_sweep:
        lights = [[lt] for lt in camsets.time_of_day(args.sun_sweep)]
        if len(cams) > 1 and args.sun_sweep > 1 and len(cams) != args.sun_sweep:
            raise UsageError(f"--sun-sweep {args.sun_sweep} gives {args.sun_sweep} suns for {len(cams)} cameras: "
                             "use the same count, or one of either")
    frames = max(len(cams), len(lights) if lights and isinstance(lights[0], list) else 1)
    if frames > MAX_FRAMES:
        raise UsageError(f"{frames} frames: at most {MAX_FRAMES} per job (file names have five digits)")
    return cams, lights


def _interrupt_handlers(stop: threading.Event, rendering: list[bool]):
    """SIGINT and SIGTERM stop the job once: while frames render (``rendering[0]``) by setting ``stop``, which
    render_batch reads between frames (a KeyboardInterrupt raised wherever the signal lands could cut a wgpu call
    in half, and its half-made object then prints a traceback when collected); before that, by raising
    KeyboardInterrupt. The batch then finishes the frames being written and saves the manifest; a second signal
    during that clean-up is ignored, a third exits at once."""
    count = [0]

    def handler(signum, _frame):
        count[0] += 1
        if count[0] == 1:
            stop.set()
            if not rendering[0]:
                raise KeyboardInterrupt
        if count[0] >= 3:
            os._exit(130)

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread (main() called from a worker thread): leave signals alone
            break
    return previous


def _image_settings(args) -> dict:
    """render_batch(image=...) from the render command's image flags (only those given)."""
    given = {"msaa": args.msaa, "environment": args.environment, "tonemap": args.tonemap,
             "exposure_ev": args.exposure_ev}
    return {k: v for k, v in given.items() if v is not None}


def _cmd_render(args) -> int:
    import wgpu_csm as wc
    from wgpu_csm.batch import BatchError, BatchInterrupted, _prepare_dir, remove_empty_folder, render_batch

    _check_render_args(args)
    shadows = _shadow_config(args)
    w, h = args.size
    aspect = w / h
    stop, rendering = threading.Event(), [False]
    previous = _interrupt_handlers(stop, rendering)
    try:
        if args.model:
            scene = wc.load(args.model)
            info = {"model": os.path.basename(args.model), "model_sha256": _file_sha256(args.model),
                    "ground": not args.no_ground}
        else:
            scene = wc.demo_scene()
            info = {"model": "demo scene"}
        # Frame the model itself: a loaded one before its ground goes under it, the demo scene without its ground.
        box = wc.model_bounds(scene, exclude=None if args.model else "ground")
        if args.model and not args.no_ground:
            wc.add_ground(scene)
        cams, lights = _cameras_and_lights(args, box, aspect)
        made = _missing_folders(args.out)  # what _prepare_dir makes, innermost first
        try:
            _prepare_dir(args.out)
        except BatchError as exc:
            raise UsageError(f"--out {args.out} is not a writable folder ({exc.reason})") from None
        rendering[0] = True  # from here a signal stops the job between frames (``stop``)
        try:
            manifest = render_batch(scene, cams, lights, shadows, outputs=args.outputs, out_dir=args.out,
                                    size=(w, h), formats=args.format, accumulate=args.accumulate, seed=args.seed,
                                    jitter_light=args.jitter_light, progress=not args.no_progress,
                                    resume=args.resume, overwrite=args.overwrite, scene_info=info,
                                    exr_multichannel=args.exr_multichannel, png_compression=args.png_compression,
                                    depth_png_scale=args.depth_png_scale, transforms_json=args.transforms_json,
                                    image=_image_settings(args), stop=stop)
        except BatchError as exc:  # refused before any frame: the folders this call made are not left behind
            for folder in made:
                if not remove_empty_folder(folder):
                    break  # another job made it (and those above it) after this one looked, and holds it now
            raise UsageError(_option_names(str(exc))) from None
    except BatchInterrupted as exc:
        print(f"interrupted after {exc.completed} of {exc.frames} frames; rerun with --resume", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted before the first frame; rerun with --resume", file=sys.stderr)
        return 130
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
    run = manifest["last_run"]
    notes = []
    if run["kept"]:
        notes.append(f"kept {run['kept']} verified from the previous run")
    if run["invalid"]:
        notes.append(f"rendered {run['invalid']} again: their files were missing or changed")
    if run["temporaries_removed"]:
        notes.append(f"removed {run['temporaries_removed']} temporary file(s) of an interrupted run")
    if run.get("previous_job_files_removed"):
        notes.append(f"removed {run['previous_job_files_removed']} file(s) of the folder's previous job")
    plural = "" if run["rendered"] == 1 else "s"
    print(f"wrote {run['rendered']} frame{plural}{' (' + '; '.join(notes) + ')' if notes else ''}: "
          f"{manifest['completed_frames']} of {manifest['frames']} frames in {os.path.abspath(args.out)} "
          f"(manifest.json)")
    return 0


def _framing_radius(box, fov: float, aspect: float) -> float:
    import math

    half = min(fov / 2.0, math.atan(math.tan(fov / 2.0) * aspect))
    return max(box.diagonal / 2.0, 1e-3) / math.sin(half) * 1.1


def _add_render_parser(sub) -> None:
    from ._validate import MAX_ACCUMULATE
    from .batch import OUTPUT_FORMATS
    from .imaging import EV_RANGE

    p = sub.add_parser(
        "render", help="render many views of a model (or the demo scene) to files with a manifest",
        description="Render a camera set to files: one file per output per frame, and manifest.json describing "
                    "the job (model hash, every camera and light, shadow config, files with their sizes and "
                    "SHA-256). Frames are written atomically; --resume keeps the verified frames of the same job "
                    "and renders the rest. Ctrl-C or SIGTERM stop after the frames in flight (exit 130).",
    )
    p.add_argument("model", nargs="?", help="glTF/GLB/OBJ/PLY file; default: the demo scene")
    cams = p.add_argument_group("camera set (one of; default: --orbit 1, one view of the scene)")
    cams.add_argument("--orbit", type=_COUNT, metavar="N", help="N views on a circle around the scene")
    cams.add_argument("--turntable", type=_COUNT, metavar="N", help="same as --orbit (a turntable of the model)")
    cams.add_argument("--random", type=_COUNT, metavar="N", help="N random views on a sphere (uses --seed)")
    cams.add_argument("--cameras", metavar="FILE", help="JSON or YAML file with 'cameras' (and optional 'lights')")
    p.add_argument("--elevation", type=_degrees_in(-90.0, 90.0),
                   help="orbit elevation in degrees, in (-90, 90) (default 25)")
    p.add_argument("--fov", type=_degrees_in(0.0, 180.0),
                   help="vertical field of view in degrees, in (0, 180) (default 50)")
    p.add_argument("--sun", type=_degrees_in(None, None), nargs=2, metavar=("AZ", "EL"),
                   help="sun azimuth and elevation (-90 to 90) in degrees (default 215 40)")
    p.add_argument("--sun-sweep", type=_COUNT, metavar="N", help="N suns over a day (sunrise to sunset), one per frame")
    p.add_argument("--size", type=_size, default=(640, 480), help="WxH (default 640x480)")
    p.add_argument("--outputs", type=_outputs_list, default=("color",),
                   help=f"comma-separated outputs: {','.join(OUTPUT_FORMATS)} (default color)")
    p.add_argument("--format", action="append", type=_format_setting, metavar="OUTPUT=FMT",
                   help="file format for an output: "
                   + "; ".join(f"{o}={'|'.join(f)}" for o, f in OUTPUT_FORMATS.items())
                   + " (the first is the default; depth=png16 is 16-bit PNG in --depth-png-scale units, "
                   "millimetres by default: up to 65.5 m, farther pixels are written as 65535 with a warning)")
    p.add_argument("--shadow", action="append", type=_parse_shadow_setting, metavar="FIELD=VALUE",
                   help="set any ShadowConfig field, e.g. --shadow shadow_mode=pcss --shadow cascade_count=3")
    p.add_argument("--no-shadows", action="store_true", help="render without shadows")
    look = p.add_argument_group("image (default: the Renderer's: 4x MSAA, sky environment, ACES)")
    look.add_argument("--msaa", type=int, choices=(1, 4), help="samples per pixel: 1 (no anti-aliasing) or 4")
    look.add_argument("--environment", choices=("sky", "hemisphere"),
                      help="ambient light: the sky environment or the flat hemisphere ambient")
    look.add_argument("--tonemap", choices=("aces", "agx", "linear"), help="tone map")
    look.add_argument("--exposure-ev", type=_number_in(*EV_RANGE, "stops"), metavar="EV",
                      help=f"exposure in stops ({EV_RANGE[0]:g} to {EV_RANGE[1]:g})")
    p.add_argument("--accumulate", type=_int_in(1, MAX_ACCUMULATE), default=1,
                   help=f"sub-frames averaged per frame, 1-{MAX_ACCUMULATE} (default 1)")
    p.add_argument("--jitter-light", action="store_true", help="with --accumulate: spread the sun over its disc")
    p.add_argument("--seed", type=_int_in(0), default=0, help="seed for random views and accumulation (default 0)")
    p.add_argument("--out", default="renders", help="output folder (default renders/)")
    p.add_argument("--resume", action="store_true",
                   help="keep the frames of the same job already in --out whose files match their checksums")
    p.add_argument("--overwrite", action="store_true",
                   help="without --resume: remove the frames of another job in --out and start over (refused "
                   "otherwise)")
    p.add_argument("--depth-png-scale", type=_positive_metres, default=0.001, metavar="METRES",
                   help="metres per unit of depth=png16 (default 0.001: millimetres, up to 65.5 m; 0.01 reaches 655 m)")
    p.add_argument("--png-compression", type=_int_in(0, 9), default=3, metavar="LEVEL",
                   help="zlib level of the PNG files, 0 (none) to 9 (smallest, slowest) (default 3)")
    p.add_argument("--exr-multichannel", action="store_true",
                   help="outputs written as exr (--format depth=exr ...) go into one multi-channel <index>.exr")
    p.add_argument("--transforms-json", action="store_true",
                   help="also write transforms.json (nerfstudio / instant-ngp cameras; depth when depth=png16)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-ground", action="store_true", help="do not add a ground plane under a loaded model")
    p.set_defaults(func=_cmd_render)


def main(argv: list[str] | None = None) -> int:
    from .batch import BatchWriteError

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
    p_view.add_argument("--frames", type=_int_in(1), metavar="N",
                        help="close after at least N frames, N >= 1 (for scripted smoke tests)")
    p_view.set_defaults(func=_cmd_view)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except BatchWriteError as exc:  # the disk, not the arguments: the job can be resumed
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (FileNotFoundError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # NoAdapterError and friends
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
