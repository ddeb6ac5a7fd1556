"""Offscreen batch rendering: many views to files, with a manifest, resume and optional Dask scale-out.

One renderer (device, pipelines) serves the whole batch; while the GPU renders frame i+1, writer threads encode
and write frame i. Every file is written to a temporary name and renamed, so a frame on disk is always
complete; ``manifest.json`` (also written atomically, as frames finish) says which frames are done, and
``resume=True`` skips them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ._validate import check_accumulation, check_size
from .camera import Camera
from .light import DirectionalLight
from .scene import Scene
from .shadow import ShadowConfig

__all__ = ["render_batch", "BatchError", "OUTPUT_FORMATS", "MANIFEST_NAME"]

MANIFEST_NAME = "manifest.json"
MANIFEST_VERSION = 1
# Output name -> file formats it can be written in (the first is the default).
OUTPUT_FORMATS = {
    "color": ("png",),
    "hdr": ("npy",),
    "depth": ("npy", "png16"),
    "normal": ("npy",),
    "visibility": ("npy", "png"),
    "cascade": ("npy", "png"),
    "contact": ("npy", "png"),
}


class BatchError(ValueError):
    """A batch job was asked for something it cannot do (the message says what)."""


# ---- helpers ------------------------------------------------------------------------------------------------


def _atomic_write(path: str, write: Callable[[str], None]) -> None:
    directory = os.path.dirname(path) or "."
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(path)[1], dir=directory)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _save_png(path: str, array: np.ndarray) -> None:
    from PIL import Image

    _atomic_write(path, lambda tmp: Image.fromarray(array).save(tmp, format="PNG"))


def _save_npy(path: str, array: np.ndarray) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.save(fh, array)

    _atomic_write(path, write)


def camera_record(cam: Camera) -> dict:
    return {"position": [float(v) for v in cam.position], "yaw": cam.yaw, "pitch": cam.pitch, "fov": cam.fov,
            "near": cam.near, "far": cam.far, "aspect": cam.aspect}


def light_record(light: DirectionalLight) -> dict:
    return {"direction": [float(v) for v in light.direction], "color": [float(v) for v in light.color],
            "intensity": light.intensity, "cast_shadows": light.cast_shadows}


def config_record(config: ShadowConfig | None) -> dict | None:
    if config is None:
        return None
    out = {}
    for f in dataclasses.fields(config):
        if f.init:
            v = getattr(config, f.name)
            out[f.name] = v.value if hasattr(v, "value") else v
    return out


def _frames(cameras, lights) -> list[tuple[Camera, list[DirectionalLight]]]:
    """Pair cameras with light sets: a flat list of lights applies to every camera; a list of lists is one
    set per frame; a single camera or a single set is broadcast to the other's length."""
    cams = list(cameras)
    if not cams:
        raise BatchError("cameras must hold at least one Camera")
    for i, c in enumerate(cams):
        if not isinstance(c, Camera):
            raise BatchError(f"cameras[{i}] must be a wgpu_csm.Camera, got {type(c).__name__}")
    lights = list(lights)
    per_frame = bool(lights) and all(isinstance(x, (list, tuple)) for x in lights)
    sets = [list(x) for x in lights] if per_frame else [lights]
    for k, s in enumerate(sets):
        for j, lt in enumerate(s):
            if not isinstance(lt, DirectionalLight):
                raise BatchError(f"lights[{k}][{j}] must be a wgpu_csm.DirectionalLight, got {type(lt).__name__}")
    n = max(len(cams), len(sets))
    if len(cams) not in (1, n) or len(sets) not in (1, n):
        raise BatchError(f"{len(cams)} cameras and {len(sets)} light sets: give equal counts, or one of either")
    return [(cams[i % len(cams)] if len(cams) > 1 else cams[0], sets[i] if len(sets) > 1 else sets[0])
            for i in range(n)]


# ---- the job ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class _Job:
    out_dir: str
    outputs: tuple[str, ...]
    formats: dict[str, str]
    size: tuple[int, int]
    shadows: ShadowConfig | None
    accumulate: int
    seed: int
    jitter_light: bool
    depth_png_scale: float

    def header(self, frames: int, adapter: str) -> dict:
        return {
            "version": MANIFEST_VERSION,
            "frames": frames,
            "size": list(self.size),
            "outputs": list(self.outputs),
            "formats": self.formats,
            "shadows": config_record(self.shadows),
            "accumulate": self.accumulate,
            "seed": self.seed,
            "jitter_light": self.jitter_light,
            "depth_png_scale_m": self.depth_png_scale if self.formats.get("depth") == "png16" else None,
            "adapter": adapter,
        }

    def file_names(self, index: int, light_count: int) -> dict[str, object]:
        names: dict[str, object] = {}
        for out in self.outputs:
            fmt = self.formats[out]
            ext = "png" if fmt in ("png", "png16") else "npy"
            if out == "visibility" and fmt == "png":
                names[out] = [f"{index:05d}_visibility{k}.png" for k in range(light_count)]
            else:
                names[out] = f"{index:05d}_{out}.{ext}"
        return names

    def write(self, index: int, frame, names: dict) -> None:
        d = self.out_dir
        for out in self.outputs:
            fmt = self.formats[out]
            value = getattr(frame, out)
            if out == "color":
                _save_png(os.path.join(d, names[out]), value)
            elif out == "depth" and fmt == "png16":
                # Linear depth in units of depth_png_scale metres; 0 = nothing drawn, 65535 = beyond range.
                q = np.where(np.isfinite(value), np.round(value / self.depth_png_scale), 0)
                _save_png(os.path.join(d, names[out]), np.clip(q, 0, 65535).astype(np.uint16))
            elif out == "visibility" and fmt == "png":
                for k, name in enumerate(names[out]):
                    _save_png(os.path.join(d, name), np.round(np.clip(value[k], 0, 1) * 255).astype(np.uint8))
            elif out in ("cascade", "contact") and fmt == "png":
                img = (value.astype(np.int16) + 1).astype(np.uint8) if out == "cascade" else \
                    np.round(np.clip(value, 0, 1) * 255).astype(np.uint8)
                _save_png(os.path.join(d, names[out]), img)
            else:
                _save_npy(os.path.join(d, names[out]), value)


def _check_outputs(outputs, formats) -> tuple[tuple[str, ...], dict[str, str]]:
    if isinstance(outputs, str):
        outputs = tuple(o.strip() for o in outputs.split(",") if o.strip())
    outputs = tuple(outputs)
    unknown = [o for o in outputs if o not in OUTPUT_FORMATS]
    if unknown or not outputs:
        raise BatchError(f"outputs must be a non-empty subset of {tuple(OUTPUT_FORMATS)}, got {outputs!r}")
    chosen = {o: OUTPUT_FORMATS[o][0] for o in outputs}
    for o, fmt in (formats or {}).items():
        if o not in OUTPUT_FORMATS:
            raise BatchError(f"formats: unknown output {o!r}; outputs are {tuple(OUTPUT_FORMATS)}")
        if fmt not in OUTPUT_FORMATS[o]:
            raise BatchError(f"formats[{o!r}] must be one of {OUTPUT_FORMATS[o]}, got {fmt!r}")
        chosen[o] = fmt
    return outputs, {o: chosen[o] for o in outputs}


def _prepare_dir(out_dir: str) -> str:
    path = os.path.abspath(os.fspath(out_dir))
    try:
        os.makedirs(path, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-", delete=True)
        probe.close()
    except OSError as exc:
        raise BatchError(f"out_dir {path!r} is not a writable folder: {exc.strerror or exc}") from None
    return path


class _Manifest:
    """The manifest on disk, rewritten atomically (at most every ``interval`` seconds, and at the end)."""

    def __init__(self, path: str, header: dict, done: dict[int, dict], interval: float = 0.5) -> None:
        self.path, self.header, self.done, self.interval = path, header, done, interval
        self.lock = threading.Lock()
        self._last = 0.0

    def add(self, entry: dict) -> None:
        with self.lock:
            self.done[entry["index"]] = entry
            if time.perf_counter() - self._last >= self.interval:
                self._write_locked()

    def as_dict(self, complete: bool) -> dict:
        frames = [self.done[i] for i in sorted(self.done)]
        return {**self.header, "complete": complete, "completed_frames": len(frames), "frame_records": frames}

    def write(self, complete: bool = False) -> None:
        with self.lock:
            self._write_locked(complete)

    def _write_locked(self, complete: bool = False) -> None:
        data = self.as_dict(complete)

        def write(tmp: str) -> None:
            with open(tmp, "w") as fh:
                json.dump(data, fh, indent=1)

        _atomic_write(self.path, write)
        self._last = time.perf_counter()


def _load_done(path: str, header: dict) -> dict[int, dict]:
    if not os.path.isfile(path):
        return {}
    try:
        with open(path) as fh:
            old = json.load(fh)
    except (OSError, ValueError) as exc:
        raise BatchError(f"cannot resume: {path} is unreadable ({exc})") from None
    keys = ("frames", "size", "outputs", "formats", "shadows", "accumulate", "seed", "jitter_light")
    changed = [k for k in keys if old.get(k) != header.get(k)]
    if changed:
        raise BatchError(f"cannot resume: {path} belongs to a job with other {', '.join(changed)}; "
                         "use another output folder or leave resume off")
    out_dir = os.path.dirname(path)
    done = {}
    for rec in old.get("frame_records", []):
        files = [f for v in rec.get("files", {}).values() for f in (v if isinstance(v, list) else [v])]
        if all(os.path.isfile(os.path.join(out_dir, f)) for f in files):
            done[int(rec["index"])] = rec
    return done


# ---- rendering ----------------------------------------------------------------------------------------------

_WORKER_RENDERERS: dict[tuple[int, int], object] = {}


def _renderer_for(size: tuple[int, int]):
    """One renderer per image size for this process's lifetime (Dask workers keep theirs between chunks)."""
    from .renderer import Renderer

    r = _WORKER_RENDERERS.get(size)
    if r is None:
        r = _WORKER_RENDERERS[size] = Renderer(*size)
    return r


def _render_frames(scene: Scene, frames, indices, job: _Job, renderer, on_done, writers: int) -> None:
    """Render ``indices`` in order; writer threads encode and save while the next frame renders."""
    pending = threading.BoundedSemaphore(max(2, writers * 2))  # frames in flight: bounded memory
    errors: list[BaseException] = []

    def finish(i, frame, names, cam, lights, t_render):
        try:
            t0 = time.perf_counter()
            job.write(i, frame, names)
            on_done({"index": i, "camera": camera_record(cam), "lights": [light_record(lt) for lt in lights],
                     "files": names, "timings": {"render_s": t_render, "write_s": time.perf_counter() - t0,
                                                 **frame.timings}})
        except BaseException as exc:  # noqa: BLE001 - re-raised on the rendering thread below
            errors.append(exc)
        finally:
            pending.release()

    with ThreadPoolExecutor(max_workers=max(1, writers), thread_name_prefix="wgpu-csm-writer") as pool:
        for i in indices:
            if errors:
                break
            cam, lights = frames[i]
            t0 = time.perf_counter()
            frame = renderer.render(scene, cam, lights, shadows=job.shadows, outputs=job.outputs,
                                    accumulate=job.accumulate, seed=job.seed + i, jitter_light=job.jitter_light,
                                    frame_index=i)
            t_render = time.perf_counter() - t0
            names = job.file_names(i, len(lights))
            pending.acquire()
            if writers == 0:  # serial: write before rendering the next frame
                finish(i, frame, names, cam, lights, t_render)
            else:
                pool.submit(finish, i, frame, names, cam, lights, t_render)
    if errors:
        raise errors[0]


def _dask_chunk(scene: Scene, frames, indices, job: _Job) -> list[dict]:
    """Runs on a Dask worker: render a chunk with the worker's long-lived renderer, return manifest entries."""
    entries: list[dict] = []
    _render_frames(scene, frames, indices, job, _renderer_for(job.size), entries.append, writers=2)
    return entries


class _Unset:
    def __repr__(self) -> str:
        return "<unset>"


_UNSET = _Unset()


def _shadows_argument(shadows, config) -> ShadowConfig | None:
    """The ``shadows`` argument with the renderer's meaning; the deprecated ``config`` mapped onto it."""
    if config is not _UNSET:
        warnings.warn("render_batch(config=...) is deprecated and will be removed in the next release: use "
                      "shadows=, as in Renderer.render (a ShadowConfig, None for no shadows; ShadowConfig() when "
                      "omitted). Note the change: config=None meant default shadows, shadows=None means none.",
                      DeprecationWarning, stacklevel=3)
        if not (isinstance(shadows, str) and shadows == "default"):
            raise BatchError("give shadows= or the deprecated config=, not both")
        shadows = ShadowConfig() if config is None else (None if config is False else config)
    if isinstance(shadows, str) and shadows == "default":
        return ShadowConfig()
    if shadows is False:
        warnings.warn("render_batch(shadows=False) is deprecated: use shadows=None for no shadows",
                      DeprecationWarning, stacklevel=3)
        return None
    if shadows is not None and not isinstance(shadows, ShadowConfig):
        raise BatchError(f"shadows must be a ShadowConfig or None (no shadows), got {type(shadows).__name__}")
    return shadows


def render_batch(
    scene: Scene,
    cameras: Sequence[Camera],
    lights: Sequence[DirectionalLight] | Sequence[Sequence[DirectionalLight]] = (),
    shadows: ShadowConfig | None | str = "default",
    *,
    outputs: Sequence[str] | str = ("color",),
    out_dir: str = "renders",
    size: tuple[int, int] = (640, 480),
    formats: dict[str, str] | None = None,
    accumulate: int = 1,
    seed: int = 0,
    jitter_light: bool = False,
    depth_png_scale: float = 0.001,
    progress: bool = True,
    resume: bool = False,
    writers: int = 2,
    client=None,
    chunk_size: int | None = None,
    config=_UNSET,
) -> dict:
    """Render every (camera, light set) to files in ``out_dir`` and return the manifest (also saved there).

    Args:
        scene: the scene, shared by all frames.
        cameras: the views (see ``wgpu_csm.cameras`` for orbits, turntables, paths, random views).
        lights: one light list for every frame, or one list per frame (e.g. ``cameras.time_of_day``);
            a single camera or light set is broadcast to the other's length.
        shadows: as in ``Renderer.render``: a ShadowConfig, ``None`` for no shadows; omitted, ``ShadowConfig()``.
        outputs: names from OUTPUT_FORMATS, as a sequence or a comma-separated string.
        out_dir: folder for the frames and ``manifest.json`` (created; must be writable).
        size: (width, height) in pixels.
        formats: per-output file format, e.g. ``{"depth": "png16"}`` (16-bit PNG in ``depth_png_scale`` metres).
        accumulate, seed, jitter_light: as in ``Renderer.render``; frame i uses seed ``seed + i``.
        progress: show a tqdm progress bar.
        resume: skip frames that the folder's manifest lists as complete and whose files exist.
        writers: threads encoding and writing files while the next frame renders (0: write each frame before
            rendering the next).
        client: a ``dask.distributed.Client``: frames are split into chunks rendered by its workers, each
            with one renderer for its lifetime; files land in ``out_dir`` (shared storage) and one manifest.
        chunk_size: frames per Dask task (default: frames / (2 x workers)).
        config: deprecated spelling of ``shadows`` with another meaning (``None`` = default shadows,
            ``False`` = none); warns with a DeprecationWarning.

    Returns: the manifest dict: job header (size, outputs, config, seed, ...) and ``frame_records`` per frame
    (camera, lights, file names, timings). Raises BatchError (a ValueError) for bad arguments before any frame.
    """
    if not isinstance(scene, Scene):
        raise BatchError(f"scene must be a wgpu_csm.Scene, got {type(scene).__name__}")
    try:
        size = check_size(*size)
    except (TypeError, ValueError) as exc:
        raise BatchError(f"size: {exc}") from None
    shadows = _shadows_argument(shadows, config)
    try:
        check_accumulation(accumulate, seed)
    except ValueError as exc:
        raise BatchError(str(exc)) from None
    if not (depth_png_scale > 0):
        raise BatchError(f"depth_png_scale must be > 0 metres, got {depth_png_scale!r}")
    outputs, formats = _check_outputs(outputs, formats)
    frames = _frames(cameras, lights)
    out_dir = _prepare_dir(out_dir)
    job = _Job(out_dir, outputs, formats, size, shadows, int(accumulate), int(seed), bool(jitter_light),
               float(depth_png_scale))

    renderer = None
    adapter = "dask workers"
    if client is None:
        renderer = _renderer_for(size)
        adapter = renderer.adapter_summary
    header = job.header(len(frames), adapter)
    manifest_path = os.path.join(out_dir, MANIFEST_NAME)
    done = _load_done(manifest_path, header) if resume else {}
    manifest = _Manifest(manifest_path, header, dict(done))
    todo = [i for i in range(len(frames)) if i not in done]

    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(frames), initial=len(done), unit="frame", desc="wgpu-csm render")

    def on_done(entry: dict) -> None:
        manifest.add(entry)
        if bar is not None:
            bar.update(1)

    try:
        if client is None:
            _render_frames(scene, frames, todo, job, renderer, on_done, writers)
        else:
            from dask.distributed import as_completed

            workers = max(1, len(client.scheduler_info().get("workers", {})))
            step = chunk_size or max(1, -(-len(todo) // (2 * workers)))
            # hash=False: a fresh key per job; a re-scattered identical scene would otherwise share the key of a
            # previous job's future and be released with it ("lost dependencies").
            scene_future = client.scatter(scene, broadcast=True, hash=False)
            futures = [client.submit(_dask_chunk, scene_future, frames, todo[k:k + step], job, pure=False)
                       for k in range(0, len(todo), step)]
            for fut in as_completed(futures):
                for entry in fut.result():
                    on_done(entry)
    finally:
        if bar is not None:
            bar.close()
        manifest.write(complete=len(manifest.done) == len(frames))
    return manifest.as_dict(len(manifest.done) == len(frames))
