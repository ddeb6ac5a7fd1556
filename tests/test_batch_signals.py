"""A real `python -m wgpu_csm render` stopped by SIGINT (Ctrl-C), SIGTERM or SIGKILL after its first frame:
exit 130 with one line (no traceback), a valid manifest of the finished frames, and `--resume` then completes
with files byte-identical to an uninterrupted run."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from wgpu_csm import batch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FRAMES = 40  # about 2 s of rendering after the first frame here: the signal lands well inside the job
JOB = ["render", "--orbit", str(FRAMES), "--size", "48x32", "--outputs", "color,depth", "--accumulate", "2",
       "--seed", "5", "--no-progress"]

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def cli(out, *extra):
    return [sys.executable, "-m", "wgpu_csm", *JOB, "--out", str(out), *extra]


def frame_files(folder):
    return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder)) if n[:5].isdigit()}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "out"
    p = subprocess.run(cli(out), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return frame_files(out)


def start_and_signal(out, sig):
    proc = subprocess.Popen(cli(out), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (out.is_dir() and any(n.endswith("_color.png") and n[:5].isdigit() for n in os.listdir(out))):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no frame appeared"
        time.sleep(0.005)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=300)
    return proc.returncode, stdout, stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_a_stopped_job_resumes_to_the_same_bytes(tmp_path, uninterrupted, sig):
    out = tmp_path / "out"
    rc, stdout, stderr = start_and_signal(out, sig)
    m = json.loads((out / "manifest.json").read_text())  # valid JSON whatever the signal: written atomically
    assert not m["complete"] and m["completed_frames"] == len(m["frame_records"]) < FRAMES
    for rec in m["frame_records"]:  # every frame it lists is complete on disk
        for name, info in rec["checksums"].items():
            assert hashlib.sha256((out / name).read_bytes()).hexdigest() == info["sha256"], name
    if sig == signal.SIGKILL:
        assert rc == -signal.SIGKILL
    else:
        assert rc == 130, stderr
        assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
        k = m["completed_frames"]
        assert f"interrupted after {k} of {FRAMES} frames; rerun with --resume" in stderr, stderr
        assert k >= 1, "the frame seen on disk before the signal is kept"
        assert not [n for n in os.listdir(out) if n.startswith(batch.TEMP_PREFIX)], "no temporary files left"
    p = subprocess.run(cli(out, "--resume"), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert f"{FRAMES} of {FRAMES} frames" in p.stdout
    assert not [n for n in os.listdir(out) if n.startswith(batch.TEMP_PREFIX)]
    assert frame_files(out) == uninterrupted, "resumed files are byte-identical to an uninterrupted run"
