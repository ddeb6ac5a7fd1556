"""Viewer: the renderer on a rendercanvas canvas (a desktop window, a Jupyter widget, or offscreen), driven by
the CameraController. Each draw renders offscreen and presents the image through the canvas's bitmap context,
so it works wherever rendercanvas does, lavapipe included.

    Viewer(scene).show()   # in Jupyter: a live widget (needs jupyter_rfb) with settings beside it (ipywidgets)
    Viewer(scene).run()    # a desktop window (rendercanvas.auto, e.g. glfw)
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from .camera import Camera
from .controller import CameraController
from .light import DirectionalLight, sun_direction
from .scene import Scene
from .shadow import ShadowCascades, ShadowConfig, compute_shadow_cascades

__all__ = ["Viewer", "cascade_statistics"]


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


class Viewer:
    """An interactive view of a scene.

    Args:
        scene: what to show.
        camera: the starting view (default: framing the scene from 25 degrees above).
        lights: the lights (default: one sun).
        shadows: a ShadowConfig (default ``ShadowConfig()``).
        size: initial canvas size in pixels.
    """

    def __init__(self, scene: Scene, camera: Camera | None = None, lights: Sequence[DirectionalLight] | None = None,
                 shadows: ShadowConfig | None = None, size: tuple[int, int] = (960, 540)) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a wgpu_csm.Scene, got {type(scene).__name__}")
        self.scene = scene
        if camera is None:
            camera = Camera(yaw=math.radians(-30.0), pitch=math.radians(-25.0), aspect=size[0] / size[1])
            if not scene.aabb.is_empty:
                camera.focus_on(scene.aabb)
        self.camera = camera
        self.lights = list(lights) if lights is not None else [
            DirectionalLight(direction=sun_direction(math.radians(215.0), math.radians(40.0)))]
        self.shadows = shadows if shadows is not None else ShadowConfig()
        self.size = size
        self.debug_view: str | None = None
        self.controller = CameraController(camera)
        self.controller.focus_target = scene.aabb
        self.renderer = None
        self.canvas = None
        self._context = None
        self._last_time: float | None = None
        self.last_frame = None

    # -- canvas plumbing
    def attach(self, canvas) -> None:
        """Draw into ``canvas`` (any rendercanvas canvas) and take its input events."""
        self.canvas = canvas
        self._context = canvas.get_context("bitmap")
        self.controller.capture_cursor = _cursor_capture(canvas)
        canvas.add_event_handler(self._on_event, "*")
        canvas.request_draw(self._draw)

    def _on_event(self, event: dict) -> None:
        kind = event.get("event_type")
        if kind == "close":
            self.close()
            return
        if self.controller.handle_event(event) or kind == "resize":
            self._request()

    def _request(self) -> None:
        if self.canvas is not None:
            self.canvas.request_draw(self._draw)

    def _draw(self) -> None:
        from .renderer import Renderer

        now = time.perf_counter()
        dt = 0.0 if self._last_time is None else min(now - self._last_time, 0.1)
        self._last_time = now
        moved = self.controller.update(dt)
        w, h = (max(1, int(v)) for v in self.canvas.get_physical_size())
        if self.renderer is None:
            self.renderer = Renderer(w, h)
        else:
            self.renderer.resize(w, h)
        self.last_frame = self.renderer.render(self.scene, self.camera, self.lights, shadows=self.shadows,
                                               debug_view=self.debug_view)
        self._context.set_bitmap(self.last_frame.color)
        if moved or self.controller._held:
            self._request()  # keep animating while keys are held
        else:
            self._last_time = None

    def close(self) -> None:
        """Release the renderer's GPU resources (the canvas closing does this too)."""
        if self.renderer is not None:
            self.renderer.release()
            self.renderer = None

    # -- information
    def cascade_statistics(self) -> list[dict]:
        """Cascade ranges and densities for the primary shadow-casting light (see ``cascade_statistics``)."""
        casters = [lt for lt in self.lights if lt.cast_shadows]
        if not casters or self.shadows is None:
            return []
        cam = self.camera
        sc = compute_shadow_cascades(cam, casters[0].direction, self.shadows, self.scene.aabb)
        return cascade_statistics(sc, cam, self.shadows.resolution)

    # -- front ends
    def show(self):
        """A live Jupyter widget (rendercanvas + jupyter_rfb) with ipywidgets settings beside it."""
        try:
            from rendercanvas.jupyter import RenderCanvas
        except ImportError as exc:
            raise ImportError("Viewer.show() needs jupyter_rfb: pip install 'wgpu-csm[jupyter]'") from exc
        canvas = RenderCanvas(size=self.size)
        self.attach(canvas)
        try:
            import ipywidgets  # noqa: F401
        except ImportError:
            return canvas
        from .viewer_panel import settings_panel

        return settings_panel(self, canvas)

    def run(self) -> None:
        """Open a desktop window (rendercanvas.auto: glfw, Qt, ...) and run its event loop."""
        from rendercanvas.auto import RenderCanvas, loop

        canvas = RenderCanvas(size=self.size, title="wgpu-csm")
        self.attach(canvas)
        loop.run()


def _cursor_capture(canvas):
    """Hide the cursor while a drag rotates the camera, where the backend supports cursors."""

    def capture(on: bool) -> None:
        try:
            canvas.set_cursor("none" if on else "default")
        except Exception:  # noqa: BLE001 - a backend without cursor shapes simply keeps its cursor
            pass

    return capture
