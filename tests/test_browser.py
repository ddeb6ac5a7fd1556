"""End to end: JupyterLab on loopback, quickstart.ipynb run in headless Chromium, the live viewer widget shows a
rendered frame and a right-drag turns the view."""

from __future__ import annotations

import os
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def jupyterlab(tmp_path):
    pytest.importorskip("jupyterlab", reason="JupyterLab comes with the test extra")
    shutil.copy(os.path.join(ROOT, "notebooks", "quickstart.ipynb"), tmp_path)
    port = _free_port()
    env = dict(os.environ, JUPYTER_CONFIG_DIR=str(tmp_path / ".jupyter"), JUPYTER_RUNTIME_DIR=str(tmp_path / ".rt"),
               JUPYTER_DATA_DIR=str(tmp_path / ".data"))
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
        yield f"http://127.0.0.1:{port}/lab/tree/quickstart.ipynb?token=wgpu-csm-test"
    finally:
        server.terminate()
        try:
            server.wait(15)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (scripts/setup.sh --test installs Debian's)")
def test_quickstart_runs_in_jupyterlab_and_the_viewer_responds(jupyterlab, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright comes with the test extra")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"],
        )
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(jupyterlab, timeout=90_000)
            page.wait_for_selector(".jp-Notebook", timeout=90_000)
            time.sleep(2)  # let the kernel connect
            page.click("text=Run", timeout=20_000)
            page.click("text=Run All Cells", timeout=20_000)
            view = page.wait_for_selector("img.renderview-view", timeout=240_000)
            view.scroll_into_view_if_needed()

            def shot(path):
                view.screenshot(path=str(path))
                return np.asarray(Image.open(path).convert("RGB"), float)

            deadline = time.time() + 120
            before = shot(tmp_path / "before.png")
            while before.std() < 5 and time.time() < deadline:  # the first frame arrives after the widget sizes
                time.sleep(1)
                before = shot(tmp_path / "before.png")
            assert before.std() > 5, "the live widget shows a rendered, non-blank frame"
            box = view.bounding_box()
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            page.mouse.move(cx, cy)
            page.mouse.down(button="right")
            for k in range(1, 11):
                page.mouse.move(cx + 12 * k, cy + 2 * k)
                time.sleep(0.05)
            page.mouse.up(button="right")
            after = shot(tmp_path / "after.png")
            while np.abs(after - before).mean() < 1 and time.time() < deadline:
                time.sleep(1)
                after = shot(tmp_path / "after.png")
            assert np.abs(after - before).mean() > 1, "a right-drag turns the camera and the widget redraws"
        finally:
            browser.close()
