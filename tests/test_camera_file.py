"""wgpu_csm.cameras.load_camera_file: the camera-file schema (JSON and YAML), and one CameraFileError naming
the file and line (syntax) or the field and frame (values) for every bad input. No GPU."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm import cameras as camsets


def write(tmp_path, text, name="cams.json"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text if isinstance(text, str) else json.dumps(text))
    return path


def test_json_cameras_and_lights(tmp_path):
    f = write(tmp_path, {"cameras": [{"position": [0, 3, 8], "look_at": [0, 0.5, 0], "fov_deg": 40},
                                     {"position": [6, 2, 2], "yaw": 1.2, "pitch": -0.1, "near": 0.5, "far": 50}],
                         "lights": [{"direction": [0.3, -1, 0.2], "intensity": 2.0, "color": [1, 0.9, 0.8],
                                     "cast_shadows": False}]})
    cams, lights = camsets.load_camera_file(f, 16 / 9)
    assert len(cams) == 2 and all(c.aspect == pytest.approx(16 / 9) for c in cams)
    assert cams[0].fov == pytest.approx(math.radians(40))
    assert np.dot(cams[0].forward(), np.subtract([0, 0.5, 0], [0, 3, 8])) > 0, "look_at points the camera"
    assert cams[1].yaw == pytest.approx(1.2) and cams[1].near == 0.5 and cams[1].far == 50
    assert len(lights) == 1 and isinstance(lights[0], wc.DirectionalLight) and lights[0].intensity == 2.0
    assert lights[0].cast_shadows is False
    assert camsets.load_camera_file(write(tmp_path, {"cameras": [{"position": [0, 1, 5]}]}), 1.0).lights is None


def test_a_byte_order_mark_is_not_a_parse_error(tmp_path):
    # Found by an outside check: a camera file saved by a Windows editor (UTF-8 with a BOM) was refused.
    for name in ("c.json", "c.yaml"):
        path = tmp_path / name
        path.write_bytes(b"\xef\xbb\xbf" + json.dumps({"cameras": [{"position": [0, 1, 5]}]}).encode())
        cams, _ = camsets.load_camera_file(str(path), 1.0)
        np.testing.assert_array_equal(cams[0].position, [0, 1, 5])


def test_yaml_per_frame_lights(tmp_path):
    pytest.importorskip("yaml", reason="PyYAML comes with the test extra")
    f = write(tmp_path, "cameras:\n  - {position: [0, 3, 8], look_at: [0, 0.5, 0]}\n"
                        "lights:\n  - [{direction: [0.3, -1, 0.2]}]\n  - []\n", "cams.yaml")
    cams, lights = camsets.load_camera_file(f, 1.5)
    assert len(cams) == 1 and len(lights) == 2 and len(lights[0]) == 1 and lights[1] == []


CAM = {"position": [0, 2, 6]}
BAD = [
    # (file content, file name, fragments the message must hold)
    ('{"cameras": [\n  {"position": [0, 1, 2]}\n  {"position": [1, 1, 2]}\n]}', "c.json", ["c.json", "line 3", "JSON"]),
    ("cameras:\n  - {position: [0, 1, 2]\n  - x: [\n", "c.yaml", ["c.yaml", "line", "YAML"]),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "c.json", ["c.json", "line 1", "not a text file"]),
    (b'{"cameras": [\n {"position": [0, 1, 2]}\x00]}', "c.json", ["c.json", "line 2", "byte 0x00"]),
    (b'{"cameras": []}\n\xff\xfe', "c.yaml", ["c.yaml", "line 2", "not a text file"]),
    ("", "c.yaml", ["c.yaml", "empty file"]),
    ("[]", "c.json", ["c.json", "'cameras'"]),
    ({"cameras": []}, "c.json", ["'cameras' must be a non-empty list"]),
    ({"cameras": "front"}, "c.json", ["'cameras' must be a non-empty list"]),
    ({"cameras": [CAM], "camras": []}, "c.json", ["unknown key 'camras'"]),
    ({"cameras": [CAM, {"yaw": 1}]}, "c.json", ["frame 1", "cameras[1]", "needs a 'position'"]),
    ({"cameras": [CAM, 5]}, "c.json", ["frame 1", "expected an object"]),
    ({"cameras": [{"position": [0, 1]}]}, "c.json", ["frame 0", "position must be 3 finite numbers"]),
    ({"cameras": [{"position": [0, 1, "x"]}]}, "c.json", ["frame 0", "position"]),
    ({"cameras": [CAM, CAM, {"position": [0, 1, 2], "fov_deg": "wide"}]}, "c.json",
     ["frame 2", "cameras[2]", "fov_deg", "[5.73e-05, 179.9999]", "'wide'"]),
    ({"cameras": [{"position": [0, 1, 2], "fov_deg": 0}]}, "c.json", ["frame 0", "fov_deg", "got 0"]),
    ({"cameras": [{"position": [0, 1, 2], "fov_deg": 180}]}, "c.json", ["fov_deg", "got 180"]),
    # Inside (0, 180) but past the Camera's pi - 1e-6: it said 'fov must be in [1e-06, 3.14159] radians'
    ({"cameras": [{"position": [0, 1, 2], "fov_deg": 179.9999999}]}, "c.json",
     ["frame 0", "fov_deg must be a number of degrees in [5.73e-05, 179.9999]", "got 179.9999999"]),
    ({"cameras": [{"position": [0, 1, 2], "fov": 40}]}, "c.json", ["frame 0", "unknown field 'fov'", "fov_deg"]),
    ({"cameras": [{"position": [0, 1, 2], "yaw": "left"}]}, "c.json", ["frame 0", "yaw", "'left'"]),
    ({"cameras": [{"position": [0, 1, 2], "yaw": True}]}, "c.json", ["frame 0", "yaw", "True"]),
    ({"cameras": [{"position": [0, 1, 2], "pitch": 2.0}]}, "c.json", ["frame 0", "pitch"]),
    ({"cameras": [{"position": [0, 1, 2], "near": 0}]}, "c.json", ["frame 0", "near"]),
    ({"cameras": [{"position": [0, 1, 2], "near": 5, "far": 1}]}, "c.json", ["frame 0", "far"]),
    ({"cameras": [{"position": [0, 1, 2], "look_at": [0, 1, 2]}]}, "c.json", ["frame 0", "look_at"]),
    ({"cameras": [{"position": [0, 1, 2], "look_at": [0, 0, 0], "yaw": 1}]}, "c.json", ["frame 0", "not both"]),
    ('{"cameras": [{"position": [0, 1, 2], "far": NaN}]}', "c.json", ["frame 0", "far", "nan"]),
    ({"cameras": [CAM], "lights": [{"intensity": 2}]}, "c.json", ["lights[0]", "needs a 'direction'"]),
    ({"cameras": [CAM], "lights": "sun"}, "c.json", ["'lights' must be a list", "'sun'"]),
    ({"cameras": [CAM], "lights": [{"direction": [0, -1, 0]}, [{"direction": [0, -1, 0]}]]}, "c.json",
     ["not a mix"]),
    ({"cameras": [CAM], "lights": [{"direction": [0, 0, 0]}]}, "c.json", ["lights[0]", "direction"]),
    ({"cameras": [CAM], "lights": [{"direction": [0, -1, 0], "intensity": -1}]}, "c.json", ["lights[0]", "intensity"]),
    ({"cameras": [CAM], "lights": [{"direction": [0, -1, 0], "color": [1, -1, 0]}]}, "c.json", ["lights[0]", "color"]),
    ({"cameras": [CAM], "lights": [{"direction": [0, -1, 0], "cast_shadows": "no"}]}, "c.json",
     ["lights[0]", "cast_shadows", "true or false"]),
    ({"cameras": [CAM], "lights": [{"direction": [0, -1, 0], "colour": [1, 1, 1]}]}, "c.json",
     ["lights[0]", "unknown field 'colour'"]),
    ({"cameras": [CAM], "lights": [[{"direction": [0, -1, 0]}], [{"direction": [0, -1]}]]}, "c.json",
     ["frame 1", "lights[1][0]", "direction"]),
    ({"cameras": [CAM, CAM, CAM], "lights": [[], []]}, "c.json", ["3 cameras and 2 per-frame light sets"]),
]


@pytest.mark.parametrize(("content", "name", "fragments"), BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_camera_files_name_the_file_and_the_place(tmp_path, content, name, fragments):
    f = write(tmp_path, content, name)
    with pytest.raises(camsets.CameraFileError) as err:
        camsets.load_camera_file(f, 4 / 3)
    assert isinstance(err.value, ValueError)
    for fragment in fragments:
        assert fragment in str(err.value), str(err.value)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(camsets.CameraFileError, match="not found"):
        camsets.load_camera_file(tmp_path / "nope.json", 1.0)
    with pytest.raises(camsets.CameraFileError, match="is a folder"):
        camsets.load_camera_file(tmp_path, 1.0)
    with pytest.raises(ValueError, match="aspect"):
        camsets.load_camera_file(write(tmp_path, {"cameras": [CAM]}), 0.0)


@pytest.mark.parametrize("name", ["deep.json", "deep.yaml"])
def test_a_file_nested_too_deeply_is_a_camera_file_error(tmp_path, name):
    """100,000 nested brackets made the parsers raise RecursionError (a traceback, not the file's name)."""
    f = tmp_path / name
    f.write_text(("position: " if name.endswith("yaml") else '{"position": ') + "[" * 100_000 + "]" * 100_000
                 + ("" if name.endswith("yaml") else "}"))
    with pytest.raises(camsets.CameraFileError, match=f"{name}: nested too deeply"):
        camsets.load_camera_file(f, 1.0)


@pytest.mark.parametrize(("name", "text", "fragment"), [
    ("twice.json", '{"cameras": [{"position": [0, 1, 5]}], "cameras": [{"position": [0, 1, 9]}]}',
     "twice.json: key 'cameras' appears twice"),
    ("twice.json", '{"cameras": [{"position": [0, 1, 5], "position": [0, 1, 9]}]}', "key 'position' appears twice"),
    ("twice.yaml", "cameras:\n  - position: [0, 1, 5]\ncameras:\n  - position: [0, 1, 9]\n",
     "twice.yaml, line 3, column 1: not valid YAML (key 'cameras' appears twice"),
])
def test_a_key_given_twice_is_refused(tmp_path, name, text, fragment):
    """JSON and YAML keep the last of two equal keys in silence: the first camera list was dropped unseen."""
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(camsets.CameraFileError, match=re.escape(fragment)):
        camsets.load_camera_file(f, 1.0)


def test_yaml_merge_keys_still_load(tmp_path):
    """The duplicate-key check must leave YAML's merge keys alone (a second read found them refused): an explicit
    key overrides a merged one."""
    f = tmp_path / "merge.yaml"
    f.write_text("cameras:\n  - &d {position: [0, 1, 5], fov_deg: 40}\n  - <<: *d\n    position: [0, 1, 9]\n")
    cams = camsets.load_camera_file(f, 1.0).cameras
    assert [list(c.position) for c in cams] == [[0, 1, 5], [0, 1, 9]]
    assert cams[1].fov == pytest.approx(math.radians(40))
