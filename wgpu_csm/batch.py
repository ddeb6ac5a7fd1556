"""Offscreen batch rendering: many views to files, with a manifest, resume and optional Dask scale-out.

One renderer (device, pipelines) serves the whole batch; while the GPU renders frame i+1, writer threads encode
and write frame i. Every file is encoded in memory, written to a temporary name (``.wgpu-csm-tmp-...``) and
renamed, so a frame on disk is always complete, and its size and SHA-256 go into ``manifest.json``. The
manifest (also written atomically, as frames finish) records the job's identity: a hash of the scene's arrays,
every frame's camera and lights, the ShadowConfig, outputs, formats, size, seed and the package version.
``resume=True`` refuses a manifest of another job, naming what differs, and re-renders every frame whose files
are missing or do not match their recorded size and checksum.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import hashlib
import io
import json
import os
import re
import secrets
import threading
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import conventions
from ._validate import check_accumulation, check_size, shown
from .camera import Camera
from .light import DirectionalLight
from .outputs import OUTPUTS, id_table
from .scene import Material, Scene
from .shadow import ShadowConfig

__all__ = ["render_batch", "scene_digest", "BatchError", "ResumeError", "BatchWriteError", "BatchInterrupted",
           "OUTPUT_FORMATS", "MANIFEST_NAME", "TEMP_PREFIX"]

MANIFEST_NAME = "manifest.json"
# zlib level of the PNG files (0 none ... 9 smallest). 3 writes a 640x480 frame in about half the time of Pillow's
# default 6 (measured 16 against 27 ms for the matched no-AA demo frame, 23 against 45 ms for the default image) for
# files about 1.35x the size; the encoding shares the CPU with the renderer (lavapipe's "GPU" is the same cores).
PNG_COMPRESSION = 3
DASK_ADAPTER = "dask workers"  # the manifest's adapter of a job rendered by Dask workers (each has its own)
MANIFEST_VERSION = 2  # 2: job identity (scene hash, per-frame camera/light hashes) and per-file size + SHA-256
# Output name -> file formats it can be written in (the first is the default), from the output registry.
OUTPUT_FORMATS = {name: tuple(f.name for f in out.file_formats) for name, out in OUTPUTS.items()}
# Temporary files: TEMP_PREFIX + "<pid>-<8 hex>-" + the final name. Only names of exactly this shape are
# removed when a job starts in a folder (left over by a killed job).
TEMP_PREFIX = ".wgpu-csm-tmp-"
_TEMP_RE = re.compile(r"^\.wgpu-csm-tmp-\d+-[0-9a-f]{8}-")
# The names of a job's frame files (_Job.file_names): only these are removed when a job starts over a folder.
_FRAME_FILE_RE = re.compile(r"[0-9]{5,}(_[a-z_]+[0-9]*)?\.[a-z0-9]+", re.ASCII)
_DISK_FULL = (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))
# The one low-level write every file goes through (tests inject ENOSPC and short writes here).
_os_write = os.write


class BatchError(ValueError):
    """A batch job was asked for something it cannot do (the message says what)."""


class ResumeError(BatchError):
    """``resume=True`` found a manifest it cannot continue: unreadable, malformed, or of another job."""


class BatchWriteError(OSError):
    """Writing a frame or the manifest failed (a full disk, a quota, an I/O error). Nothing half-written is left:
    the manifest on disk lists only complete, checksummed frames, so the job can be resumed. ``errno`` is the
    underlying error's; the message names the folder."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM turned into KeyboardInterrupt) during ``render_batch``: the frames finished so far
    are on disk and in the manifest. ``completed`` and ``frames`` count them; ``manifest`` is the dict."""

    def __init__(self, completed: int, frames: int, manifest: dict) -> None:
        super().__init__(f"interrupted after {completed} of {frames} frames")
        self.completed, self.frames, self.manifest = completed, frames, manifest


# ---- files --------------------------------------------------------------------------------------------------


def _temp_path(path: str) -> str:
    directory, base = os.path.split(path)
    return os.path.join(directory, f"{TEMP_PREFIX}{os.getpid()}-{secrets.token_hex(4)}-{base}")


def _atomic_write(path: str, data) -> dict:
    """Write ``data`` (bytes, or a list of buffers written one after the other) to ``path`` through a temporary
    file and a rename; returns its size and SHA-256. On any failure (ENOSPC, a short write, an interrupt) the
    temporary file is removed and ``path`` is untouched."""
    chunks = [memoryview(c).cast("B") for c in (data if isinstance(data, list) else [data])]
    digest, size = hashlib.sha256(), 0
    tmp = _temp_path(path)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        try:
            for view in chunks:
                digest.update(view)
                size += len(view)
                while view:
                    n = _os_write(fd, view)
                    if n <= 0:  # a write that makes no progress: the device is full
                        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), tmp)
                    view = view[n:]
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return {"bytes": size, "sha256": digest.hexdigest()}


def _png_bytes(array: np.ndarray, compression: int = PNG_COMPRESSION) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(array).save(buf, format="PNG", compress_level=compression)
    return buf.getvalue()


def _exr_bytes(channels: dict, path: str) -> bytes:
    """The bytes of the EXR file ``path`` will hold. The OpenEXR bindings write to a path, so through a temporary
    file beside ``path`` (a name the resume's clean-up knows: one in $TMPDIR outlived a killed job, and filled
    another disk than the job's). A failed write is an OSError (the bindings raise their own error, which read
    as 'no adapter': exit 3)."""
    from .exr import write_exr

    tmp = _temp_path(path)
    try:
        try:
            write_exr(tmp, channels)
        except OSError:
            raise
        except Exception as exc:  # noqa: BLE001 - OpenEXR's own error for a failed write
            full = "No space left on device" in str(exc)
            raise OSError(errno.ENOSPC if full else errno.EIO, f"EXR write failed: {exc}", tmp) from None
        with open(tmp, "rb") as fh:
            return fh.read()
    finally:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass


def _npy_chunks(array: np.ndarray) -> list:
    """The bytes ``np.save`` writes, as [header, the array's own buffer]: no copy of the pixels."""
    a = np.ascontiguousarray(array)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, np.lib.format.header_data_from_array_1_0(a))
    return [header.getvalue(), a.reshape(-1).view(np.uint8)]


def _file_sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_error(exc: OSError, folder: str) -> BatchWriteError:
    what = os.strerror(exc.errno) if exc.errno else (exc.strerror or str(exc))
    return BatchWriteError(exc.errno, f"{what} writing {folder}")


def _start_over(out_dir: str, manifest_path: str, header: dict, frames, overwrite: bool) -> int:
    """A job started without resume over a folder holding a wgpu-csm job's manifest: the same job starts over, and
    another job's folder is refused unless ``overwrite`` (a quick run into the default folder would otherwise
    delete an earlier job's frames). Starting over removes the frame files that manifest lists and, if that job
    wrote one, its transforms.json (regular files of our names, in ``out_dir`` itself), so that none is left
    beside the new frames looking like one of them (a stale transforms.json described the old cameras for the new
    images). A manifest that cannot be read as a current one of ours (another program's, an older version's, a
    truncated one) is refused unless ``overwrite`` (it was replaced in silence, and a truncated one's frames were
    left beside the new ones); with it, the files of our frame names are removed. Returns the files removed."""
    try:
        old = _read_manifest(manifest_path)
    except ResumeError as exc:
        if not overwrite:
            reason = str(exc).removeprefix("cannot resume: ").split(". Use another output folder")[0]
            raise BatchError(f"{out_dir} holds a manifest this job cannot read as its own ({reason}): "
                             "overwrite=True (--overwrite) replaces it, removing the files of wgpu-csm frame names "
                             "there; or use another folder") from None
        return _remove_files(out_dir, [n for n in os.listdir(out_dir) if _FRAME_FILE_RE.fullmatch(n)])
    if old is None:
        return 0
    if not overwrite:
        diffs = _identity_differences(old, header, frames)
        if diffs:
            raise BatchError(f"{out_dir} holds the frames of another wgpu-csm job ({'; '.join(diffs)}): "
                             "overwrite=True (--overwrite) removes them and starts over; or use another folder")
    names = {"transforms.json"} if old.get("transforms_json") is True else set()
    for rec in old["frame_records"]:
        for value in rec["files"].values():
            for name in (value if isinstance(value, list) else [value]):
                if isinstance(name, str) and _FRAME_FILE_RE.fullmatch(name):
                    names.add(name)
    return _remove_files(out_dir, names)


def _remove_files(out_dir: str, names) -> int:
    """Remove the regular files ``names`` of ``out_dir`` (a previous job's); returns how many."""
    removed = 0
    for name in sorted(names):
        path = os.path.join(out_dir, name)
        if not os.path.isfile(path) or os.path.islink(path):
            continue  # a folder or a link of that name is not a frame this job wrote
        try:
            os.unlink(path)
            removed += 1
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise BatchWriteError(exc.errno, f"{exc.strerror} removing {path} (a frame of the folder's previous "
                                             "job)") from None
    return removed


def _clean_temporaries(out_dir: str) -> int:
    """Remove the temporary files a killed job left in ``out_dir`` (only names of our exact pattern)."""
    removed = 0
    for name in os.listdir(out_dir):
        if _TEMP_RE.match(name):
            try:
                os.unlink(os.path.join(out_dir, name))
                removed += 1
            except FileNotFoundError:
                pass
    return removed


# ---- records and identity -----------------------------------------------------------------------------------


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


def _record_hash(record) -> str:
    """A short hash of a JSON record (floats are written by repr, which round-trips exactly)."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def scene_digest(scene: Scene) -> str:
    """SHA-256 of everything in a Scene that reaches the image: each mesh's positions, normals, uvs and indices,
    each material's factors, modes and texture pixels, and the instances (mesh, material, transform). Names are
    left out. Computed once per batch job."""
    h = hashlib.sha256()

    def add(tag: str, value) -> None:
        if isinstance(value, np.ndarray):
            a = np.ascontiguousarray(value)
            h.update(f"{tag}:{a.dtype.str}{a.shape};".encode())
            h.update(a.data)
        else:
            h.update(f"{tag}={value!r};".encode())

    for k, mesh in enumerate(scene.meshes):
        for name in ("positions", "normals", "uvs", "indices"):
            add(f"mesh{k}.{name}", getattr(mesh, name))
    for k, mat in enumerate(scene.materials):
        for f in dataclasses.fields(Material):
            if f.name != "name":
                add(f"material{k}.{f.name}", getattr(mat, f.name))
    add("mesh_ids", scene.mesh_ids)
    add("material_ids", scene.material_ids)
    add("transforms", np.asarray(scene.transforms, dtype=np.float64))
    return h.hexdigest()


def _as_list(items, name: str, kind: str, hint: str = "") -> list:
    if isinstance(items, (str, bytes, dict)) or not hasattr(items, "__iter__"):
        raise BatchError(f"{name} must be a list of wgpu_csm.{kind}{hint}, got {type(items).__name__}")
    return list(items)


def _frames(cameras, lights) -> list[tuple[Camera, list[DirectionalLight]]]:
    """Pair cameras with light sets: a flat list of lights applies to every camera; a list of lists is one
    set per frame; a single camera or a single set is broadcast to the other's length."""
    cams = [cameras] if isinstance(cameras, Camera) else _as_list(cameras, "cameras", "Camera")
    if not cams:
        raise BatchError("cameras must hold at least one Camera")
    for i, c in enumerate(cams):
        if not isinstance(c, Camera):
            raise BatchError(f"cameras[{i}] must be a wgpu_csm.Camera, got {type(c).__name__}")
    if isinstance(lights, DirectionalLight):
        lights = [lights]
    lights = _as_list(lights, "lights", "DirectionalLight", " ([] for none, or one list a frame)")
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


def _frame_hashes(frames) -> dict[str, list[str]]:
    """Per-frame hashes of the camera and the light set (objects shared between frames are hashed once)."""
    memo: dict[tuple[str, int], str] = {}

    def once(kind: str, obj, record) -> str:
        key = (kind, id(obj))
        if key not in memo:
            memo[key] = _record_hash(record(obj))
        return memo[key]

    return {"camera": [once("c", cam, camera_record) for cam, _ in frames],
            "lights": [once("l", lights, lambda s: [light_record(lt) for lt in s]) for _, lights in frames]}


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
    exr_multichannel: bool = False  # every output written as exr goes into one <index>.exr
    image: dict = dataclasses.field(default_factory=dict)  # Renderer image settings (check_image)
    png_compression: int = PNG_COMPRESSION  # zlib level of the PNG files

    def header(self, frames, scene: dict) -> dict:
        from . import __version__

        return {
            "version": MANIFEST_VERSION,
            "package_version": __version__,
            "frames": len(frames),
            "size": list(self.size),
            "outputs": list(self.outputs),
            "formats": self.formats,
            "shadows": config_record(self.shadows),
            "accumulate": self.accumulate,
            "seed": self.seed,
            "jitter_light": self.jitter_light,
            "depth_png_scale_m": self.depth_png_scale if self.formats.get("depth") == "png16" else None,
            "exr_multichannel": self.exr_multichannel,
            "png_compression": self.png_compression if self.writes_png else None,
            "image": image_record(self.image),
            "scene": scene,
            "frame_hashes": _frame_hashes(frames),
            "adapter": None,
            "transforms_json": False,  # set by render_batch: whether the job writes one (removed on a start over)
        }

    def file_format(self, out: str):
        return OUTPUTS[out].file_format(self.formats[out])

    @property
    def writes_png(self) -> bool:
        return any(self.file_format(out).extension == "png" for out in self.outputs)

    def file_names(self, index: int, light_count: int) -> dict[str, object]:
        names: dict[str, object] = {}
        for out in self.outputs:
            fmt = self.file_format(out)
            if fmt.extension == "exr" and self.exr_multichannel:
                names[out] = f"{index:05d}.exr"
            elif fmt.per_light:
                names[out] = [f"{index:05d}_{out}{k}.{fmt.extension}" for k in range(light_count)]
            else:
                names[out] = f"{index:05d}_{out}.{fmt.extension}"
        return names

    def _encoded(self, frame, names: dict):
        """(file name, bytes) for each file of a frame, encoded in memory by the output registry's formats."""
        options = {"depth_png_scale": self.depth_png_scale}
        merged: dict[str, dict] = {}  # exr_multichannel: file name -> channels of every exr output
        for out in self.outputs:
            fmt = self.file_format(out)
            items = fmt.encode(getattr(frame, out), options)
            if fmt.extension == "exr" and self.exr_multichannel:
                merged.setdefault(names[out], {}).update(items[0])
                continue
            files = names[out] if isinstance(names[out], list) else [names[out]]
            for name, item in zip(files, items, strict=True):
                if fmt.extension == "png":
                    yield name, _png_bytes(item, self.png_compression)
                elif fmt.extension == "exr":
                    yield name, _exr_bytes(item, os.path.join(self.out_dir, name))
                else:
                    yield name, _npy_chunks(item)
        for name, channels in merged.items():
            yield name, _exr_bytes(channels, os.path.join(self.out_dir, name))

    def depth_outside_png(self, frame) -> tuple[int, int]:
        """Drawn pixels whose depth a 16-bit depth PNG cannot hold: (nearer than half a unit, written as 1, the
        nearest a drawn pixel can be; beyond 65534.5 units, written as 65535, 'beyond range'); (0, 0) for other
        formats."""
        if self.formats.get("depth") != "png16" or frame.depth is None:
            return 0, 0
        units = frame.depth / self.depth_png_scale
        drawn = np.isfinite(frame.depth)
        return int(np.count_nonzero(drawn & (units < 0.5))), int(np.count_nonzero(drawn & (units >= 65534.5)))

    def write(self, index: int, frame, names: dict) -> dict[str, dict]:
        """Write a frame's files; returns {file name: {"bytes", "sha256"}}. If one file fails, the frame's files
        written so far are removed too (the frame is not in the manifest, resume renders it again) and a
        BatchWriteError names the folder."""
        written: dict[str, dict] = {}
        try:
            for name, data in self._encoded(frame, names):
                written[name] = _atomic_write(os.path.join(self.out_dir, name), data)
        except BaseException as exc:
            for name in written:
                try:
                    os.unlink(os.path.join(self.out_dir, name))
                except OSError:
                    pass
            if isinstance(exc, OSError) and not isinstance(exc, BatchWriteError):
                raise _write_error(exc, self.out_dir) from None
            raise
        return written


def _flat_files(files: dict) -> list[str]:
    return [f for v in files.values() for f in (v if isinstance(v, list) else [v])]


def _check_outputs(outputs, formats) -> tuple[tuple[str, ...], dict[str, str]]:
    if isinstance(outputs, str):
        outputs = tuple(o.strip() for o in outputs.split(",") if o.strip())
    outputs = tuple(outputs)
    unknown = [o for o in outputs if o not in OUTPUT_FORMATS]
    if unknown or not outputs:
        raise BatchError(f"outputs must be a non-empty subset of {tuple(OUTPUT_FORMATS)}, got {outputs!r}")
    twice = sorted({o for o in outputs if outputs.count(o) > 1})
    if twice:
        raise BatchError(f"outputs lists {twice[0]!r} more than once: {outputs!r}")
    chosen = {o: OUTPUT_FORMATS[o][0] for o in outputs}
    if formats is not None and not isinstance(formats, dict):
        raise BatchError(f"formats must be a dict of output -> format, got {type(formats).__name__}")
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
        probe = _temp_path(os.path.join(path, "write-test"))
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        os.unlink(probe)
    except OSError as exc:
        reason = "a file of that name is in the way" if isinstance(exc, (FileExistsError, NotADirectoryError)) \
            else (exc.strerror or str(exc))
        err = BatchError(f"out_dir {path!r} is not a writable folder: {reason}")
        err.reason = reason
        raise err from None
    return path


class _Manifest:
    """The manifest on disk, rewritten atomically (at most every ``interval`` seconds, and at the end).
    ``on_disk`` counts the frames listed by the last manifest that reached the disk."""

    def __init__(self, path: str, header: dict, done: dict[int, dict], interval: float = 0.5) -> None:
        self.path, self.header, self.done, self.interval = path, header, done, interval
        self.lock = threading.Lock()
        self._last = 0.0
        self.on_disk = 0
        self.run = {"rendered": 0, "kept": len(done), "invalid": 0, "temporaries_removed": 0,
                    "previous_job_files_removed": 0}

    def add(self, entry: dict) -> None:
        with self.lock:
            self.done[entry["index"]] = entry
            self.run["rendered"] += 1
            if time.perf_counter() - self._last >= self.interval:
                self._write_locked()

    def as_dict(self, complete: bool) -> dict:
        frames = [self.done[i] for i in sorted(self.done)]
        return {**self.header, "complete": complete, "completed_frames": len(frames), "last_run": dict(self.run),
                "frame_records": frames}

    def write(self, complete: bool = False) -> None:
        with self.lock:
            self._write_locked(complete)

    def try_write(self) -> None:
        """Write if possible; after a failure the previous manifest (consistent, only fewer frames) stays."""
        try:
            self.write(complete=len(self.done) == self.header["frames"])
        except OSError:
            pass

    def _write_locked(self, complete: bool = False) -> None:
        data = self.as_dict(complete)
        try:
            _atomic_write(self.path, json.dumps(data, indent=1).encode())
        except OSError as exc:
            raise _write_error(exc, os.path.dirname(self.path)) from None
        self.on_disk = len(self.done)
        self._last = time.perf_counter()


# ---- resume -------------------------------------------------------------------------------------------------


class _FolderLock:
    """An exclusive flock on a folder's own descriptor: no file in the folder, released when ``close`` is called or
    the process ends, however it ends."""

    def __init__(self, fd: int | None) -> None:
        self.fd = fd

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def _lock_folder(out_dir: str) -> _FolderLock:
    """Lock ``out_dir`` for one job; BatchError when another job (another process, or another render_batch in this
    one) holds it. Where the platform has no flock (Windows), no lock."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on this project's platforms
        return _FolderLock(None)
    try:
        fd = os.open(out_dir, os.O_RDONLY)
    except OSError as exc:
        raise _write_error(exc, out_dir) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise BatchError(f"{out_dir} is being written by another wgpu-csm job: wait for it to finish, or use another "
                         "output folder") from None
    except OSError:  # a filesystem without flock (some network and FUSE mounts): run as before, unlocked
        os.close(fd)
        return _FolderLock(None)
    return _FolderLock(fd)


def remove_empty_folder(path: str) -> bool:
    """Remove ``path`` if it is an empty folder no other job holds, holding its lock meanwhile (a job that made and
    locked it after the caller looked keeps it); False where another job holds it."""
    try:
        lock = _lock_folder(path)
    except BatchError:
        return False
    except OSError:
        return True  # gone already, or not a folder we can open: nothing of ours to remove
    try:
        with contextlib.suppress(OSError):  # (only if empty)
            os.rmdir(path)
    finally:
        lock.close()
    return True


def _read_manifest(path: str) -> dict | None:
    """The previous manifest, checked for shape (BatchError if it is not one); None if there is none."""
    if not os.path.lexists(path):
        return None
    try:
        with open(path, "rb") as fh:
            old = json.loads(fh.read().decode("utf-8"))
    except (OSError, ValueError) as exc:
        raise ResumeError(f"cannot resume: {path} is unreadable ({exc})") from None
    if not isinstance(old, dict):
        raise ResumeError(f"cannot resume: {path} is not a wgpu-csm batch manifest (its top level is a "
                         f"{type(old).__name__}, not an object)")
    if old.get("version") != MANIFEST_VERSION:
        raise ResumeError(f"cannot resume: {path} has manifest version {old.get('version')!r}; this wgpu-csm "
                         f"writes version {MANIFEST_VERSION} (with the job's identity and file checksums) and "
                         "cannot verify the old one. Use another output folder, or leave resume off")
    hashes = old.get("frame_hashes")
    if not isinstance(old.get("scene"), dict) or not isinstance(hashes, dict) or not all(
            isinstance(hashes.get(k), list) for k in ("camera", "lights")):
        raise ResumeError(f"cannot resume: {path} lacks the job's identity ('scene' and 'frame_hashes')")
    records = old.get("frame_records")
    if not isinstance(records, list):
        raise ResumeError(f"cannot resume: {path} has no 'frame_records' list")
    seen = set()
    for k, rec in enumerate(records):
        index = rec.get("index") if isinstance(rec, dict) else None
        if isinstance(index, bool) or not isinstance(index, int):
            raise ResumeError(f"cannot resume: {path}: frame_records[{k}] has no integer 'index'")
        if index in seen:
            raise ResumeError(f"cannot resume: {path}: frame {index} is listed twice in frame_records")
        if not isinstance(rec.get("files"), dict) or not isinstance(rec.get("checksums"), dict):
            raise ResumeError(f"cannot resume: {path}: frame {index} has no 'files' and 'checksums'")
        seen.add(index)
    return old


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(v)


def _record_diff(old, new) -> str:
    """'field old -> new' for the fields of two records (dicts or lists of dicts) that differ."""
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return f"{len(old)} lights -> {len(new)}"
        parts = [f"light {j}: {d}" for j, (a, b) in enumerate(zip(old, new, strict=True)) if (d := _record_diff(a, b))]
        return "; ".join(parts)
    if isinstance(old, dict) and isinstance(new, dict):
        parts = []
        for k in new:
            a, b = old.get(k), new.get(k)
            if a != b:
                fa, fb = _fmt(a), _fmt(b)
                parts.append(f"{k} {fa} -> {fb}" if fa != fb else f"{k} {a!r} -> {b!r}")
        return ", ".join(parts)
    return ""


def _identity_differences(old: dict, header: dict, frames) -> list[str]:
    """What differs between the job that wrote ``old`` and this one, in words (empty: the same job)."""
    diffs = []
    if old.get("package_version") != header["package_version"]:
        diffs.append(f"it was written by wgpu-csm {old.get('package_version')}, this is {header['package_version']}")
    # Another GPU or driver renders other bytes (the reference renders are bit-exact only on the same driver), so
    # its frames and this one's would not be one job's. Dask jobs record no single adapter: not compared.
    a, b = old.get("adapter"), header["adapter"]
    if isinstance(a, str) and isinstance(b, str) and DASK_ADAPTER not in (a, b) and a != b:
        diffs.append(f"it was rendered on {a!r}, this renderer is {b!r}")
    o, n = old.get("scene") or {}, header["scene"]
    if o.get("model_sha256") != n.get("model_sha256"):
        diffs.append(f"it was written for a different model ({o.get('model') or 'no model file'}, sha256 "
                     f"{str(o.get('model_sha256'))[:16]}; this job's {n.get('model') or 'no model file'} has "
                     f"sha256 {str(n.get('model_sha256'))[:16]})")
    else:
        extra = [k for k in sorted(set(o) | set(n)) if k not in ("sha256", "model", "model_sha256")
                 and o.get(k) != n.get(k)]
        diffs += [f"scene {k} was {o.get(k)!r}, this job has {n.get(k)!r}" for k in extra]
        if not extra and o.get("sha256") != n.get("sha256"):
            diffs.append(f"it was written for a different scene (its geometry, materials or transforms differ: "
                         f"sha256 {str(o.get('sha256'))[:16]}, this job's {n['sha256'][:16]})")
    for key, label in (("frames", "frame count"), ("size", "size"), ("outputs", "outputs"), ("formats", "formats"),
                       ("accumulate", "accumulate"), ("seed", "seed"), ("jitter_light", "jitter_light"),
                       ("depth_png_scale_m", "depth PNG scale (m)"), ("png_compression", "PNG compression"),
                       ("exr_multichannel", "EXR multichannel"), ("transforms_json", "transforms_json"),
                       ("image", "image settings")):
        if old.get(key) != header[key]:
            diffs.append(f"{label} was {_fmt(old.get(key))}, this job has {_fmt(header[key])}")
    os_, ns = old.get("shadows"), header["shadows"]
    if (os_ is None) != (ns is None):
        diffs.append("it was rendered without shadows, this job has shadows" if os_ is None
                     else "it was rendered with shadows, this job has none")
    elif os_ != ns:
        # A record that is not a dict (a hand-edited manifest) has no fields to compare: show it.
        diffs.append(f"shadow config differs ({_record_diff(os_, ns) or f'its record is {shown(os_)}'})")
    old_hashes = old.get("frame_hashes") or {}
    records = {r["index"]: r for r in old.get("frame_records", [])}
    for kind, label, record in (("camera", "camera", lambda f: camera_record(f[0])),
                                ("lights", "lights", lambda f: [light_record(lt) for lt in f[1]])):
        before, now = old_hashes.get(kind) or [], header["frame_hashes"][kind]
        if not isinstance(before, list) or len(before) != old.get("frames"):
            count = len(before) if isinstance(before, list) else "no"
            diffs.append(f"its manifest holds {count} {label} hashes for its {_fmt(old.get('frames'))} frames "
                         "(edited or truncated)")
            continue
        # (A job of another frame count: that is reported above; its frames in common are compared here.)
        bad = [i for i in range(min(len(before), len(now))) if before[i] != now[i]]
        if not bad:
            continue
        i = bad[0]
        detail = _record_diff(records[i].get(kind), record(frames[i])) if i in records else ""
        verb = "differs" if kind == "camera" else "differ"
        head = f"frame {i}'s {label} {verb}" if len(bad) == 1 else \
            f"the {label}{'s' if kind == 'camera' else ''} of {len(bad)} frames differ, first frame {i}'s"
        diffs.append(head + (f": {detail}" if detail else ""))
    return diffs


def _verified_frames(old: dict, job: _Job, frames) -> tuple[dict[int, dict], int]:
    """The previous frames whose every file exists with its recorded size and SHA-256 (read back and hashed),
    and how many failed that check (they are rendered again)."""
    records = old["frame_records"]

    def ok(rec) -> bool:
        i = rec.get("index") if isinstance(rec, dict) else None
        if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(frames):
            return False
        cam, lights = frames[i]
        # The record must be the one this job writes for that frame (its camera and lights, not only their hashes
        # in the header): an edited record would otherwise be kept and written back.
        expected = {"camera": camera_record(cam), "lights": [light_record(lt) for lt in lights],
                    "camera_conventions": conventions.camera_record(cam, *job.size)}
        try:
            if any(_record_hash(rec.get(k)) != _record_hash(v) for k, v in expected.items()):
                return False
        except (TypeError, ValueError):  # not JSON a record can hold
            return False
        if rec.get("files") != job.file_names(i, len(lights)):
            return False
        for name in _flat_files(rec["files"]):
            info = rec["checksums"].get(name)
            path = os.path.join(job.out_dir, name)
            try:
                if (not isinstance(info, dict) or not os.path.isfile(path)
                        or os.path.getsize(path) != info.get("bytes") or _file_sha256(path) != info.get("sha256")):
                    return False
            except OSError:
                return False
        return True

    with ThreadPoolExecutor(max_workers=4, thread_name_prefix="wgpu-csm-verify") as pool:
        good = list(pool.map(ok, records))
    done = {rec["index"]: rec for rec, g in zip(records, good, strict=True) if g}
    return done, len(records) - len(done)


# ---- rendering ----------------------------------------------------------------------------------------------

_WORKER_RENDERERS: dict[tuple, object] = {}

# Renderer settings a batch job may set (``render_batch(image=...)``); the rest keep the Renderer's defaults.
IMAGE_SETTINGS = ("msaa", "environment", "tonemap", "exposure", "exposure_ev", "dither", "background",
                  "ambient_sky", "ambient_ground")


def check_image(image) -> dict:
    """``render_batch(image=...)``: a dict of Renderer image settings (IMAGE_SETTINGS), each validated as the
    Renderer validates it; ``environment`` by name only ('sky', 'hemisphere' or None), so the manifest can record
    it. Returns the settings with JSON-friendly values (tuples as lists)."""
    if image is None:
        return {}
    if not isinstance(image, dict):
        raise BatchError(f"image must be a dict of Renderer settings ({', '.join(IMAGE_SETTINGS)}), "
                         f"got {type(image).__name__}")
    unknown = sorted(set(image) - set(IMAGE_SETTINGS), key=str)
    if unknown:
        raise BatchError(f"image: unknown setting(s) {unknown}; valid: {', '.join(IMAGE_SETTINGS)}")
    if "exposure" in image and "exposure_ev" in image:
        raise BatchError("image: give exposure (a linear multiplier) or exposure_ev (stops), not both")
    env = image.get("environment", "sky")
    if not (env is None or (isinstance(env, str) and env in ("sky", "hemisphere"))):
        raise BatchError(f"image: environment must be 'sky', 'hemisphere' or None in a batch job (the manifest "
                         f"records it by name), got {env!r}")
    from .render_settings import RenderSettings

    probe = RenderSettings()
    out = {}
    for key in IMAGE_SETTINGS:
        if key not in image:
            continue
        try:
            setattr(probe, key, image[key])
        except (TypeError, ValueError) as exc:
            raise BatchError(f"image: {exc}") from None
        value = image[key]
        out[key] = [float(v) for v in value] if isinstance(value, (tuple, list, np.ndarray)) else value
    return out


def image_record(image: dict) -> dict:
    """The manifest's record of a job's image settings: every IMAGE_SETTINGS key, the Renderer's default where
    the job gave none, so that a change of the library's defaults shows on resume as a different job."""
    import inspect

    from .renderer import Renderer

    defaults = {k: p.default for k, p in inspect.signature(Renderer.__init__).parameters.items()
                if k in IMAGE_SETTINGS}
    rec = {k: image.get(k, defaults[k]) for k in IMAGE_SETTINGS}
    return {k: [float(x) for x in v] if isinstance(v, (tuple, list)) else v for k, v in rec.items()}


def _renderer_key(size: tuple[int, int], image: dict) -> tuple:
    return size, json.dumps(image, sort_keys=True)


def _renderer_for(size: tuple[int, int], image: dict | None = None):
    """One renderer per image size and settings for this process's lifetime (Dask workers keep theirs between
    chunks)."""
    from .renderer import Renderer

    image = image or {}
    key = _renderer_key(size, image)
    r = _WORKER_RENDERERS.get(key)
    if r is None:
        kwargs = dict(image)
        if kwargs.get("environment") == "hemisphere":
            kwargs["environment"] = None
        r = _WORKER_RENDERERS[key] = Renderer(*size, **kwargs)
    return r


def _stop_requested(stop: threading.Event | None) -> None:
    """Raise KeyboardInterrupt (handled as Ctrl-C) when the job's stop event is set: between frames only."""
    if stop is not None and stop.is_set():
        raise KeyboardInterrupt


def _render_frames(scene: Scene, frames, indices, job: _Job, renderer, on_done, writers: int,
                   stop: threading.Event | None = None) -> None:
    """Render ``indices`` in order; writer threads encode and save while the next frame renders. ``stop``: checked
    before each frame (render_batch)."""
    pending = threading.BoundedSemaphore(max(2, writers * 2))  # frames in flight: bounded memory
    errors: list[BaseException] = []

    def finish(i, frame, names, cam, lights, t_render):
        try:
            t0 = time.perf_counter()
            checksums = job.write(i, frame, names)
            entry = {"index": i, "camera": camera_record(cam), "lights": [light_record(lt) for lt in lights],
                     "camera_conventions": conventions.camera_record(cam, *job.size),
                     "files": names, "checksums": checksums,
                     "timings": {"render_s": t_render, "write_s": time.perf_counter() - t0, **frame.timings}}
            below, beyond = job.depth_outside_png(frame)
            if below:
                entry["depth_below_png_range"] = below
            if beyond:
                entry["depth_beyond_png_range"] = beyond
            on_done(entry)
        except BaseException as exc:  # noqa: BLE001 - re-raised on the rendering thread below
            errors.append(exc)
        finally:
            pending.release()

    # On an interrupt the with-block still waits for the writers: frames already rendered are finished.
    with ThreadPoolExecutor(max_workers=max(1, writers), thread_name_prefix="wgpu-csm-writer") as pool:
        for i in indices:
            if errors:
                break
            _stop_requested(stop)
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
    _render_frames(scene, frames, indices, job, _renderer_for(job.size, job.image), entries.append, writers=2)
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


def _check_scene_info(scene_info) -> dict:
    if scene_info is None:
        return {}
    if not isinstance(scene_info, dict) or "sha256" in scene_info or not all(isinstance(k, str) for k in scene_info):
        raise BatchError("scene_info must be a dict with string keys (other than 'sha256'), e.g. "
                         "{'model': 'duck.glb', 'model_sha256': '...'}")
    try:
        json.dumps(scene_info)
    except (TypeError, ValueError) as exc:
        raise BatchError(f"scene_info must be JSON-serialisable: {exc}") from None
    return dict(scene_info)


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
    png_compression: int = PNG_COMPRESSION,
    progress: bool = True,
    resume: bool = False,
    overwrite: bool = False,
    writers: int = 2,
    client=None,
    chunk_size: int | None = None,
    scene_info: dict | None = None,
    exr_multichannel: bool = False,
    transforms_json: bool = False,
    image: dict | None = None,
    stop: threading.Event | None = None,
    config=_UNSET,
) -> dict:
    """Render every (camera, light set) to files in ``out_dir`` and return the manifest (also saved there).

    Args:
        scene: the scene, shared by all frames.
        cameras: the views (see ``wgpu_csm.cameras`` for orbits, turntables, paths, random views, camera files).
        lights: one light list for every frame, or one list per frame (e.g. ``cameras.time_of_day``);
            a single camera or light set is broadcast to the other's length.
        shadows: as in ``Renderer.render``: a ShadowConfig, ``None`` for no shadows; omitted, ``ShadowConfig()``.
        outputs: names from OUTPUT_FORMATS, as a sequence or a comma-separated string.
        out_dir: folder for the frames and ``manifest.json`` (created; must be writable).
        size: (width, height) in pixels.
        formats: per-output file format, e.g. ``{"depth": "png16"}`` (16-bit PNG in ``depth_png_scale`` metres).
        accumulate, seed, jitter_light: as in ``Renderer.render``; frame i uses seed ``seed + i``.
        png_compression: zlib level of the PNG files, 0 (none) to 9 (smallest, slowest); default 3, about half
            the encoding time of Pillow's default 6 for files ~1.35x the size. The pixels are the same at every level.
        progress: show a tqdm progress bar.
        resume: keep the frames of the folder's manifest whose files match their recorded size and SHA-256,
            render the rest. A manifest of another job (scene, cameras, lights, shadows, outputs, formats, size,
            seed, accumulation, package version, and the GPU adapter and driver unless Dask renders either run) is
            refused with a BatchError naming what differs.
        overwrite: without resume, a folder holding another job's manifest is refused (BatchError naming what
            differs) unless this is True; then, as for the same job started again, the frame files that manifest
            lists and the transforms.json it wrote are removed first (other files stay). Both with resume is a
            BatchError.
        writers: threads encoding and writing files while the next frame renders (0: write each frame before
            rendering the next).
        client: a ``dask.distributed.Client``: frames are split into chunks rendered by its workers, each
            with one renderer for its lifetime; files land in ``out_dir`` (shared storage) and one manifest.
        chunk_size: frames per Dask task (default: frames / (2 x workers)).
        scene_info: more of the scene's identity, recorded under the manifest's ``scene`` and compared on resume
            (except the key ``model``, a display name), e.g. the model file's SHA-256 as the CLI records it.
            The scene's arrays are always hashed (``scene_digest``), once per job.
        image: Renderer image settings for every frame, e.g. ``{"msaa": 1, "environment": "hemisphere"}``
            (``IMAGE_SETTINGS``: msaa, environment by name, tonemap, exposure or exposure_ev, dither, background,
            ambient_sky, ambient_ground); the others keep the Renderer's defaults. Recorded in the manifest.
        stop: an event that, once set, stops the job before its next frame as Ctrl-C does (BatchInterrupted,
            the frames in flight finished and listed): a caller's signal handler or a GUI's cancel button sets it,
            so the stop never lands inside a GPU call.
        config: deprecated spelling of ``shadows`` with another meaning (``None`` = default shadows,
            ``False`` = none); warns with a DeprecationWarning.

    Returns: the manifest dict: job header (size, outputs, shadows, seed, scene hash, per-frame camera and light
    hashes, ...), ``last_run`` (frames rendered, kept and found invalid by this call) and ``frame_records`` per
    finished frame (camera, lights, file names, their sizes and SHA-256, timings).

    Raises: BatchError (a ValueError) for bad arguments or a manifest of another job, before any frame;
    BatchWriteError (an OSError) when a file cannot be written, e.g. "No space left on device writing <folder>";
    BatchInterrupted (a KeyboardInterrupt) on Ctrl-C. In each case the manifest on disk lists exactly the
    complete frames, and ``resume=True`` continues the job.
    """
    if not isinstance(scene, Scene):
        raise BatchError(f"scene must be a wgpu_csm.Scene, got {type(scene).__name__}")
    if not (isinstance(size, (tuple, list)) and len(size) == 2):
        raise BatchError(f"size must be (width, height), got {size!r}")
    try:
        size = check_size(*size)
    except (TypeError, ValueError) as exc:
        raise BatchError(f"size: {exc}") from None
    shadows = _shadows_argument(shadows, config)
    try:
        check_accumulation(accumulate, seed)
    except ValueError as exc:
        raise BatchError(str(exc)) from None
    if not (isinstance(depth_png_scale, (int, float)) and np.isfinite(depth_png_scale) and depth_png_scale > 0):
        raise BatchError(f"depth_png_scale must be a finite number > 0 (metres), got {depth_png_scale!r}")
    if isinstance(png_compression, (bool, np.bool_)) or not isinstance(png_compression, (int, np.integer)) \
            or not 0 <= png_compression <= 9:
        raise BatchError(f"png_compression must be an integer in [0, 9] (zlib level), got {png_compression!r}")
    if isinstance(writers, bool) or not isinstance(writers, int) or not 0 <= writers <= 64:
        raise BatchError(f"writers must be an integer in [0, 64], got {writers!r}")
    if stop is not None and not callable(getattr(stop, "is_set", None)):
        raise BatchError(f"stop must be a threading.Event or None, got {type(stop).__name__}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int)
                                   or chunk_size < 1):
        raise BatchError(f"chunk_size must be an integer >= 1 or None, got {chunk_size!r}")
    info = _check_scene_info(scene_info)
    image = check_image(image)
    outputs, formats = _check_outputs(outputs, formats)
    for name, flag in (("exr_multichannel", exr_multichannel), ("transforms_json", transforms_json),
                       ("overwrite", overwrite)):
        if not isinstance(flag, (bool, np.bool_)):
            raise BatchError(f"{name} must be True or False, got {flag!r}")
    if overwrite and resume:
        raise BatchError("resume and overwrite: choose one (resume keeps this job's verified frames, overwrite "
                         "removes another job's frames and starts over)")
    frames = _frames(cameras, lights)
    try:  # frame i renders with seed + i: the last one must be a valid seed too
        check_accumulation(accumulate, int(seed) + len(frames) - 1)
    except ValueError as exc:
        raise BatchError(f"{exc} (frame {len(frames) - 1}'s seed, {int(seed)} + {len(frames) - 1})") from None
    if transforms_json:
        if "color" not in outputs:
            raise BatchError("transforms_json needs the 'color' output (its frames' file_path)")
        if len({round(cam.fov, 12) for cam, _ in frames}) != 1:
            raise BatchError("transforms_json holds one set of intrinsics: every camera needs the same fov")
    out_dir = _prepare_dir(out_dir)
    lock = _lock_folder(out_dir)  # one job per folder: a second one would overwrite this one's files
    try:
        job = _Job(out_dir, outputs, formats, size, shadows, int(accumulate), int(seed), bool(jitter_light),
                   float(depth_png_scale), bool(exr_multichannel), image, int(png_compression))
        header = job.header(frames, {"sha256": scene_digest(scene), **info})  # the scene is hashed once per job
        header["transforms_json"] = bool(transforms_json)
        if {"instance_id", "material_id"} & set(outputs):
            header["ids"] = id_table(scene)
        manifest_path = os.path.join(out_dir, MANIFEST_NAME)
        renderer = None
        if client is None:
            renderer = _renderer_for(size, image)
            header["adapter"] = renderer.adapter_summary
        else:
            header["adapter"] = DASK_ADAPTER
        done: dict[int, dict] = {}
        invalid = 0
        if resume:
            old = _read_manifest(manifest_path)
            if old is not None:
                diffs = _identity_differences(old, header, frames)
                if diffs:
                    raise ResumeError(f"cannot resume: {manifest_path} was written for another job: "
                                      f"{'; '.join(diffs)}. "
                                      "Use another output folder, or leave resume off to start over")
                for k, rec in enumerate(old["frame_records"]):  # same job, so the same frame count
                    if not 0 <= rec["index"] < len(frames):
                        raise ResumeError(f"cannot resume: {manifest_path}: frame_records[{k}] has index "
                                          f"{rec['index']}, outside [0, {len(frames) - 1}]")
                done, invalid = _verified_frames(old, job, frames)
        previous = 0 if resume else _start_over(out_dir, manifest_path, header, frames, bool(overwrite))
        removed = _clean_temporaries(out_dir)

        manifest = _Manifest(manifest_path, header, dict(done))
        manifest.run.update(invalid=invalid, temporaries_removed=removed, previous_job_files_removed=previous)
        manifest.write(complete=len(done) == len(frames))  # the job's identity is on disk before any frame
        todo = [i for i in range(len(frames)) if i not in done]

        bar = None
        if progress and todo:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(frames), initial=len(done), unit="frame", desc="wgpu-csm render")

        def on_done(entry: dict) -> None:
            manifest.add(entry)
            if bar is not None:
                bar.update(1)

        futures: list = []
        try:
            if client is None:
                _render_frames(scene, frames, todo, job, renderer, on_done, writers, stop)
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
                    _stop_requested(stop)
        except KeyboardInterrupt:
            if futures:
                client.cancel(futures)
            if renderer is not None:  # it may have been stopped mid-frame: the next job gets a fresh one
                _WORKER_RENDERERS.pop(_renderer_key(size, image), None)
            _close(bar)
            manifest.try_write()
            raise BatchInterrupted(manifest.on_disk, len(frames), manifest.as_dict(False)) from None
        except BatchWriteError as exc:
            if futures:
                client.cancel(futures)
            _close(bar)
            manifest.try_write()
            raise BatchWriteError(exc.errno, f"{exc}: {manifest.on_disk} of {len(frames)} frames are complete and "
                                             f"listed in {MANIFEST_NAME}; {_remedy(exc)} and resume") from None
        except BaseException:
            if futures:
                client.cancel(futures)
            _close(bar)
            manifest.try_write()
            raise
        _close(bar)
        complete = len(manifest.done) == len(frames)
        try:
            manifest.write(complete=complete)
        except BatchWriteError as exc:
            raise BatchWriteError(exc.errno, f"{exc}: the manifest lists {manifest.on_disk} of {len(frames)} frames; "
                                             f"{_remedy(exc)} and resume") from None
        if transforms_json and complete:
            _write_transforms_json(out_dir, frames, job)
        _warn_depth_outside_png(manifest.done.values(), job)
        return manifest.as_dict(complete)
    finally:
        lock.close()


def _warn_depth_outside_png(records, job: _Job) -> None:
    """Warn when 16-bit depth PNGs hold drawn pixels outside their range: nearer than half a unit (written as 1:
    0 would read as nothing drawn) or beyond 65534 x depth_png_scale metres (written as 65535, which readers of
    depth_unit_scale_factor (transforms.json) take for 65.5 m at the default)."""
    records = list(records)
    near = [r.get("depth_below_png_range", 0) for r in records]
    if any(near):
        unit = 0.5 * job.depth_png_scale
        warnings.warn(f"{sum(near)} drawn pixels of {sum(1 for c in near if c)} frame(s) lie nearer than the "
                      f"{unit:.6g} m a 16-bit depth PNG resolves at depth_png_scale={job.depth_png_scale:g} and were "
                      "written as 1 (0 means nothing drawn; counted per frame in the manifest): lower "
                      "depth_png_scale or write depth as npy or exr", stacklevel=3)
    counts = [r.get("depth_beyond_png_range", 0) for r in records]
    frames = sum(1 for c in counts if c)
    if frames:
        reach = 65534 * job.depth_png_scale
        warnings.warn(f"{sum(counts)} pixels of {frames} frame(s) lie beyond the {reach:.6g} m a 16-bit depth PNG "
                      f"holds at depth_png_scale={job.depth_png_scale:g} and were written as 65535 (beyond range; "
                      "counted per frame in the manifest): raise depth_png_scale or write depth as npy or exr",
                      stacklevel=3)


def _write_transforms_json(out_dir: str, frames, job: _Job) -> None:
    """nerfstudio / instant-ngp's transforms.json beside the frames (depth when written as 16-bit PNG)."""
    depth = job.formats.get("depth") == "png16"
    names = [job.file_names(i, len(lights)) for i, (_, lights) in enumerate(frames)]
    cams = []
    for cam, _ in frames:
        c = cam.copy()
        c.aspect = job.size[0] / job.size[1]
        cams.append(c)
    doc = conventions.transforms_json(cams, *job.size, [n["color"] for n in names],
                                      depth_file_paths=[n["depth"] for n in names] if depth else None,
                                      depth_unit_scale=job.depth_png_scale if depth else None)
    _atomic_write(os.path.join(out_dir, "transforms.json"), json.dumps(doc, indent=1).encode())


def _remedy(exc: OSError) -> str:
    return "free some space" if exc.errno in _DISK_FULL else "fix that"


def _close(bar) -> None:
    if bar is not None:
        bar.close()
