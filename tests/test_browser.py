"""End to end: JupyterLab on loopback, a notebook with the live viewer run in headless Chromium.

The viewer shows a placeholder, then rendered frames; its settings panel stays fully visible at 1600 px (the
file browser open), 1100 px and 800 px browser widths (beside the view, or below it when narrow), with the view
shrinking to fit; a left-drag orbits and a tap of W (after a click on the view) moves the camera."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

NOTEBOOK = {
    "cells": [{"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [], "source": [
        "import wgpu_csm as wc\n",
        "from wgpu_csm.viewer import Viewer\n",
        "viewer = Viewer(wc.demo_scene())  # the default size for this adapter\n",
        "viewer.show()",
    ]}],
    "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"}},
    "nbformat": 4, "nbformat_minor": 5,
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def jupyterlab(tmp_path):
    pytest.importorskip("jupyterlab", reason="JupyterLab comes with the test extra")
    (tmp_path / "viewer.ipynb").write_text(json.dumps(NOTEBOOK))
    port = _free_port()
    env = dict(os.environ, JUPYTER_CONFIG_DIR=str(tmp_path / ".jupyter"), JUPYTER_RUNTIME_DIR=str(tmp_path / ".rt"),
               JUPYTER_DATA_DIR=str(tmp_path / ".data"),
               PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    log = open(tmp_path / "lab.log", "w")
    server = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}", "--allow-root",
         "--ServerApp.token=wgpu-csm-test", f"--ServerApp.root_dir={tmp_path}", "--LabApp.news_url=",
         "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"],
        env=env, stdout=log, stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.3)
        else:
            pytest.fail("JupyterLab did not start: " + (tmp_path / "lab.log").read_text()[-2000:])
        yield f"http://127.0.0.1:{port}/lab/tree/viewer.ipynb?token=wgpu-csm-test"
    finally:
        server.terminate()
        try:
            server.wait(15)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()


def _box(el):
    b = el.bounding_box()
    return b["x"], b["y"], b["x"] + b["width"], b["y"] + b["height"]


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (scripts/setup.sh --test installs Debian's)")
def test_viewer_in_jupyterlab_fits_any_width_and_responds(jupyterlab, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright comes with the test extra")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"],
        )
        try:
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(jupyterlab, timeout=90_000)
            page.wait_for_selector(".jp-Notebook", timeout=90_000)
            if not page.is_visible(".jp-DirListing"):  # the file browser open, as in the report
                page.keyboard.press("Control+Shift+F")
            time.sleep(1.5)  # let the kernel connect
            if page.is_visible("text=Would you like to get notified"):  # JupyterLab's news question
                page.get_by_role("button", name="No", exact=True).click()
            page.click("text=Run", timeout=20_000)
            page.click("text=Run All Cells", timeout=20_000)
            view = page.wait_for_selector("img.renderview-view", timeout=120_000)
            panel = page.wait_for_selector(".wgpu-csm-panel", timeout=60_000)
            status = panel.query_selector(".widget-html")

            def shot(name):
                path = tmp_path / f"{name}.png"
                view.screenshot(path=str(path))
                return np.asarray(Image.open(path).convert("RGB"), float)

            # The first image: the placeholder or a frame, never an empty grey box.
            deadline = time.time() + 120
            first = shot("first")
            while first.std() < 1 and time.time() < deadline:
                time.sleep(0.2)
                first = shot("first")
            assert first.std() >= 1, "something shows while the first frame renders"
            while " ms" not in status.inner_text() and time.time() < deadline:
                time.sleep(0.5)
            assert re.search(r"\d+ ms", status.inner_text()), "the frame-time readout"

            for width in (1600, 1100, 800):
                page.set_viewport_size({"width": width, "height": 1000})
                time.sleep(1.5)  # reflow, the widget's resize event and a new frame
                view.scroll_into_view_if_needed()
                page_path = tmp_path / f"page_{width}.png"
                page.screenshot(path=str(page_path))
                screen = np.asarray(Image.open(page_path).convert("RGB"), float)
                vx0, vy0, vx1, vy1 = _box(view)
                px0, py0, px1, py1 = _box(panel)
                assert vx0 >= 0 and vx1 <= width + 0.5, f"{width} px: the view is not cut"
                assert px0 >= 0 and px1 <= width + 0.5, f"{width} px: the panel is not cut"
                assert px0 >= vx1 - 1 or py0 >= vy1 - 1, f"{width} px: the panel is beside or below the view"
                for selector in (".widget-dropdown select", ".widget-slider", ".widget-checkbox"):
                    control = panel.query_selector(selector)
                    control.scroll_into_view_if_needed()
                    page.screenshot(path=str(page_path))
                    screen = np.asarray(Image.open(page_path).convert("RGB"), float)
                    x0, y0, x1, y1 = (int(round(v)) for v in _box(control))
                    assert 0 <= x0 and x1 <= width, f"{width} px: {selector} is inside the window"
                    crop = screen[max(y0, 0):y1, x0:x1]
                    assert crop.size and crop.std() > 10, f"{width} px: {selector} is drawn (not clipped away)"
                if width == 800:
                    assert py0 >= vy1 - 1, "at 800 px the panel wraps below the view"
                    assert vx1 - vx0 < 760, "and the view shrank to the notebook's width"

            # A left-drag orbits; a click and a 60 ms tap of W moves the camera.
            view.scroll_into_view_if_needed()
            time.sleep(0.5)
            before = shot("before")
            x0, y0, x1, y1 = _box(view)
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            page.mouse.move(cx, cy)
            page.mouse.down(button="left")
            for k in range(1, 9):
                page.mouse.move(cx + 12 * k, cy + 2 * k)
                time.sleep(0.04)
            page.mouse.up(button="left")
            deadline = time.time() + 30
            after = shot("after_orbit")
            while np.abs(after - before).mean() < 1 and time.time() < deadline:
                time.sleep(0.3)
                after = shot("after_orbit")
            assert np.abs(after - before).mean() > 1, "a left-drag orbits and the widget redraws"
            time.sleep(1.0)  # the full-resolution frame after the drag
            before = shot("before_key")
            page.mouse.click(cx, cy)
            page.keyboard.down("w")
            time.sleep(0.06)
            page.keyboard.up("w")
            after = shot("after_key")
            while np.abs(after - before).mean() < 1 and time.time() < deadline:
                time.sleep(0.3)
                after = shot("after_key")
            assert np.abs(after - before).mean() > 1, "a short tap of W still moves the camera"
        finally:
            browser.close()
