"""`python -m wgpu_csm render` with bad input: every option, bad values and combinations that cannot work (or
would be silently ignored) give one clear message naming the option and exit 2, never a traceback.

The table runs ``cli.main`` in-process (each case fails before any frame renders, so no device is needed); two
cases also run as real subprocesses to check what a shell user sees."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from wgpu_csm import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GOOD_CAMS = {"cameras": [{"position": [0, 3, 8], "look_at": [0, 0.5, 0]}]}


def _write(name, content):
    def setup(d):
        path = d / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content if isinstance(content, str) else json.dumps(content))
    return setup


def _folder(name):
    return lambda d: (d / name).mkdir()


def _manifest(content):
    return _write("out/manifest.json", content)


# (case id, arguments ({d} = the test's folder), fragments the message must hold, setup(folder) or None)
CASES = [
    ("fov-zero", ["--fov", "0"], ["--fov", "(0, 180)"], None),
    ("fov-negative", ["--fov", "-10"], ["--fov", "'-10'"], None),
    ("fov-180", ["--fov", "180"], ["--fov"], None),
    ("fov-nan", ["--fov", "nan"], ["--fov"], None),
    ("fov-word", ["--fov", "wide"], ["--fov", "'wide'"], None),
    ("elevation-90", ["--elevation", "95"], ["--elevation", "(-90, 90)"], None),
    ("elevation-inf", ["--elevation", "inf"], ["--elevation"], None),
    ("sun-elevation", ["--sun", "10", "100"], ["--sun", "elevation", "[-90, 90]"], None),
    ("sun-word", ["--sun", "east", "10"], ["--sun", "'east'"], None),
    ("orbit-zero", ["--orbit", "0"], ["--orbit", "[1, 100000]", "'0'"], None),
    ("turntable-negative", ["--turntable", "-3"], ["--turntable"], None),
    ("orbit-word", ["--orbit", "many"], ["--orbit"], None),
    ("orbit-huge", ["--orbit", "1000000"], ["--orbit", "100000"], None),
    ("random-zero", ["--random", "0"], ["--random"], None),
    ("sun-sweep-zero", ["--sun-sweep", "0"], ["--sun-sweep"], None),
    ("size-0x0", ["--size", "0x0"], ["--size", "width", "[1, 8192]"], None),
    ("size-word", ["--size", "abc"], ["--size", "WIDTHxHEIGHT", "'abc'"], None),
    ("size-negative", ["--size=-64x48"], ["--size", "width", "-64"], None),
    ("size-half", ["--size", "64x"], ["--size"], None),
    ("size-3d", ["--size", "64x48x2"], ["--size"], None),
    ("size-huge", ["--size", "64x9000"], ["--size", "height", "9000"], None),
    ("outputs-unknown", ["--outputs", "color,specular"], ["--outputs", "specular"], None),
    ("outputs-empty", ["--outputs", ""], ["--outputs", "non-empty"], None),
    ("outputs-twice", ["--outputs", "color,depth,color"], ["--outputs", "'color' more than once"], None),
    ("format-no-equals", ["--format", "depth"], ["--format", "OUTPUT=FORMAT", "'depth'"], None),
    ("format-unknown-output", ["--format", "specular=png"], ["--format", "unknown output 'specular'"], None),
    ("format-unknown-format", ["--outputs", "depth", "--format", "depth=jpg"], ["--format", "npy or png16"], None),
    ("format-not-an-output", ["--format", "depth=png16"], ["--format depth=png16", "not among --outputs"], None),
    ("format-twice", ["--outputs", "depth", "--format", "depth=npy", "--format", "depth=png16"],
     ["--format", "twice"], None),
    ("shadow-unknown-field", ["--shadow", "nonsense=1"], ["--shadow", "unknown field 'nonsense'"], None),
    ("shadow-no-equals", ["--shadow", "resolution"], ["--shadow", "FIELD=VALUE"], None),
    ("shadow-range", ["--shadow", "cascade_count=9"], ["--shadow", "cascade_count"], None),
    ("shadow-type", ["--shadow", "cascade_count=two"], ["--shadow", "cascade_count", "integer"], None),
    ("shadow-bool", ["--shadow", "contact_shadows=maybe"], ["--shadow", "contact_shadows", "true or false"], None),
    ("shadow-mode", ["--shadow", "shadow_mode=soft"], ["--shadow", "shadow_mode", "'soft'"], None),
    ("shadow-nan", ["--shadow", "slope_bias=nan"], ["--shadow", "slope_bias"], None),
    ("shadow-and-no-shadows", ["--no-shadows", "--shadow", "pcf_radius=2"], ["--shadow", "--no-shadows"], None),
    ("accumulate-zero", ["--accumulate", "0"], ["--accumulate", "[1, 1024]"], None),
    ("accumulate-huge", ["--accumulate", "5000"], ["--accumulate", "[1, 1024]"], None),
    ("jitter-without-accumulate", ["--jitter-light"], ["--jitter-light", "--accumulate"], None),
    ("seed-negative", ["--seed", "-1"], ["--seed", ">= 0", "'-1'"], None),
    ("seed-fraction", ["--seed", "1.5"], ["--seed"], None),
    ("unknown-option", ["--bogus"], ["unrecognized arguments", "--bogus"], None),
    ("two-camera-sets", ["--orbit", "2", "--random", "2"], ["one camera set", "--orbit", "--random"], None),
    ("fov-with-camera-file", ["--cameras", "{d}/c.json", "--fov", "30"], ["--fov", "--cameras"],
     _write("c.json", GOOD_CAMS)),
    ("elevation-with-random", ["--random", "3", "--elevation", "10"], ["--elevation", "--random"], None),
    ("sun-and-sun-sweep", ["--sun-sweep", "3", "--sun", "10", "20"], ["--sun", "--sun-sweep"], None),
    ("sun-sweep-count", ["--orbit", "4", "--sun-sweep", "3"], ["--sun-sweep 3", "4 cameras"], None),
    ("model-missing", ["{d}/missing.glb"], ["not found", "missing.glb"], None),
    ("model-folder", ["{d}/models"], ["MODEL", "is a folder"], _folder("models")),
    ("model-garbage", ["{d}/junk.glb"], ["could not read", "junk.glb"], _write("junk.glb", "not a model\n")),
    ("cameras-missing", ["--cameras", "{d}/nope.json"], ["--cameras", "not found", "nope.json"], None),
    ("cameras-folder", ["--cameras", "{d}"], ["--cameras", "is a folder"], None),
    ("cameras-bad-yaml", ["--cameras", "{d}/c.yaml"], ["--cameras", "c.yaml", "line 3", "YAML"],
     _write("c.yaml", "cameras:\n  - {position: [0, 1, 2]\n  - x: [\n")),
    ("cameras-bad-json", ["--cameras", "{d}/c.json"], ["--cameras", "c.json", "line 2", "JSON"],
     _write("c.json", '{"cameras": [\n  {"position": [0, 1, 2],}\n]}')),
    ("cameras-binary", ["--cameras", "{d}/c.json"], ["--cameras", "c.json", "line 1", "not a text file"],
     _write("c.json", b"\x89PNG\r\n\x1a\n\x00\x00")),
    ("cameras-fov-word", ["--cameras", "{d}/c.json"], ["--cameras", "frame 1", "fov_deg", "'wide'"],
     _write("c.json", {"cameras": [{"position": [0, 3, 8]}, {"position": [0, 3, 8], "fov_deg": "wide"}]})),
    ("cameras-light-without-direction", ["--cameras", "{d}/c.json"], ["--cameras", "lights[0]", "'direction'"],
     _write("c.json", {**GOOD_CAMS, "lights": [{"intensity": 2}]})),
    ("cameras-lights-string", ["--cameras", "{d}/c.json"], ["--cameras", "'lights' must be a list", "'sun'"],
     _write("c.json", {**GOOD_CAMS, "lights": "sun"})),
    ("cameras-lights-and-sun", ["--cameras", "{d}/c.json", "--sun", "10", "20"], ["--sun", "gives the lights"],
     _write("c.json", {**GOOD_CAMS, "lights": [{"direction": [0, -1, 0]}]})),
    ("out-is-a-file", ["--out", "{d}/file"], ["--out", "not a writable folder"], _write("file", "x")),
    ("out-unwritable", ["--out", "/proc/wgpu-csm-cannot-write"], ["--out", "writable"], None),
    ("exposure-ev-range", ["--exposure-ev", "30"], ["--exposure-ev", "[-24, 24]", "'30'"], None),
    ("exposure-ev-nan", ["--exposure-ev", "nan"], ["--exposure-ev"], None),
    ("transforms-json-without-color", ["--transforms-json", "--outputs", "depth"],
     ["--transforms-json needs the color output", "--outputs"], None),
    ("transforms-json-two-fovs", ["--cameras", "{d}/c.json", "--transforms-json"],
     ["--transforms-json holds one set of intrinsics", "same fov"],
     _write("c.json", {"cameras": [{"position": [0, 3, 8]}, {"position": [0, 3, 8], "fov_deg": 30}]})),
    ("resume-and-overwrite", ["--resume", "--overwrite"], ["--resume and --overwrite: choose one"], None),
    ("manifest-list", ["--resume"], ["cannot resume", "manifest.json", "not a wgpu-csm batch manifest", "list"],
     _manifest([])),
    ("manifest-not-json", ["--resume"], ["cannot resume", "unreadable"], _manifest("{\"version\": 2,")),
    ("manifest-binary", ["--resume"], ["cannot resume", "unreadable"], _manifest(b"\xff\xfe\x00")),
    ("manifest-old-version", ["--resume"], ["cannot resume", "version 1"],
     _manifest({"version": 1, "frame_records": []})),
    ("manifest-frame-without-index", ["--resume"], ["cannot resume", "frame_records[0]", "'index'"],
     _manifest({"version": 2, "scene": {}, "frame_hashes": {"camera": [], "lights": []},
                "frame_records": [{"files": {}, "checksums": {}}]})),
    ("manifest-index-twice", ["--resume"], ["cannot resume", "frame 3 is listed twice"],
     _manifest({"version": 2, "scene": {}, "frame_hashes": {"camera": [], "lights": []},
                "frame_records": [{"index": 3, "files": {}, "checksums": {}}] * 2})),
    ("manifest-of-another-job", ["--resume"], ["cannot resume", "another job", "written by wgpu-csm None",
                                               "frame count was None, this job has 1"],
     _manifest({"version": 2, "scene": {}, "frame_hashes": {"camera": [], "lights": []}, "frame_records": []})),
    ("manifest-no-identity", ["--resume"], ["cannot resume", "identity"],
     _manifest({"version": 2, "frame_records": []})),
    # Found by an outside check: each was accepted (or named the camera's radians, not the option).
    ("fov-below-the-camera", ["--fov", "0.00005"], ["--fov must be in [5.73e-05, 179.9999] degrees", "got 5e-05"],
     None),
    ("seed-too-large", ["--seed", str(2**40)], ["--seed must be an integer in [0, 4294967295]"], None),
    ("seed-accumulate", ["--seed", str(2**31), "--accumulate", "4"], ["--seed must be an integer in [0, 1073741823]"],
     None),
    ("sun-sweep-file-lights", ["--cameras", "{d}/c.json", "--sun-sweep", "3"],
     ["--sun-sweep has no effect", "gives the lights"],
     _write("c.json", {**GOOD_CAMS, "lights": [{"direction": [0, -1, 0]}]})),
    ("contact-without-contact-shadows", ["--outputs", "color,contact"],
     ["--outputs contact needs contact shadows", "--shadow contact_shadows=true"], None),
    ("contact-with-no-shadows", ["--outputs", "color,contact", "--no-shadows"], ["--outputs contact needs"], None),
    ("foreign-manifest", ["--out", "{d}/o"], ["holds a manifest this job cannot read as its own", "--overwrite"],
     _write("o/manifest.json", {"app": "another program's"})),
    ("empty-out", ["--out", ""], ["--out must name a folder"], None),
    ("manifest-folder", ["--out", "{d}/o"], ["manifest.json", "cannot read as its own", "Is a directory"],
     lambda d: (d / "o" / "manifest.json").mkdir(parents=True)),
]


def run_main(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(("args", "fragments", "setup"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_render_input_is_one_message_naming_the_option(tmp_path, capsys, args, fragments, setup):
    if setup is not None:
        setup(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in args]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    rc, out, err = run_main(["render", "--size", "32x24", "--no-progress", *argv], capsys)
    assert rc == 2, (rc, out, err)
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err
    assert not (tmp_path / "out").exists() or "--out" in " ".join(args) or "--resume" in args, \
        "a refused job leaves no folder it made behind"


@pytest.mark.parametrize(("args", "fragment"), [(["--fov", "-10"], "--fov"), (["--orbit", "0"], "--orbit")])
def test_a_shell_user_sees_one_line_and_exit_2(tmp_path, args, fragment):
    p = subprocess.run([sys.executable, "-m", "wgpu_csm", "render", *args, "--out", str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and fragment in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_a_bad_manifest_from_the_shell(tmp_path):
    (tmp_path / "manifest.json").write_text("[]")
    p = subprocess.run([sys.executable, "-m", "wgpu_csm", "render", "--resume", "--out", str(tmp_path),
                        "--no-progress"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "cannot resume" in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_view_without_a_display_says_so(monkeypatch, capsys):
    from wgpu_csm import cli

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(cli.sys, "platform", "linux")
    assert cli.main(["view"]) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "Jupyter viewer" in err and "Traceback" not in err
    # A missing model is named first: no display would not be the user's only problem.
    assert cli.main(["view", "no-such-model.glb"]) == 2
    assert "model file not found: no-such-model.glb" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        cli.main(["view", "--frames", "0"])
    assert exc.value.code == 2 and "--frames: must be an integer >= 1" in capsys.readouterr().err


def test_view_on_a_display_that_cannot_be_reached_says_so(tmp_path):
    """A DISPLAY set but dead (a stale ssh X forward) failed deep in rendercanvas with a ZeroDivisionError
    traceback (found by an outside check); it is one message and exit 2, as with no DISPLAY."""
    env = {**os.environ, "DISPLAY": ":97", "XAUTHORITY": str(tmp_path / "none")}
    env.pop("WAYLAND_DISPLAY", None)
    p = subprocess.run([sys.executable, "-m", "wgpu_csm", "view", "--size", "64x48"], cwd=ROOT, capture_output=True,
                       text=True, timeout=300, env=env)
    assert p.returncode == 2, p.stderr
    assert "could not open a window on :97" in p.stderr and "Jupyter viewer" in p.stderr, p.stderr
    assert "Failed to open display :97" in p.stderr and "ZeroDivisionError" not in p.stderr, p.stderr  # GLFW's words
    assert "GLFWError" not in p.stderr, p.stderr  # (once, in the message: not as warnings above it too)
    assert "Traceback" not in p.stderr, p.stderr


def test_a_refused_job_leaves_none_of_the_folders_it_made_and_names_its_own_folder(tmp_path, capsys):
    """A nested --out made for a job that is then refused is removed to the first folder that was there; and only
    the option a message starts with is spelled as an option, not a folder of the same name (a second read found
    both: `nest/a` left behind, and `.../exposure_ev` reported as `.../--exposure-ev`)."""
    cams = tmp_path / "c.json"
    cams.write_text(json.dumps({"cameras": [{"position": [0, 3, 8]}, {"position": [0, 3, 8], "fov_deg": 30}]}))
    nested = tmp_path / "nest" / "a" / "b"
    rc, _, err = run_main(["render", "--size", "32x24", "--no-progress", "--cameras", str(cams), "--transforms-json",
                           "--out", str(nested)], capsys)
    assert rc == 2 and "--transforms-json holds one set of intrinsics" in err, err
    assert not (tmp_path / "nest").exists()
    folder = tmp_path / "exposure_ev"
    assert run_main(["render", "--size", "32x24", "--no-progress", "--out", str(folder)], capsys)[0] == 0
    rc, _, err = run_main(["render", "--size", "32x24", "--no-progress", "--exposure-ev", "2", "--out", str(folder)],
                          capsys)
    assert rc == 2 and f"{folder} holds the frames of another wgpu-csm job" in err, err
    assert "'exposure_ev': None" in err and "--exposure-ev" not in err.split("holds")[0], err


def test_a_job_refused_by_the_lock_leaves_the_winners_new_folder(tmp_path, capsys, monkeypatch):
    # Found by an outside check (timing forced): job B saw --out missing, job A then made and locked it, B was refused
    # by the lock and removed A's still empty folder. The timing is forced here by B's view of what was missing.
    from wgpu_csm import batch

    out = tmp_path / "renders"
    out.mkdir()
    held = batch._lock_folder(str(out))  # job A
    try:
        monkeypatch.setattr(cli, "_missing_folders", lambda path: [str(out)])
        rc, _, err = run_main(["render", "--size", "32x24", "--no-progress", "--out", str(out)], capsys)
        assert rc == 2 and "being written by another wgpu-csm job" in err, err
        assert out.is_dir(), "the folder job A holds is still there"
        assert batch.remove_empty_folder(str(out)) is False and out.is_dir()
    finally:
        held.close()
    assert batch.remove_empty_folder(str(out)) is True and not out.exists()
    assert batch.remove_empty_folder(str(tmp_path / "none")) is True
