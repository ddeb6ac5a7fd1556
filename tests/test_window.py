"""The desktop viewer with its ImGui settings panel opens a real window (on Xvfb): it draws the scene and the
panel, draws nothing while nothing changes, redraws only the panel when the panel is hovered, renders at a lower
resolution during a drag and at full resolution after it, moves the camera for a short key tap, keeps its
panel inside a 720 px window, and shows the shadow statistics table (read back at a modest rate) when its
checkbox is ticked."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
XVFB = shutil.which("Xvfb")

# Run inside the window's own process: synthetic rendercanvas events, the window's counters read back as JSON.
PRELUDE = r"""
import asyncio, json, sys, time
import numpy as np
import wgpu_csm as wc
from rendercanvas.auto import RenderCanvas, loop
from wgpu_csm.viewer import Viewer
from wgpu_csm.window import WindowViewer

W, H = 1280, 720
scene, cam, sun = wc.demo_view(W / H)
viewer = Viewer(scene, camera=cam, lights=[sun], size=(W, H), adaptive=True)
canvas = RenderCanvas(size=(W, H), title="wgpu-csm test", update_mode="ondemand", max_fps=60)
win = WindowViewer(viewer, canvas)
out = {}

def ev(kind, **kw):
    canvas.submit_event({"event_type": kind, "modifiers": (), "time_stamp": time.perf_counter(), **kw})

async def settle(quiet=1.0, limit=30.0):
    t0, last, since = time.perf_counter(), -1, time.perf_counter()
    while time.perf_counter() - t0 < limit:
        await asyncio.sleep(0.05)
        if win.frames != last:
            last, since = win.frames, time.perf_counter()
        elif time.perf_counter() - since > quiet:
            return
"""

SESSION = PRELUDE + r"""
async def session():
    await settle()
    out["panel"] = win.panel_rect
    out["label_width"] = win.label_width
    out["full_size"] = viewer.render_size
    f0 = win.frames
    await asyncio.sleep(1.5)
    out["idle_frames"] = win.frames - f0
    f0, r0 = win.frames, win.scene_renders
    for k in range(5):
        ev("pointer_move", x=60 + 10 * k, y=120, button=0, buttons=())
        await asyncio.sleep(0.05)
    await settle(0.5)
    out["hover_frames"], out["hover_renders"] = win.frames - f0, win.scene_renders - r0
    ev("pointer_move", x=900, y=400, button=0, buttons=())  # off the panel first, as a real mouse goes
    await settle(0.3)
    yaw0, r0, sizes = viewer.camera.yaw, win.scene_renders, []
    ev("pointer_down", x=900, y=400, button=1, buttons=(1,))
    for k in range(1, 21):
        ev("pointer_move", x=900 + 8 * k, y=400, button=0, buttons=(1,))
        await asyncio.sleep(0.05)
        sizes.append(viewer.render_size)
    ev("pointer_up", x=1060, y=400, button=1, buttons=())
    await settle(0.6)
    out["drag_renders"] = win.scene_renders - r0
    out["drag_sizes"], out["settled_size"] = sizes, viewer.render_size
    out["yaw_change"] = viewer.camera.yaw - yaw0
    out["latency_ms"] = [round(1e3 * t, 1) for t in win.latencies]
    p0 = viewer.camera.position
    t = time.perf_counter()
    canvas.submit_event({"event_type": "key_down", "key": "w", "modifiers": (), "time_stamp": t})
    await asyncio.sleep(0.06)
    t2 = time.perf_counter()
    canvas.submit_event({"event_type": "key_up", "key": "w", "modifiers": (), "time_stamp": t2})
    await settle(0.5)
    out["tap_s"], out["tap_m"] = t2 - t, float(np.linalg.norm(viewer.camera.position - p0))
    out["speed"] = viewer.controller.speed
    win.expand_sections = True
    ev("pointer_move", x=5, y=5, button=0, buttons=())
    await settle(0.5)
    out["panel_all_open"] = win.panel_rect
    win.debug_choice = win_views.index("shadow layer")
    ev("pointer_move", x=6, y=6, button=0, buttons=())
    await settle(0.5)
    # The first layer with casters in it (a cascade may hold none: the ground is left out of the maps when nothing
    # lies below it, and casters outside a slice's faces are culled).
    ranges = [win._layer_depth_range(k) for k in range(viewer.renderer.shadow_layers)]
    out["layer_range"] = next((r for r in ranges if r != (0.0, 1.0)), ranges[0])
    print("SESSION " + json.dumps(out), flush=True)
    canvas.close()

from wgpu_csm.window import WINDOW_DEBUG_VIEWS as win_views
loop.add_task(session)
loop.run()
"""


# The statistics checkbox, clicked as a user would: a section header and the checkbox at the places the panel drew
# them; every rendered frame's shadow_stats recorded by a frame listener.
STATS_SESSION = PRELUDE + r"""
from wgpu_csm.controls import cascade_table
from wgpu_csm.window_panel import STATS_LABEL

frames = []  # per scene render: (frame, whether it has shadow statistics)
viewer.add_frame_listener(lambda v: frames.append((v.last_frame, v.last_frame.shadow_stats is not None)))

async def click(label):
    x0, y0, x1, y1 = win.item_rects[label]
    x, y = (x0 + x1) / 2, (y0 + y1) / 2
    ev("pointer_move", x=x, y=y, button=0, buttons=())
    await asyncio.sleep(0.1)
    ev("pointer_down", x=x, y=y, button=1, buttons=(1,))
    await asyncio.sleep(0.1)
    ev("pointer_up", x=x, y=y, button=1, buttons=())
    await settle(0.8)

async def drag(steps):
    ev("pointer_move", x=900, y=400, button=0, buttons=())
    await settle(0.3)
    t0, r0, g0 = time.perf_counter(), win.scene_renders, win.stats.gathered
    ev("pointer_down", x=900, y=400, button=1, buttons=(1,))
    for k in range(1, steps + 1):
        ev("pointer_move", x=900 + 8 * k, y=400, button=0, buttons=(1,))
        await asyncio.sleep(0.05)
    ev("pointer_up", x=900 + 8 * steps, y=400, button=1, buttons=())
    t1 = time.perf_counter()
    await settle(1.0)
    t2 = time.perf_counter()  # the counts below run to here: the renders after the drag read back too
    return {"s": t1 - t0, "window_s": t2 - t0, "renders": win.scene_renders - r0,
            "gathered": win.stats.gathered - g0}

def table(stats):
    return [{k: s[k] for k in ("cascade", "near_m", "far_m", "texels_per_m", "pixel_share", "coverage") if k in s}
            for s in stats]

async def session():
    await settle()
    await click("Cascade statistics")  # opens the section: the table without statistics
    out["off_table"] = win.table_shown
    out["off_drag"] = await drag(10)
    out["off_frames_with_stats"] = sum(has for _, has in frames)
    out["off_gathered"] = win.stats.gathered
    await click(STATS_LABEL)
    out["on"] = viewer.shadow_statistics
    out["on_drag"] = await drag(20)
    f0 = win.frames
    await asyncio.sleep(1.5)
    out["idle_frames"] = win.frames - f0
    last, has = frames[-1]
    out["last_render_gathered"] = has and not win.stats.stale
    out["shown"] = win.table_shown
    out["table"] = table(win.stats.table)
    out["formatted"] = cascade_table(win.stats.table, frustum=True)
    sc = last.cascades[0]
    out["frame"] = {"near": [float(x) for x in sc.near], "splits": [float(x) for x in sc.splits],
                    "stats": [c.as_dict() for c in last.shadow_stats[0]]}
    # The same camera read back once more, outside the window's schedule: what the Jupyter viewer would show.
    viewer.render_frame(win._size(), readback=True, advance=False)
    out["viewer_table"] = table(viewer.cascade_statistics())
    n0 = len(frames)
    await click(STATS_LABEL)  # off again: no more read-backs
    out["off_again"] = not viewer.shadow_statistics
    out["off_again_drag"] = await drag(5)
    out["off_again_with_stats"] = sum(has for _, has in frames[n0:])
    print("SESSION " + json.dumps(out), flush=True)
    canvas.close()

loop.add_task(session)
loop.run()
"""


def run_session(script: str, env: dict) -> dict:
    p = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("SESSION ")]
    assert p.returncode == 0 and lines, p.stderr[-3000:]
    return json.loads(lines[-1][len("SESSION "):])


def read_xwd(path: str) -> np.ndarray:
    """The Xvfb screen (-fbdir) as an (H, W, 3) array: XWD header, colour map, then 32-bit BGRX pixels."""
    data = open(path, "rb").read()
    header_size, _, _, _, width, height = struct.unpack(">6I", data[:24])
    bytes_per_line = struct.unpack(">I", data[48:52])[0]
    ncolors = struct.unpack(">I", data[76:80])[0]
    start = header_size + ncolors * 12
    px = np.frombuffer(data[start : start + bytes_per_line * height], np.uint8).reshape(height, bytes_per_line)
    return px[:, : width * 4].reshape(height, width, 4)[..., [2, 1, 0]]


@pytest.fixture
def xvfb(tmp_path):
    if XVFB is None:
        pytest.skip("Xvfb is not installed (scripts/setup.sh --test installs Debian's)")
    pytest.importorskip("imgui_bundle", reason="imgui-bundle comes with the test extra")
    pytest.importorskip("glfw", reason="glfw comes with the test extra")
    read_fd, write_fd = os.pipe()  # Xvfb picks a free display number and writes it here (-displayfd)
    server = subprocess.Popen([XVFB, "-displayfd", str(write_fd), "-screen", "0", "1280x720x24", "-fbdir",
                               str(tmp_path), "-nolisten", "tcp"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, pass_fds=(write_fd,))
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as fh:
            display = ":" + fh.readline().strip()
        assert display != ":", "Xvfb did not start"
        yield dict(os.environ, DISPLAY=display, PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    finally:
        server.terminate()
        server.wait(10)


def test_view_window_draws_scene_and_panel(xvfb, tmp_path):
    view = subprocess.Popen([sys.executable, "-m", "wgpu_csm", "view", "--size", "640x400", "--frames", "100000"],
                            cwd=ROOT, env=xvfb, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        screen = None
        deadline = time.time() + 90
        while time.time() < deadline and view.poll() is None:
            time.sleep(1.0)
            screen = read_xwd(str(tmp_path / "Xvfb_screen0"))
            if screen[:400, :640].std() > 20:
                break
        assert view.poll() is None, view.stderr.read()
        window = screen[:400, :640].astype(float)
        assert window.std() > 20, "the window shows the scene"
        panel = window[20:380, 12:300]
        assert (panel.mean(axis=-1) < 70).mean() > 0.3, "the dark ImGui panel is drawn over the scene"
        scene = window[:, 450:]
        assert scene.std() > 10, "the scene shows beside the panel"
    finally:
        view.terminate()
        view.wait(20)


def test_window_draws_on_demand_adapts_and_fits_its_panel(xvfb):
    out = run_session(SESSION, xvfb)
    assert out["full_size"] == [1280, 720]
    assert out["idle_frames"] == 0, "nothing changes: nothing is drawn (no 100 % core)"
    assert out["hover_frames"] > 0 and out["hover_renders"] == 0, "hovering the panel redraws only the panel"
    assert out["yaw_change"] == pytest.approx(160 * 0.003), "the left-drag orbited"
    moving = [s for s in out["drag_sizes"] if s is not None]
    assert moving and all(s[0] < 1280 for s in moving[2:]), "lower resolution while the camera moves"
    assert out["settled_size"] == [1280, 720], "full resolution once it is still"
    assert out["tap_m"] == pytest.approx(out["speed"] * out["tap_s"], rel=0.02), "a 60 ms tap moves the camera"
    x, y, w, h = out["panel"]
    assert y + h <= 720 - 8, "the panel's open sections fit in a 720 px window"
    assert w >= out["label_width"] + 150, "labels have their own column"
    _, y2, _, h2 = out["panel_all_open"]
    assert h2 > h and y2 + h2 <= 720, "with every section open it scrolls inside the window"
    lo, hi = out["layer_range"]
    assert 0.0 <= lo < hi <= 1.0 and hi - lo < 0.9, "the shadow-layer view is normalised to the scene's depths"
    print("latencies (ms):", out["latency_ms"], "drag renders:", out["drag_renders"])


def test_window_shadow_statistics_table_reads_back_a_frame_now_and_then(xvfb):
    out = run_session(STATS_SESSION, xvfb)
    # Off (the default): the table has ranges and densities only, and no frame is read back for statistics.
    headers, rows = out["off_table"]
    assert headers == ["#", "range (m)", "texels/m", "px/m"] and len(rows) == 4
    assert out["off_drag"]["renders"] > 2
    assert out["off_frames_with_stats"] == 0 and out["off_gathered"] == 0, "no statistics gathered while off"
    # On: read-back renders at a modest rate while the camera moves, one more once it is still, none while idle.
    assert out["on"] is True
    drag = out["on_drag"]
    # The sampler's rate (window_stats.STATS_INTERVAL_S = 0.5 s): a read-back render ends at least 0.5 s after the
    # previous one ended, so the window counted (the drag and the settling after it, where the still view renders
    # and the table is refreshed) holds at most window_s / 0.5 + 1 of them; at least one. Fails if every frame were
    # read back (the drag renders far more often) or none. (The bound used the drag's time alone before, and a run
    # whose settling read back twice failed it: 5 read-backs against 1.47 s / 0.5 + 2.)
    assert 1 <= drag["gathered"] <= drag["window_s"] / 0.5 + 1, drag
    assert drag["gathered"] < drag["renders"], "not every frame is read back"
    assert out["idle_frames"] == 0, "statistics on, nothing changing: nothing is drawn"
    assert out["last_render_gathered"], "the table ends on the view shown"
    # The table shows the last read-back frame's statistics, as Viewer.cascade_statistics gives them.
    headers, rows = out["shown"]
    assert headers == ["#", "range (m)", "texels/m", "px/m", "pixels", "map used"]
    assert [headers, rows] == out["formatted"]
    table, frame = out["table"], out["frame"]
    assert len(table) == len(frame["stats"]) == 4
    assert sum(s["pixel_share"] for s in table) == pytest.approx(1.0)
    assert sum(float(r[4].rstrip(" %")) for r in rows) == pytest.approx(100, abs=2.0), "pixel shares sum to 100 %"
    total = sum(c["pixels"] for c in frame["stats"])
    assert total > 0
    for s, c, near, far in zip(table, frame["stats"], frame["near"], frame["splits"], strict=True):
        assert (s["near_m"], s["far_m"]) == (near, far), "depth ranges are the frame's cascades"
        assert s["pixel_share"] == pytest.approx(c["pixels"] / total)
        assert s["coverage"] == c["coverage"] and 0.0 <= s["coverage"] <= 1.0
        assert s["texels_per_m"] == pytest.approx(1.0 / c["texel_world_size"])
    # The same camera read back once more gives the same table: what is shown is the current view's.
    for s, t in zip(table, out["viewer_table"], strict=True):
        assert s["cascade"] == t["cascade"]
        for key in ("near_m", "far_m", "texels_per_m", "pixel_share", "coverage"):
            assert s[key] == pytest.approx(t[key], rel=1e-6, abs=1e-9), key
    # Off again: no more statistics.
    assert out["off_again"] and out["off_again_drag"]["gathered"] == 0 and out["off_again_with_stats"] == 0
