"""The desktop viewer with its ImGui settings panel opens a real window (on Xvfb) and draws the scene."""

from __future__ import annotations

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


def read_xwd(path: str) -> np.ndarray:
    """The Xvfb screen (-fbdir) as an (H, W, 3) array: XWD header, colour map, then 32-bit BGRX pixels."""
    data = open(path, "rb").read()
    header_size, _, _, _, width, height = struct.unpack(">6I", data[:24])
    bytes_per_line = struct.unpack(">I", data[48:52])[0]
    ncolors = struct.unpack(">I", data[76:80])[0]
    start = header_size + ncolors * 12
    px = np.frombuffer(data[start : start + bytes_per_line * height], np.uint8).reshape(height, bytes_per_line)
    return px[:, : width * 4].reshape(height, width, 4)[..., [2, 1, 0]]


@pytest.mark.skipif(XVFB is None, reason="Xvfb is not installed (scripts/setup.sh --test installs Debian's)")
def test_view_window_draws_scene_and_panel(tmp_path):
    pytest.importorskip("imgui_bundle", reason="imgui-bundle comes with the test extra")
    pytest.importorskip("glfw", reason="glfw comes with the test extra")
    read_fd, write_fd = os.pipe()  # Xvfb picks a free display number and writes it here (-displayfd)
    xvfb = subprocess.Popen([XVFB, "-displayfd", str(write_fd), "-screen", "0", "800x600x24", "-fbdir", str(tmp_path),
                             "-nolisten", "tcp"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            pass_fds=(write_fd,))
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as fh:
            display = ":" + fh.readline().strip()
        assert display != ":", "Xvfb did not start"
        env = dict(os.environ, DISPLAY=display)
        view = subprocess.Popen([sys.executable, "-m", "wgpu_csm", "view", "--size", "640x400", "--frames", "100000"],
                                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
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
            panel = window[60:400, 60:300]
            assert (panel.mean(axis=-1) < 70).mean() > 0.3, "the dark ImGui panel is drawn over the scene"
        finally:
            view.terminate()
            view.wait(20)
    finally:
        xvfb.terminate()
        xvfb.wait(10)
