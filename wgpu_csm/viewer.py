"""Viewer: the renderer on a rendercanvas canvas (a desktop window, a Jupyter widget, or offscreen), driven by
the CameraController. Each draw renders offscreen and presents the image through the canvas's bitmap context,
so it works wherever rendercanvas does, lavapipe included.

    Viewer(scene).show()   # in Jupyter: a live widget (needs jupyter_rfb) with its settings panel (ipywidgets)
    Viewer(scene).run()    # a desktop window (rendercanvas.auto, e.g. glfw)

A model without a ground gets one (``ground=False`` leaves the scene untouched); the camera starts with a
three-quarter front view of the model, and F frames the model, never the ground. Draws happen only when
something changed. On a CPU adapter (lavapipe) the widget defaults to 640x360 and renders at a lower resolution
while the camera moves (``adaptive``), at full resolution once it is still.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections.abc import Callable, Sequence

import numpy as np

from ._validate import check_size
from .adaptive import AdaptiveDrawing
from .camera import Camera
from .controller import CameraController
from .framing import model_view, sun_for
from .ground import add_ground, find_ground, model_bounds
from .light import DirectionalLight
from .scene import Scene
from .shadow import ShadowCascades, ShadowConfig, compute_shadow_cascades

__all__ = ["Viewer", "cascade_statistics", "default_size"]

GPU_SIZE, CPU_SIZE = (960, 540), (640, 360)
INTERACTION_SHADOW_RESOLUTION = 1024  # the shadow maps' cap while the camera moves (adaptive)


def cascade_statistics(cascades: ShadowCascades, camera: Camera, resolution: int) -> list[dict]:
    """Per cascade: its view-depth range in metres and its shadow-map density in texels per metre, both as
    the light sees it (1 / texel world size) and as the reference's UI reports it (resolution over the frustum
    diagonal at the far split)."""
    tan_half = math.tan(camera.fov / 2.0)
    stats = []
    for c in range(cascades.count):
        far = float(cascades.splits[c])
        stats.append({
            "cascade": c,
            "near_m": float(cascades.near[c]),
            "far_m": far,
            "texels_per_m": 1.0 / float(cascades.texel_world_size[c]),
            "frustum_px_per_m": resolution / (far * 2.0 * tan_half * math.sqrt(camera.aspect ** 2 + 1.0)),
        })
    return stats


def _is_cpu_adapter() -> bool:
    try:
        from .gpu.device import get_context

        return bool(get_context().is_cpu)
    except Exception:  # noqa: BLE001 - no adapter at all: the renderer will say so when it is created
        return True


def default_size() -> tuple[int, int]:
    """The viewer's default size for this machine's adapter: 960x540 on a GPU, 640x360 on a CPU (lavapipe)."""
    return CPU_SIZE if _is_cpu_adapter() else GPU_SIZE


class Viewer(AdaptiveDrawing):
    """An interactive view of a scene.

    Args:
        scene: what to show.
        camera: the starting view (default: a three-quarter front view framing the model).
        lights: the lights (default: one sun behind the camera's right shoulder, see ``framing.sun_for``).
        shadows: a ShadowConfig (default ``ShadowConfig()``).
        size: canvas size in logical pixels (default ``default_size()``: 640x360 on a CPU adapter).
        ground: True adds a ground under the model, False never does, "auto" (default) adds one when the scene
            has none (``ground.find_ground``). ``ground_instance`` is its index (or the existing ground's).
        exposure: the renderer's exposure (> 0).
        adaptive: render at a lower resolution (and shadow maps of at most 1024 texels) while the camera moves,
            then once more at full quality; default on for CPU adapters.

    Attributes: ``model_box`` (the scene's box without the ground: what F frames), ``controller``,
    ``debug_view``, ``target_fps`` (of the adaptive resolution, 20), ``last_frame``, ``frame_time_s`` (the last
    render's wall time), ``render_size``.
    """

    def __init__(self, scene: Scene, camera: Camera | None = None, lights: Sequence[DirectionalLight] | None = None,
                 shadows: ShadowConfig | None = None, size: tuple[int, int] | None = None, *,
                 ground: bool | str = "auto", exposure: float = 1.0, adaptive: bool | None = None) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a wgpu_csm.Scene, got {type(scene).__name__}")
        if ground not in (True, False, "auto"):
            raise ValueError(f"ground must be True, False or 'auto', got {ground!r}")
        # Every argument is checked before the scene gains a ground (a bad size left it with one).
        if size is not None:
            if isinstance(size, (str, bytes)) or not hasattr(size, "__len__") or len(size) != 2:
                raise ValueError(f"size must be (width, height), got {size!r:.60}")
            try:
                size = check_size(*size)
            except ValueError as exc:
                raise ValueError(f"size: {exc}") from None
        if camera is not None and not isinstance(camera, Camera):
            raise TypeError(f"camera must be a wgpu_csm.Camera or None, got {type(camera).__name__}")
        if lights is not None:
            if isinstance(lights, (str, bytes)) or not hasattr(lights, "__iter__"):
                raise TypeError(f"lights must be a list of wgpu_csm.DirectionalLight or None, got "
                                f"{type(lights).__name__}")
            lights = list(lights)
            for i, light in enumerate(lights):
                if not isinstance(light, DirectionalLight):
                    raise TypeError(f"lights[{i}] must be a wgpu_csm.DirectionalLight, got {type(light).__name__}")
        if shadows is not None and not isinstance(shadows, ShadowConfig):
            raise TypeError(f"shadows must be a wgpu_csm.ShadowConfig or None, got {type(shadows).__name__}")
        self.scene = scene
        found = find_ground(scene)
        if found is None and scene.instance_count and (ground is True or ground == "auto"):
            found = add_ground(scene)
        self.ground_instance = found
        self.model_box = model_bounds(scene, exclude=found)
        cpu = _is_cpu_adapter()
        self.size = tuple(int(v) for v in (size if size is not None else (CPU_SIZE if cpu else GPU_SIZE)))
        aspect = self.size[0] / self.size[1]
        if camera is None:
            camera = model_view(self.model_box, aspect) if not self.model_box.is_empty else Camera(aspect=aspect)
        self.camera = camera
        self.lights = list(lights) if lights is not None else [sun_for(camera)]
        self.shadows = shadows if shadows is not None else ShadowConfig()
        self.exposure = exposure
        self.adaptive = cpu if adaptive is None else bool(adaptive)
        self.target_fps = 20.0  # what the adaptive resolution aims at while the camera moves
        self.debug_view: str | None = None
        self.controller = CameraController(camera)
        self.controller.focus_target = self.model_box
        if not self.model_box.is_empty:
            d = self.model_box.diagonal
            self.controller.speed = min(max(d, 1.0), 50.0)  # crosses the model in about a second
            try:
                self.controller.set_pivot(self.model_box.center)
            except ValueError:  # the model is behind the camera: orbit round a point in front
                pass
        self.renderer = None
        self.canvas = None
        self._draw_function = None
        self._context = None
        self.last_frame = None
        # Gather frame.shadow_stats (pixels each cascade serves, share of its map in use) for the statistics
        # table; costs a pass over the image (~15 ms at 720p on lavapipe), so off unless asked for.
        self.shadow_statistics = False
        self.frame_time_s: float | None = None
        self.render_size: tuple[int, int] | None = None
        self.frames = 0
        self._scale_index: int | None = None
        self._full_time: float | None = None
        self._reduced = False
        self._last_input = -math.inf
        self._settle_pending = False
        self._placeholder = False
        self._placeholder_shown = False
        self.upscale = True  # bring a reduced frame to the canvas size (a browser scales it by itself)
        self._frame_listeners: list[Callable] = []
        self.on_error: Callable[[BaseException], None] | None = None

    @property
    def exposure(self) -> float:
        return self._exposure

    @exposure.setter
    def exposure(self, value: float) -> None:
        v = float(value)
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"exposure must be a finite number > 0, got {value!r}")
        self._exposure = v

    # -- canvas plumbing
    def attach(self, canvas, placeholder: bool = False) -> None:
        """Draw into ``canvas`` (any rendercanvas canvas) and take its input events. ``placeholder`` shows a
        "rendering first frame..." image while the first frame (shader compilation) is being made."""
        self.canvas = canvas
        self._context = canvas.get_context("bitmap")
        self._placeholder = placeholder
        self.controller.capture_cursor = _cursor_capture(canvas)
        try:
            self.controller.viewport = tuple(float(v) for v in canvas.get_logical_size())
        except Exception:  # noqa: BLE001 - a canvas that does not know its size yet sends a resize event
            pass
        canvas.add_event_handler(self._on_event, "*")
        canvas.request_draw(self._draw)

    def _on_event(self, event: dict) -> None:
        try:
            kind = event.get("event_type")
            if kind == "close":
                self.close()
                return
            used = self.controller.handle_event(event)
            if used:
                self._last_input = time.perf_counter()
            if used or kind == "resize":
                self.request_draw()
        except Exception as exc:  # noqa: BLE001 - shown where the user looks (the cell, stderr), not lost
            self.report(exc)

    def request_draw(self) -> None:
        """Ask the canvas for a new frame (settings changed); draws happen only when asked or while moving."""
        if self.canvas is not None:
            self.canvas.request_draw(self._draw_function or self._draw)

    def use_canvas(self, canvas, draw_function) -> None:
        """Draw on ``canvas`` with the caller's ``draw_function`` (a window presenting the frames itself, which
        calls ``render_frame`` and ``after_draw``); ``request_draw`` then asks for that."""
        self.canvas = canvas
        self._draw_function = draw_function

    def add_frame_listener(self, callback: Callable) -> None:
        """Call ``callback(viewer)`` after each rendered frame (the panel's readouts use it)."""
        self._frame_listeners.append(callback)

    def report(self, exc: BaseException) -> None:
        """Show an exception from a callback: through ``on_error`` (the Jupyter panel prints it in the cell), else
        on stderr. The viewer keeps running."""
        if self.on_error is not None:
            try:
                self.on_error(exc)
                return
            except Exception:  # noqa: BLE001 - fall back to stderr
                pass
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)

    def render_frame(self, size: tuple[int, int], readback: bool = True, *, advance: bool = True):
        """One frame for a canvas of ``size`` pixels: move the camera for the time since the last frame (unless
        ``advance`` is False: the caller did), create or resize the renderer (at the adaptive scale while the
        camera moves) and render. Returns the Frame (``readback=False`` leaves the image in
        ``renderer.color_view`` for a window to present)."""
        from .renderer import Renderer

        t0 = time.perf_counter()
        if advance:
            self.controller.update()
        w, h = max(1, int(size[0])), max(1, int(size[1]))
        reduced = self.adaptive and self._interacting()
        scale = self._adapt_scale() if reduced else 1.0
        rw, rh = max(1, round(w * scale)), max(1, round(h * scale))
        if self.renderer is None:
            self.renderer = Renderer(rw, rh)
        else:
            self.renderer.resize(rw, rh)
        if not math.isclose(self.camera.aspect, w / h, rel_tol=1e-9):
            self.camera.aspect = w / h
        self.renderer.exposure = self._exposure
        shadows = self.shadows
        if reduced and shadows is not None and shadows.resolution > INTERACTION_SHADOW_RESOLUTION:
            shadows = shadows.replace(resolution=INTERACTION_SHADOW_RESOLUTION)
        frame = self.renderer.render(self.scene, self.camera, self.lights, shadows=shadows,
                                     debug_view=self.debug_view, readback=readback,
                                     shadow_stats=bool(self.shadow_statistics and readback and shadows is not None))
        self.render_size = (rw, rh)
        self._reduced = reduced and (scale < 1.0 or shadows is not self.shadows)
        self.last_frame = frame
        self.frames += 1
        self.record_frame_time(time.perf_counter() - t0)
        for callback in list(self._frame_listeners):
            try:
                callback(self)
            except Exception as exc:  # noqa: BLE001
                self.report(exc)
        return frame

    def _draw(self) -> None:
        try:
            if self._placeholder:
                self._placeholder = False
                self._placeholder_shown = True
                self._context.set_bitmap(_placeholder_image(self.canvas.get_physical_size()))
                self.request_draw()
                return
            size = self._draw_size()
            frame = self.render_frame(size)
            image = frame.color
            if self.upscale and image.shape[:2] != (size[1], size[0]):
                image = _upscale(image, size)
            self._context.set_bitmap(image)
            self.after_draw()
            if self._placeholder_shown and self.frames == 1:
                self.request_draw()  # a second frame, so the readout shows a frame time, not shader compilation
        except Exception as exc:  # noqa: BLE001 - shown in the cell or on stderr; the next event draws again
            self.report(exc)

    def _draw_size(self) -> tuple[int, int]:
        """The render size for the canvas: its physical size, or its logical size on a CPU adapter (a HiDPI
        screen's extra pixels cost lavapipe four times the time for a sharper picture)."""
        size = self.canvas.get_physical_size()
        if self.adaptive:
            lw, lh = self.canvas.get_logical_size()
            if lw * lh < size[0] * size[1]:
                size = (lw, lh)
        return max(1, int(size[0])), max(1, int(size[1]))

    def close(self) -> None:
        """Release the renderer's GPU resources (the canvas closing does this too)."""
        if self.renderer is not None:
            self.renderer.release()
            self.renderer = None

    # -- information
    def cascade_statistics(self) -> list[dict]:
        """Cascade ranges and densities for the primary shadow-casting light (see ``cascade_statistics``): the
        cascades the last frame used (as the GPU fitted them with ``fit="depth"``), else computed for the
        camera. With ``shadow_statistics`` on, each also has ``pixel_share`` (of the visible pixels this cascade
        serves) and ``coverage`` (share of its map under visible receivers)."""
        casters = [i for i, lt in enumerate(self.lights) if lt.cast_shadows]
        if not casters or self.shadows is None:
            return []
        cam, frame, light = self.camera, self.last_frame, casters[0]
        used = getattr(frame, "cascades", None) or []
        sc = used[light] if light < len(used) and used[light] is not None else None
        if sc is None:
            sc = compute_shadow_cascades(cam, self.lights[light].direction, self.shadows, self.scene.aabb)
        stats = cascade_statistics(sc, cam, self.shadows.resolution)
        per_light = getattr(frame, "shadow_stats", None)
        served = per_light[light] if per_light and light < len(per_light) and per_light[light] else None
        if served:
            total = max(1, sum(c.pixels for c in served))
            for s, c in zip(stats, served, strict=False):
                s["pixel_share"], s["coverage"] = c.pixels / total, c.coverage
        return stats

    def status(self) -> str:
        """A one-line readout: render size, frame time and adapter."""
        if self.frame_time_s is None or self.render_size is None:
            return "rendering first frame..."
        ms = self.frame_time_s * 1e3
        if self.frames == 1:
            return f"{self.render_size[0]}x{self.render_size[1]} · first frame {ms:.0f} ms (compiling shaders)"
        quality = " (moving: reduced)" if self._reduced else ""
        return f"{self.render_size[0]}x{self.render_size[1]}{quality} · {ms:.0f} ms/frame ({1e3 / ms:.0f} fps)"

    # -- front ends
    def show(self):
        """A live Jupyter widget (rendercanvas + jupyter_rfb) with its settings panel (ipywidgets): beside the view
        when there is room, below it when not; the view shrinks to fit the notebook's width."""
        try:
            from rendercanvas.jupyter import RenderCanvas
        except ImportError as exc:
            raise ImportError("Viewer.show() needs jupyter_rfb: pip install 'wgpu-csm[jupyter]'") from exc
        canvas = RenderCanvas(size=self.size)
        self.upscale = False  # the browser scales a reduced frame to the widget (smoothly, and less to send)
        self.attach(canvas, placeholder=True)
        try:
            import ipywidgets  # noqa: F401
        except ImportError:
            return canvas
        from .viewer_panel import settings_panel

        return settings_panel(self, canvas)

    def run(self) -> None:
        """Open a desktop window (rendercanvas.auto: glfw, Qt, ...) and run its event loop."""
        from rendercanvas.auto import loop

        canvas = open_canvas(self.size)
        self.attach(canvas)
        loop.run()


class WindowError(RuntimeError):
    """No desktop window could be opened (a display that cannot be reached, no GUI backend)."""


def open_canvas(size, **options):
    """A rendercanvas.auto window of ``size``, or WindowError saying why not: with a DISPLAY set but unreachable
    (a dead ssh X forward) the backend failed deep inside rendercanvas (a ZeroDivisionError from its size code)."""
    import os
    import warnings

    with warnings.catch_warnings(record=True) as said:  # GLFW's complaints: its reason goes into the error
        warnings.simplefilter("always")
        try:
            from rendercanvas.auto import RenderCanvas

            canvas = RenderCanvas(size=size, title="wgpu-csm", **options)
            failure = None
        except Exception as exc:  # noqa: BLE001 - backends fail in many ways; all mean no window
            failure = exc
    if failure is None:
        for w in said:  # a window opened: what the backend said is shown as it would have been
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return canvas
    where = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY") or "this system's display"
    why = _glfw_error() or f"{type(failure).__name__}: {failure}"
    # rendercanvas terminates GLFW when its canvas group is collected, which GLFW, never started, warns about.
    warnings.filterwarnings("ignore", message=r".*The GLFW library is not initialized")
    raise WindowError(f"could not open a window on {where} ({why}); use the Jupyter "
                      "viewer (wgpu_csm.viewer.Viewer(scene).show()) or render offscreen (demo, render)") from None


def _glfw_error() -> str | None:
    """GLFW's own account of why it could not start ('X11: Failed to open display :99'), which rendercanvas
    turns into a ZeroDivisionError from its size code; None where GLFW is absent or starts."""
    import warnings

    try:
        import glfw
    except Exception:  # noqa: BLE001 - no GLFW: another backend failed
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (glfw warns the same text)
        if glfw.init():
            return None
        code, text = glfw.get_error()
    return f"GLFW: {text.decode(errors='replace')}" if code and text else None


def _upscale(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of an (h, w, c) image to ``size`` (width, height)."""
    h, w = image.shape[:2]
    rows = (np.arange(size[1]) * h // size[1]).clip(0, h - 1)
    cols = (np.arange(size[0]) * w // size[0]).clip(0, w - 1)
    return image[rows[:, None], cols[None, :]]


def _placeholder_image(size) -> np.ndarray:
    """A dark image saying the first frame is on its way."""
    from PIL import Image, ImageDraw, ImageFont

    w, h = max(1, int(size[0])), max(1, int(size[1]))
    img = Image.new("RGBA", (w, h), (38, 44, 52, 255))
    draw = ImageDraw.Draw(img)
    text = "rendering first frame..."
    try:
        font = ImageFont.load_default(size=max(10, min(w // 24, h // 12)))
    except TypeError:  # Pillow < 10.1: one size
        font = ImageFont.load_default()
    box = draw.textbbox((0, 0), text, font=font)
    draw.text(((w - box[2]) / 2, (h - box[3]) / 2), text, fill=(220, 224, 230, 255), font=font)
    return np.asarray(img)


def _cursor_capture(canvas):
    """Hide the cursor while a drag rotates the camera, where the backend supports cursors."""

    def capture(on: bool) -> None:
        try:
            canvas.set_cursor("none" if on else "default")
        except Exception:  # noqa: BLE001 - a backend without cursor shapes simply keeps its cursor
            pass

    return capture
