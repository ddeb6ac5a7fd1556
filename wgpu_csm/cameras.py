"""Camera sets and light sweeps for batch renders (pure numpy, no wgpu), and the camera-file schema
(``load_camera_file``, JSON or YAML) that ``python -m wgpu_csm render --cameras`` reads.

Every function returns plain ``Camera`` / ``DirectionalLight`` lists, so they combine freely with
``render_batch`` or a hand-written loop.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ._validate import check_count, real, shown, vector
from .bounds import AABB
from .camera import MAX_COORD, MAX_FOV, MIN_FOV, Camera
from .light import DirectionalLight, sun_direction

__all__ = ["orbit", "turntable", "look_at_path", "random_views", "sun_sweep", "time_of_day", "load_camera_file",
           "CameraFile", "CameraFileError"]


def _target(target) -> np.ndarray:
    """The point a set of cameras looks at, checked by that name (the cameras' positions derive from it)."""
    return vector(target, "target", lo=-MAX_COORD, hi=MAX_COORD, what="numbers (metres)")


def _camera_at(position, target, fov: float, aspect: float, near: float, far: float) -> Camera:
    cam = Camera(position=position, fov=fov, aspect=aspect, near=near, far=far)
    cam.look_at(target)
    return cam


def orbit(target: Sequence[float], radius: float, n: int, *, elevation: float = math.radians(25.0),
          start_azimuth: float = 0.0, sweep: float = 2.0 * math.pi, fov: float = math.radians(50.0),
          aspect: float = 4.0 / 3.0, near: float = 0.1, far: float = 1000.0) -> list[Camera]:
    """``n`` cameras on a circle of ``radius`` around ``target`` at ``elevation`` (radians), looking at it.

    Azimuth 0 puts the camera on the target's +Z side; ``sweep`` (radians) is the arc covered (a full circle
    by default, without repeating the first view)."""
    n = check_count(n)
    radius = real(radius, "radius", 0.0, lo_open=True)
    # At +-90 degrees every camera of the circle is the same one, looking straight down or up.
    elevation = real(elevation, "elevation", -math.pi / 2, math.pi / 2, lo_open=True, hi_open=True, unit="radians")
    target = _target(target)
    step = sweep / n if math.isclose(abs(sweep), 2 * math.pi) else sweep / max(n - 1, 1)
    cams = []
    for i in range(n):
        a = start_azimuth + i * step
        offset = radius * np.array([math.sin(a) * math.cos(elevation), math.sin(elevation),
                                    math.cos(a) * math.cos(elevation)])
        cams.append(_camera_at(target + offset, target, fov, aspect, near, far))
    return cams


def turntable(box: AABB, n: int, *, elevation: float = math.radians(25.0), fov: float = math.radians(50.0),
              aspect: float = 4.0 / 3.0, margin: float = 1.1) -> list[Camera]:
    """An orbit around a box's centre at the distance that keeps the whole box in view."""
    if box.is_empty:
        raise ValueError("box is empty: nothing to frame")
    half = min(fov / 2.0, math.atan(math.tan(fov / 2.0) * aspect))
    radius = max(box.diagonal / 2.0, 1e-3) / math.sin(half) * margin
    far = max(1000.0, radius * 4.0)
    return orbit(box.center, radius, n, elevation=elevation, fov=fov, aspect=aspect, near=radius * 1e-3, far=far)


def _catmull_rom(points: np.ndarray, n: int) -> np.ndarray:
    """n points along a centripetal-free (uniform) Catmull-Rom spline through ``points`` (k, 3)."""
    p = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    segments = len(points) - 1
    out = []
    for t in np.linspace(0.0, segments, n):
        i = min(int(t), segments - 1)
        u = t - i
        p0, p1, p2, p3 = p[i], p[i + 1], p[i + 2], p[i + 3]
        out.append(0.5 * ((2 * p1) + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u * u
                          + (-p0 + 3 * p1 - 3 * p2 + p3) * u ** 3))
    return np.array(out)


def look_at_path(key_points: Sequence[Sequence[float]], n: int, *, target: Sequence[float] | None = None,
                 fov: float = math.radians(50.0), aspect: float = 4.0 / 3.0, near: float = 0.1,
                 far: float = 1000.0) -> list[Camera]:
    """``n`` cameras along a smooth (Catmull-Rom) path through ``key_points``, looking at ``target`` or, without
    one, along the path."""
    n = check_count(n)
    pts = np.asarray(key_points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise ValueError("key_points must be at least 2 finite 3-D points")
    path = _catmull_rom(pts, max(n, 2))[:n] if n > 1 else pts[:1]
    dense = _catmull_rom(pts, max(4 * n, 8))
    cams = []
    for i, p in enumerate(path):
        if target is not None:
            look = _target(target)
        else:  # the direction of travel, from the densely sampled curve
            j = min(int(round(i / max(n - 1, 1) * (len(dense) - 1))), len(dense) - 2)
            look = p + (dense[j + 1] - dense[j])
        try:
            cams.append(_camera_at(p, look, fov, aspect, near, far))
        except ValueError as exc:
            raise ValueError(f"look_at_path, camera {i} of {n} at {[round(float(v), 6) for v in p]}: {exc}") from None
    return cams


def random_views(target: Sequence[float], radius: float, n: int, *, seed: int = 0,
                 min_elevation: float = math.radians(5.0), max_elevation: float = math.radians(80.0),
                 fov: float = math.radians(50.0), aspect: float = 4.0 / 3.0) -> list[Camera]:
    """``n`` cameras at uniformly random directions on the sphere band between the elevations (radians),
    ``radius`` from ``target`` and looking at it; the same ``seed`` gives the same views."""
    n = check_count(n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r:.60}")
    rng = np.random.default_rng(seed)
    target = _target(target)
    lo, hi = math.sin(min_elevation), math.sin(max_elevation)
    cams = []
    for _ in range(n):
        y = rng.uniform(lo, hi)  # uniform in sin(elevation) = uniform over the sphere's area
        a = rng.uniform(0, 2 * math.pi)
        r = math.sqrt(max(1 - y * y, 0.0))
        cams.append(_camera_at(target + radius * np.array([r * math.sin(a), y, r * math.cos(a)]), target, fov,
                               aspect, radius * 1e-3, radius * 100))
    return cams


def sun_sweep(n: int, *, azimuth: tuple[float, float] = (math.radians(90), math.radians(270)),
              elevation: tuple[float, float] = (math.radians(10), math.radians(10)),
              intensity: float = 3.0, color: Sequence[float] = (1.0, 1.0, 1.0)) -> list[DirectionalLight]:
    """``n`` suns moving linearly from (azimuth[0], elevation[0]) to (azimuth[1], elevation[1]) (radians)."""
    n = check_count(n)
    ts = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    return [DirectionalLight(sun_direction(azimuth[0] + t * (azimuth[1] - azimuth[0]),
                                           elevation[0] + t * (elevation[1] - elevation[0])),
                             color=color, intensity=intensity) for t in ts]


def time_of_day(n: int, *, max_elevation: float = math.radians(60.0), sunrise_azimuth: float = math.radians(90),
                intensity: float = 3.0) -> list[DirectionalLight]:
    """``n`` suns from just after sunrise to just before sunset: azimuth turns 180 degrees from
    ``sunrise_azimuth`` while elevation follows max_elevation * sin(pi * t), a simple day arc."""
    n = check_count(n)
    ts = (np.arange(n) + 0.5) / n
    return [DirectionalLight(sun_direction(sunrise_azimuth + math.pi * t, max(max_elevation * math.sin(math.pi * t),
                                                                              math.radians(1.0))),
                             intensity=intensity) for t in ts]


# ---- camera files -------------------------------------------------------------------------------------------

CAMERA_FIELDS = ("position", "look_at", "yaw", "pitch", "fov_deg", "near", "far")
LIGHT_FIELDS = ("direction", "color", "intensity", "cast_shadows")


class CameraFileError(ValueError):
    """A camera file is missing, unreadable or malformed, or holds a bad value. The message names the file and
    the line (for a syntax error) or the field and the frame (for a bad value)."""


class CameraFile(NamedTuple):
    """What a camera file holds: the cameras, and the lights when the file gives them (else None): one list
    for every frame, or one list per frame."""

    cameras: list[Camera]
    lights: list[DirectionalLight] | list[list[DirectionalLight]] | None


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs):
    """A JSON object's dict, refusing a key given twice (json keeps the last in silence: a second "cameras" list
    replaced the first)."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(f"key {key!r} appears twice in one object (a camera file's keys are unique)")
        out[key] = value
    return out


def _unique_keys_yaml_loader(yaml):
    """PyYAML's SafeLoader refusing a mapping key written twice, at the second one's line. Merge keys (``<<: *a``)
    are left to PyYAML (an explicit key may override a merged one), and so are unhashable keys (its own error)."""

    class UniqueKeyLoader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=deep)
                if not isinstance(key, (str, int, float, bool, type(None))):
                    continue
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} appears twice in one mapping (a camera file's keys are unique)",
                        key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep=deep)

    return UniqueKeyLoader


def _parse_text(path: str, data: bytes):
    data = data.removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark (Windows editors write one)
    bad = [data.find(b"\x00")]  # the first NUL byte or invalid UTF-8 sequence
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad.append(exc.start)
    bad = [b for b in bad if b >= 0]
    if bad:
        at = min(bad)
        line = data[:at].count(b"\n") + 1
        raise CameraFileError(f"{path}, line {line}: not a text file (byte 0x{data[at]:02x} at offset {at}); "
                              "camera files are JSON or YAML")
    if path.lower().endswith((".yaml", ".yml")):
        try:
            import yaml
        except ImportError:
            raise CameraFileError(f"{path}: YAML camera files need PyYAML: pip install pyyaml "
                                  "(or use JSON)") from None
        try:
            return yaml.load(text, Loader=_unique_keys_yaml_loader(yaml))  # noqa: S506 - a SafeLoader subclass
        except RecursionError:
            raise CameraFileError(f"{path}: nested too deeply to be a camera file") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f", line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or str(exc)
            raise CameraFileError(f"{path}{where}: not valid YAML ({problem})") from None
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise CameraFileError(f"{path}: {exc}") from None
    except RecursionError:
        raise CameraFileError(f"{path}: nested too deeply to be a camera file") from None
    except json.JSONDecodeError as exc:
        raise CameraFileError(f"{path}, line {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})") from None


def _finite(value) -> bool:
    """A JSON number that is a finite float (an integer past float's range is not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _number(value, where: str, field: str, what: str = "a finite number") -> float:
    if not _finite(value):
        raise CameraFileError(f"{where}: {field} must be {what}, got {shown(value)}")
    return float(value)


def _vec3(value, where: str, field: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3 or not all(_finite(v) for v in value):
        raise CameraFileError(f"{where}: {field} must be 3 finite numbers [x, y, z], got {shown(value)}")
    return [float(v) for v in value]


def _check_fields(entry, where: str, allowed: tuple[str, ...], required: str) -> None:
    if not isinstance(entry, dict):
        raise CameraFileError(f"{where}: expected an object with {', '.join(allowed)}, got {entry!r}")
    unknown = [k for k in entry if k not in allowed]
    if unknown:
        raise CameraFileError(f"{where}: unknown field {unknown[0]!r}; fields are {', '.join(allowed)}")
    if required not in entry:
        raise CameraFileError(f"{where}: needs a {required!r}")


def _camera_from(entry, where: str, aspect: float) -> Camera:
    _check_fields(entry, where, CAMERA_FIELDS, "position")
    position = _vec3(entry["position"], where, "position")
    if "look_at" in entry and ("yaw" in entry or "pitch" in entry):
        raise CameraFileError(f"{where}: give look_at or yaw/pitch, not both")
    yaw = _number(entry.get("yaw", 0.0), where, "yaw", "a finite number of radians")
    pitch = _number(entry.get("pitch", 0.0), where, "pitch", "a finite number of radians")
    lo, hi = math.degrees(MIN_FOV), math.degrees(MAX_FOV)  # the Camera's range, in the file's degrees
    fov_deg = _number(entry.get("fov_deg", 50.0), where, "fov_deg", f"a number of degrees in [{lo:.3g}, {hi:.7g}]")
    if not lo <= fov_deg <= hi:
        raise CameraFileError(f"{where}: fov_deg must be a number of degrees in [{lo:.3g}, {hi:.7g}], got "
                              f"{entry['fov_deg']!r}")
    near = _number(entry.get("near", 0.1), where, "near", "a finite number of metres > 0")
    far = _number(entry.get("far", 1000.0), where, "far", "a finite number of metres > near")
    try:
        cam = Camera(position=position, yaw=yaw, pitch=pitch, fov=math.radians(fov_deg), near=near, far=far,
                     aspect=aspect)
    except ValueError as exc:  # pitch, near or far out of range: the Camera's message names the field
        raise CameraFileError(f"{where}: {exc}") from None
    if "look_at" in entry:
        target = _vec3(entry["look_at"], where, "look_at")
        try:
            cam.look_at(target)
        except ValueError as exc:
            raise CameraFileError(f"{where}: look_at: {exc}") from None
    return cam


def _light_from(entry, where: str) -> DirectionalLight:
    _check_fields(entry, where, LIGHT_FIELDS, "direction")
    direction = _vec3(entry["direction"], where, "direction")
    color = _vec3(entry.get("color", [1.0, 1.0, 1.0]), where, "color")
    intensity = _number(entry.get("intensity", 3.0), where, "intensity", "a finite number >= 0")
    cast = entry.get("cast_shadows", True)
    if not isinstance(cast, bool):
        raise CameraFileError(f"{where}: cast_shadows must be true or false, got {cast!r}")
    try:
        return DirectionalLight(direction=direction, color=color, intensity=intensity, cast_shadows=cast)
    except ValueError as exc:  # zero direction, negative colour or intensity: the message names the field
        raise CameraFileError(f"{where}: {exc}") from None


def load_camera_file(path: str | os.PathLike, aspect: float) -> CameraFile:
    """Cameras (and optionally lights) from a JSON or YAML (``.yaml`` / ``.yml``) file::

        {"cameras": [{"position": [x, y, z], "look_at": [x, y, z]},          # or "yaw": r, "pitch": r (radians)
                     {"position": [...], "yaw": 0.5, "fov_deg": 40, "near": 0.1, "far": 500}],
         "lights": [{"direction": [x, y, z], "color": [r, g, b], "intensity": 3, "cast_shadows": true}]}

    ``lights`` is one list for every frame, or a list of lists, one per frame (a single camera or light set is
    broadcast to the other's length, as in ``render_batch``). Defaults: yaw = pitch = 0, fov_deg 50, near 0.1,
    far 1000; light colour white, intensity 3, casting shadows. Every camera gets ``aspect``.

    Raises ``CameraFileError`` (a ValueError) naming the file and line for a syntax error, or the field and the
    frame for a bad value; unknown fields are errors too (a misspelt ``fov`` is not silently ignored).
    """
    aspect = float(aspect)
    if not (math.isfinite(aspect) and aspect > 0):
        raise ValueError(f"aspect must be a finite number > 0, got {aspect!r}")
    p = os.fspath(path)
    if os.path.isdir(p):
        raise CameraFileError(f"{p} is a folder, not a camera file")
    if not os.path.isfile(p):
        raise CameraFileError(f"camera file not found: {p}")
    try:
        with open(p, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise CameraFileError(f"{p}: cannot read it ({exc.strerror or exc})") from None
    doc = _parse_text(p, data)
    if not isinstance(doc, dict):
        got = "an empty file" if doc is None else f"a {type(doc).__name__}"
        raise CameraFileError(f"{p}: expected an object with a non-empty 'cameras' list, got {got}")
    unknown = [k for k in doc if k not in ("cameras", "lights")]
    if unknown:
        raise CameraFileError(f"{p}: unknown key {unknown[0]!r}; a camera file has 'cameras' and 'lights'")
    raw_cams = doc.get("cameras")
    if not isinstance(raw_cams, list) or not raw_cams:
        raise CameraFileError(f"{p}: 'cameras' must be a non-empty list of cameras, got {raw_cams!r}")
    cams = [_camera_from(c, f"{p}: frame {i} (cameras[{i}])", aspect) for i, c in enumerate(raw_cams)]
    if "lights" not in doc:
        return CameraFile(cams, None)
    raw = doc["lights"]
    shape = "a list of lights (one set for every frame) or a list of lists (one set per frame)"
    if not isinstance(raw, list):
        raise CameraFileError(f"{p}: 'lights' must be {shape}, got {raw!r}")
    if raw and all(isinstance(s, list) for s in raw):
        if len(cams) > 1 and len(raw) > 1 and len(cams) != len(raw):
            raise CameraFileError(f"{p}: {len(cams)} cameras and {len(raw)} per-frame light sets: give equal "
                                  "counts, or one of either")
        sets = [[_light_from(x, f"{p}: frame {k} (lights[{k}][{j}])") for j, x in enumerate(s)]
                for k, s in enumerate(raw)]
        return CameraFile(cams, sets)
    if any(isinstance(s, list) for s in raw):
        raise CameraFileError(f"{p}: 'lights' must be {shape}, not a mix of both")
    return CameraFile(cams, [_light_from(x, f"{p}: lights[{j}]") for j, x in enumerate(raw)])
