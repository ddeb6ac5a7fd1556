"""Command line: demo renders a PNG, info prints the adapter, bad input exits non-zero with one message."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "wgpu_csm", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_demo_writes_a_png_and_says_where(tmp_path):
    out = tmp_path / "demo.png"
    p = run("demo", "--out", str(out), "--size", "96x64")
    assert p.returncode == 0, p.stderr
    assert str(out) in p.stdout
    img = np.asarray(Image.open(out))
    assert img.shape == (64, 96, 4)
    assert img[..., :3].std() > 10, "the demo image is not blank"


def test_demo_with_a_model(tmp_path):
    import trimesh

    model = tmp_path / "box.ply"
    trimesh.creation.box((1, 1, 1)).export(model)
    out = tmp_path / "m.png"
    p = run("demo", str(model), "--out", str(out), "--size", "64x48")
    assert p.returncode == 0, p.stderr
    assert out.is_file()


def test_info_prints_the_adapter():
    p = run("info")
    assert p.returncode == 0, p.stderr
    assert "adapter:" in p.stdout and "XDG_RUNTIME_DIR" not in p.stderr


def test_bad_input_is_one_clear_message(tmp_path):
    p = run("demo", str(tmp_path / "nope.glb"), "--out", str(tmp_path / "x.png"))
    assert p.returncode != 0 and "not found" in p.stderr and "Traceback" not in p.stderr
    p = run("demo", "--size", "0x10")
    assert p.returncode != 0 and "size" in p.stderr
