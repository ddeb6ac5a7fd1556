"""CameraController driven by synthetic rendercanvas events; camera state checked exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc


def key(k, down=True, mods=()):
    return {"event_type": "key_down" if down else "key_up", "key": k, "modifiers": tuple(mods)}


def pointer(kind, x, y, button=2, buttons=(2,)):
    return {"event_type": f"pointer_{kind}", "x": x, "y": y, "button": button, "buttons": buttons, "modifiers": ()}


def make(**kw):
    cam = wc.Camera(position=(0, 1, 5), yaw=0.0, pitch=0.0)
    return cam, wc.CameraController(cam, **kw)


def test_wasd_moves_along_forward_and_right_at_speed():
    cam, c = make()
    c.handle_event(key("w"))
    assert c.update(0.5)
    np.testing.assert_allclose(cam.position, (0, 1, 5 - 2.5), atol=1e-12)  # 5 m/s * 0.5 s along -Z
    c.handle_event(key("w", down=False))
    c.handle_event(key("d"))
    c.update(0.2)
    np.testing.assert_allclose(cam.position, (1.0, 1, 2.5), atol=1e-12)


def test_diagonal_is_normalised_and_shift_triples_speed():
    cam, c = make()
    for k in ("w", "d"):
        c.handle_event(key(k))
    c.update(1.0)
    np.testing.assert_allclose(np.linalg.norm(cam.position - (0, 1, 5)), 5.0, atol=1e-12)
    c.handle_event(key("Shift"))
    before = cam.position
    c.update(1.0)
    np.testing.assert_allclose(np.linalg.norm(cam.position - before), 15.0, atol=1e-12)


def test_space_and_ctrl_move_along_world_y_and_w_flies_with_pitch():
    cam, c = make()
    cam.pitch = math.radians(30)
    c.handle_event(key(" "))
    c.update(1.0)
    np.testing.assert_allclose(cam.position, (0, 6, 5), atol=1e-12)
    c.handle_event(key(" ", down=False))
    c.handle_event(key("Control"))
    c.update(0.2)
    np.testing.assert_allclose(cam.position, (0, 5, 5), atol=1e-12)
    c.handle_event(key("Control", down=False))
    c.handle_event(key("w"))
    c.update(1.0)
    np.testing.assert_allclose(cam.position, np.array([0, 5, 5]) + 5 * cam.forward(), atol=1e-12)


def test_frame_rate_independent():
    cam_a, a = make()
    cam_b, b = make()
    a.handle_event(key("w"))
    b.handle_event(key("w"))
    a.update(1.0)
    for _ in range(60):
        b.update(1.0 / 60.0)
    np.testing.assert_allclose(cam_a.position, cam_b.position, atol=1e-9)


def test_right_drag_rotates_with_sensitivity_and_clamps_pitch():
    captured = []
    cam, c = make(capture_cursor=captured.append)
    assert c.handle_event(pointer("down", 100, 100))
    assert c.rotating and captured == [True]
    c.handle_event(pointer("move", 110, 95))
    assert cam.yaw == pytest.approx(10 * 0.003)
    assert cam.pitch == pytest.approx(5 * 0.003)
    c.handle_event(pointer("move", 110, -100000))
    assert cam.pitch == pytest.approx(math.radians(89))
    c.handle_event(pointer("up", 110, 0))
    assert not c.rotating and captured == [True, False]
    assert not c.handle_event(pointer("move", 300, 300)), "no rotation after release"


def test_a_stale_move_delivered_after_the_press_does_not_end_the_drag():
    cam, c = make()
    c.handle_event({**pointer("down", 10, 10), "time_stamp": 2.0})
    c.handle_event({**pointer("move", 5, 5, button=0, buttons=()), "time_stamp": 1.9})  # from before the press
    assert c.rotating
    c.handle_event({**pointer("move", 20, 10), "time_stamp": 2.1})
    assert cam.yaw == pytest.approx(10 * 0.003)
    c.handle_event({**pointer("move", 20, 10, button=0, buttons=()), "time_stamp": 2.2})  # released outside
    assert not c.rotating


def test_left_button_does_not_rotate():
    cam, c = make()
    assert not c.handle_event(pointer("down", 0, 0, button=1, buttons=(1,)))
    c.handle_event(pointer("move", 50, 50, button=1, buttons=(1,)))
    assert cam.yaw == 0.0 and cam.pitch == 0.0


def test_f_frames_the_focus_target():
    cam, c = make()
    box = wc.AABB(np.array([10.0, 0, -3]), np.array([12.0, 2, -1]))
    c.handle_event(key("f"))  # no target: nothing happens
    np.testing.assert_array_equal(cam.position, (0, 1, 5))
    c.focus_target = box
    c.handle_event(key("f"))
    np.testing.assert_allclose(cam.position, cam.focus_position(box))
    assert cam.yaw == 0.0


def test_ui_capture_is_respected_but_does_not_steal_a_drag():
    cam, c = make()
    c.ui_wants_mouse = True
    assert not c.handle_event(pointer("down", 0, 0))
    c.ui_wants_mouse = False
    c.handle_event(pointer("down", 0, 0))
    c.ui_wants_mouse = lambda: True  # the panel now wants the mouse, mid-drag
    c.handle_event(pointer("move", 20, 0))
    assert cam.yaw == pytest.approx(0.06), "a drag that started in the scene keeps going"
    c.handle_event(pointer("up", 20, 0))
    c.ui_wants_keyboard = True
    assert not c.handle_event(key("w"))
    assert not c.update(1.0)
    np.testing.assert_array_equal(cam.position, (0, 1, 5))


def test_odd_event_orders_leave_the_controller_consistent():
    cam, c = make()
    assert not c.handle_event(key("w", down=False))  # release without press
    assert not c.handle_event(pointer("up", 0, 0))  # release without press
    assert not c.handle_event({"event_type": "key_down", "key": "F13"})  # unknown key
    assert not c.handle_event({"event_type": "wheel", "dx": 0, "dy": 1})
    assert not c.handle_event("not an event")
    c.handle_event(pointer("down", 0, 0))
    c.handle_event(pointer("move", 10, 0, buttons=()))  # the release happened outside the canvas
    assert not c.rotating
    c.handle_event(key("w"))
    c.handle_event({"event_type": "blur"})  # focus lost while W is held
    assert not c.update(1.0)
    assert not c.update(0.0)
    with pytest.raises(ValueError, match="dt"):
        c.update(-1.0)


def test_bad_settings():
    cam = wc.Camera()
    with pytest.raises(ValueError, match="speed"):
        wc.CameraController(cam, speed=0)
    with pytest.raises(ValueError, match="sensitivity"):
        wc.CameraController(cam, sensitivity=-1)
    with pytest.raises(ValueError, match="sprint"):
        wc.CameraController(cam, sprint=0.5)
    with pytest.raises(TypeError, match="camera"):
        wc.CameraController("cam")
