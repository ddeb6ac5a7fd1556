"""CameraController driven by synthetic rendercanvas events; camera state checked exactly.

Fly mode (keys, right-drag look), orbit controls (left-drag orbit, middle / Shift+left pan, wheel zoom to the
cursor), F framing into the free part of the view, and key holds integrated from event time stamps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc


def key(k, down=True, mods=(), t=None):
    e = {"event_type": "key_down" if down else "key_up", "key": k, "modifiers": tuple(mods)}
    if t is not None:
        e["time_stamp"] = t
    return e


def pointer(kind, x, y, button=2, buttons=(2,), mods=()):
    return {"event_type": f"pointer_{kind}", "x": x, "y": y, "button": button, "buttons": buttons,
            "modifiers": tuple(mods)}


class Clock:
    def __init__(self, t=0.0):
        self.t = t

    def __call__(self):
        return self.t


def make(clock=None, **kw):
    """A camera and its controller on ``clock`` (default a clock stopped at 0: fixed-step time then starts at 0, so
    the rounding of t + dt does not grow with the machine's uptime, as on time.perf_counter)."""
    cam = wc.Camera(position=(0, 1, 5), yaw=0.0, pitch=0.0, aspect=2.0)
    return cam, wc.CameraController(cam, clock=Clock(0.0) if clock is None else clock, **kw)


def pixel(cam, point, viewport):
    """Where ``point`` lands in a (w, h) view, in pixels, y down."""
    clip = cam.view_projection @ np.append(np.asarray(point, float), 1.0)
    ndc = clip[:3] / clip[3]
    return np.array([(ndc[0] + 1) / 2 * viewport[0], (1 - ndc[1]) / 2 * viewport[1]])


# ---- fly mode, fixed steps (update(dt)) ---------------------------------------------------------------------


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


def test_space_ctrl_q_e_move_along_world_y_and_w_flies_with_pitch():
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
    c.handle_event(key("q"))  # Ctrl+W closes a browser tab: Q and E are down and up too
    c.update(0.2)
    c.handle_event(key("q", down=False))
    c.handle_event(key("e"))
    c.update(0.4)
    c.handle_event(key("e", down=False))
    np.testing.assert_allclose(cam.position, (0, 6, 5), atol=1e-12)
    c.handle_event(key("w"))
    c.update(1.0)
    np.testing.assert_allclose(cam.position, np.array([0, 6, 5]) + 5 * cam.forward(), atol=1e-12)


def test_frame_rate_independent():
    # On time.perf_counter (uptime ~3e4 s) the 60 steps' rounding reached 1.02e-9 m and failed this bound in a CI
    # run; make() now starts every controller's time at 0.
    cam_a, a = make()
    cam_b, b = make()
    a.handle_event(key("w"))
    b.handle_event(key("w"))
    a.update(1.0)
    for _ in range(60):
        b.update(1.0 / 60.0)
    np.testing.assert_allclose(cam_a.position, cam_b.position, atol=1e-9)


# ---- key holds on the event clock (update() with no dt) -----------------------------------------------------


def test_a_tap_between_two_updates_moves_by_the_time_it_was_held():
    clock = Clock(10.0)
    cam, c = make(clock)
    assert not c.update()
    c.handle_event(key("w", t=10.02))  # a 60 ms tap, both events delivered before the next frame
    c.handle_event(key("w", down=False, t=10.08))
    assert c.is_moving, "a release not integrated yet still needs a frame"
    clock.t = 10.1
    assert c.update()
    np.testing.assert_allclose(cam.position, (0, 1, 5 - 5.0 * 0.06), atol=1e-12)
    assert not c.is_moving
    clock.t = 11.0
    assert not c.update(), "nothing more once it is integrated"


def test_the_first_update_after_a_press_is_not_lost_and_slow_frames_are_not_capped():
    clock = Clock(0.0)
    cam, c = make(clock)
    c.handle_event(key("w", t=0.0))
    clock.t = 0.4  # a 2.5 fps frame
    c.update()
    np.testing.assert_allclose(cam.position[2], 5 - 2.0, atol=1e-12)
    clock.t = 1.9  # and a 1.5 s stall: wall time still rules
    c.update()
    np.testing.assert_allclose(cam.position[2], 5 - 9.5, atol=1e-12)
    c.handle_event(key("w", down=False, t=2.0))
    clock.t = 2.0
    c.update()
    np.testing.assert_allclose(cam.position[2], 5 - 10.0, atol=1e-12)


def test_a_browser_clock_keeps_hold_lengths_exact():
    clock = Clock(100.0)
    cam, c = make(clock)
    epoch = 1.7e9  # the browser's time stamps are in another epoch
    clock.t = 100.05
    c.handle_event(key("w", t=epoch + 0.0))  # delivered 50 ms after it happened
    clock.t = 100.3
    c.handle_event(key("w", down=False, t=epoch + 0.25))
    clock.t = 100.35
    c.update()
    np.testing.assert_allclose(np.linalg.norm(cam.position - (0, 1, 5)), 5.0 * 0.25, atol=1e-9)


def test_a_release_delivered_after_the_frame_that_passed_it_is_clamped():
    clock = Clock(0.0)
    cam, c = make(clock)
    c.handle_event(key("w", t=0.0))
    clock.t = 0.5
    c.update()  # W is still down as far as the controller knows
    c.handle_event(key("w", down=False, t=0.3))  # it was released at 0.3; the camera moved 2.5 m already
    clock.t = 0.6
    c.update()
    np.testing.assert_allclose(cam.position[2], 5 - 2.5, atol=1e-12)
    assert not c.is_moving


def test_keys_pressed_at_different_times_are_integrated_piecewise():
    f, r = np.array([0, 0, -1.0]), np.array([1.0, 0, 0])
    diag = (f + r) / math.sqrt(2)
    expected = 5 * 0.5 * f + 5 * 0.25 * diag + 15 * 0.25 * diag + 15 * 0.25 * f
    events = [("w", True, 0.0), ("d", True, 0.5), ("Shift", True, 0.75), ("d", False, 1.0), ("w", False, 1.25),
              ("Shift", False, 1.25)]
    # Delivered as they happen, or all at once a second late (a busy kernel): the same motion.
    for delay in (0.0, None):
        clock = Clock(0.0)
        cam, c = make(clock)
        for k, down, t in events:
            clock.t = t if delay is not None else 1.3
            c.handle_event(key(k, down, t=t))
        clock.t = 2.0
        c.update()
        np.testing.assert_allclose(cam.position - (0, 1, 5), expected, atol=1e-12)


def test_auto_repeat_and_blur():
    clock = Clock(0.0)
    cam, c = make(clock)
    c.handle_event(key("w", t=0.0))
    clock.t = 0.3
    c.handle_event(key("w", t=0.3))  # auto-repeat: still one hold
    clock.t = 0.4
    c.handle_event({"event_type": "blur", "time_stamp": 0.4})  # focus lost: no key-up will come
    clock.t = 5.0
    c.update()
    np.testing.assert_allclose(cam.position[2], 5 - 2.0, atol=1e-12)
    assert not c.is_moving


# ---- look, orbit, pan, zoom ------------------------------------------------------------------------------------


def test_right_drag_looks_with_sensitivity_and_clamps_pitch():
    captured = []
    cam, c = make(capture_cursor=captured.append)
    assert c.handle_event(pointer("down", 100, 100))
    assert c.rotating and c.dragging == "look" and captured == [True]
    c.handle_event(pointer("move", 110, 95))
    assert cam.yaw == pytest.approx(10 * 0.003)
    assert cam.pitch == pytest.approx(5 * 0.003)
    np.testing.assert_array_equal(cam.position, (0, 1, 5))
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


def test_left_drag_orbits_round_the_pivot():
    cam, c = make()
    vp = (800.0, 400.0)
    c.viewport = vp
    c.set_pivot((0, 1, 0))
    pivot = c.pivot.copy()
    before = pixel(cam, pivot, vp)
    c.handle_event(pointer("down", 400, 200, button=1, buttons=(1,)))
    assert c.dragging == "orbit" and not c.rotating
    c.handle_event(pointer("move", 500, 250, button=0, buttons=(1,)))
    assert cam.yaw == pytest.approx(100 * 0.003)
    assert cam.pitch == pytest.approx(-50 * 0.003)
    np.testing.assert_allclose(c.pivot, pivot, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cam.position - pivot), 5.0, atol=1e-12)
    np.testing.assert_allclose(pixel(cam, pivot, vp), before, atol=1e-9)  # still under the same pixel
    c.handle_event(pointer("move", 500, -1e6, button=0, buttons=(1,)))
    assert cam.pitch == pytest.approx(math.radians(89)), "pitch clamps while orbiting too"
    np.testing.assert_allclose(np.linalg.norm(cam.position - pivot), 5.0, atol=1e-9)
    c.handle_event(pointer("up", 500, 0, button=1, buttons=()))
    assert c.dragging is None


def test_a_move_the_camera_refuses_leaves_everything_as_it_was():
    """A move the camera refused (a NaN yaw) stayed the drag's last point: the next ordinary move then turned the
    camera by -3e197 rad (found by an outside check). A refused or non-finite event now changes nothing (a jump from
    1e308 to -1e308 px is an infinite turn), a huge but finite one turns the yaw within [-pi, pi]; a huge wheel
    scroll is clamped (2 ** (1e6 / 500) overflowed); orbit() names a non-finite angle; a resize to an infinite
    width is not stored."""
    cam, c = make()
    c.viewport = (800.0, 400.0)
    c.handle_event(pointer("down", 1e308, 0, button=1, buttons=(1,)))
    state = (cam.position.copy(), cam.yaw, cam.pitch)
    assert not c.handle_event(pointer("move", -1e308, 0, button=0, buttons=(1,)))
    assert not c.handle_event(pointer("move", float("nan"), 0, button=0, buttons=(1,)))
    assert np.array_equal(cam.position, state[0]) and (cam.yaw, cam.pitch) == state[1:]
    assert c.handle_event(pointer("move", 1e308 - 1e292, 0, button=0, buttons=(1,)))  # finite: a turn, wrapped
    assert -math.pi <= cam.yaw <= math.pi and np.all(np.isfinite(cam.position))
    yaw = cam.yaw
    assert c.handle_event(pointer("move", 1e308 - 1e292, 10, button=0, buttons=(1,)))
    assert cam.yaw == yaw and cam.pitch == pytest.approx(state[2] - 10 * 0.003)  # from the last accepted point
    c.handle_event(pointer("up", 1, 0, button=1, buttons=()))
    for dy in (1e6, -1e6, float("inf")):
        c.handle_event({"event_type": "wheel", "dy": dy, "x": 400, "y": 200})
        assert np.all(np.isfinite(cam.position)) and np.all(np.abs(cam.position) <= 1e15)
    with pytest.raises(ValueError, match="d_yaw must be a finite number"):
        c.orbit(float("inf"), 0.0)
    c.handle_event({"event_type": "resize", "width": float("inf"), "height": 100})
    assert c.viewport == (800.0, 400.0)


@pytest.mark.parametrize("how", ["middle", "shift-left"])
def test_pan_keeps_the_pivot_depth_under_the_cursor(how):
    cam, c = make()
    vp = (800.0, 400.0)
    c.viewport = vp
    c.set_pivot((0.5, 1.5, 0))
    point = c.pivot.copy()  # a scene point at the pivot's depth
    start = pixel(cam, point, vp)
    down = pointer("down", 300, 100, button=3, buttons=(3,)) if how == "middle" else \
        pointer("down", 300, 100, button=1, buttons=(1,), mods=("Shift",))
    c.handle_event(down)
    assert c.dragging == "pan"
    b = down["button"]
    c.handle_event(pointer("move", 340, 70, button=0, buttons=(b,)))
    np.testing.assert_allclose(pixel(cam, point, vp), start + (40, -30), atol=1e-9)
    assert cam.yaw == 0.0 and cam.pitch == 0.0
    np.testing.assert_allclose(pixel(cam, c.pivot, vp), pixel(cam, point, vp) - (40, -30), atol=1e-9)


def test_wheel_zooms_toward_the_cursor():
    cam, c = make()
    vp = (800.0, 400.0)
    c.viewport = vp
    c.set_pivot((0, 1, 0))  # 5 m ahead
    cursor = (600.0, 100.0)
    # The scene point under the cursor at the pivot's depth:
    tan_v = math.tan(cam.fov / 2)
    nx, ny = 2 * cursor[0] / vp[0] - 1, 1 - 2 * cursor[1] / vp[1]
    point = cam.position + 5.0 * (cam.forward() + nx * tan_v * cam.aspect * cam.right() + ny * tan_v * cam.up())
    before = np.linalg.norm(point - cam.position)
    assert c.handle_event({"event_type": "wheel", "dx": 0, "dy": -250, "x": cursor[0], "y": cursor[1],
                           "modifiers": ()})
    factor = 2 ** (-250 / 500)
    np.testing.assert_allclose(np.linalg.norm(point - cam.position), before * factor, atol=1e-12)
    np.testing.assert_allclose(pixel(cam, point, vp), cursor, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(c.pivot - cam.position), 5.0 * factor, atol=1e-12)
    c.ui_wants_mouse = True
    assert not c.handle_event({"event_type": "wheel", "dx": 0, "dy": 100, "x": 1, "y": 1, "modifiers": ()})


def test_one_drag_at_a_time_so_fly_and_orbit_never_conflict():
    cam, c = make()
    c.viewport = (800.0, 400.0)
    c.handle_event(pointer("down", 0, 0, button=1, buttons=(1,)))
    assert not c.handle_event(pointer("down", 0, 0, button=2, buttons=(1, 2)))  # right while orbiting: ignored
    assert c.dragging == "orbit"
    c.handle_event(pointer("up", 0, 0, button=2, buttons=(1,)))
    assert c.dragging == "orbit", "releasing the other button does not end the orbit"
    c.handle_event(key("w"))  # flying while orbiting moves the camera and the pivot together
    pivot_local = c.pivot - cam.position
    c.update(1.0)
    np.testing.assert_allclose(c.pivot - cam.position, pivot_local, atol=1e-12)
    c.handle_event(pointer("up", 0, 0, button=1, buttons=()))
    assert c.dragging is None


# ---- framing ---------------------------------------------------------------------------------------------------


def test_f_frames_the_focus_target_into_the_free_region():
    cam, c = make()
    box = wc.AABB(np.array([10.0, 0, -3]), np.array([12.0, 2, -1]))
    c.handle_event(key("f"))  # no target: nothing happens
    np.testing.assert_array_equal(cam.position, (0, 1, 5))
    vp = (1280.0, 720.0)
    region = (430.0, 0.0, 1280.0, 720.0)  # a panel covers the left 430 px
    c.viewport, c.focus_target, c.free_region = vp, box, (lambda: region)
    cam.yaw, cam.pitch = math.radians(-30), math.radians(-20)
    c.handle_event(key("f"))
    assert cam.yaw == pytest.approx(math.radians(-30)) and cam.pitch == pytest.approx(math.radians(-20))
    px = np.array([pixel(cam, p, vp) for p in box.corners()])
    # 6 % of the region is left free on each side; the binding axis touches those margins exactly.
    mx, my = 0.06 * (region[2] - region[0]), 0.06 * vp[1]
    left, right = px[:, 0].min() - (region[0] + mx), (region[2] - mx) - px[:, 0].max()
    top, bottom = px[:, 1].min() - my, (vp[1] - my) - px[:, 1].max()
    assert min(left, right, top, bottom) > -1e-6, "every corner is inside the free region"
    assert (abs(left) < 1e-6 and abs(right) < 1e-6) or (abs(top) < 1e-6 and abs(bottom) < 1e-6)
    np.testing.assert_allclose(c.pivot, box.center, atol=1e-9)


def test_a_wide_box_fills_the_width_and_a_tall_one_the_height():
    cam = wc.Camera(yaw=0.0, pitch=math.radians(-10), aspect=16 / 9)
    for lo, hi, axis, extent in (((-4.0, 0, -0.5), (4.0, 2, 0.5), 0, 1600), ((-0.3, 0, -0.3), (0.3, 4, 0.3), 1, 900)):
        box = wc.AABB(np.array(lo), np.array(hi))
        cam.position = wc.fit_box(cam, box, margin=0.0)
        px = np.array([pixel(cam, p, (1600, 900)) for p in box.corners()])
        assert px[:, axis].min() == pytest.approx(0, abs=1e-6) and px[:, axis].max() == pytest.approx(extent)
        other = 1 - axis
        assert px[:, other].min() > 0 and px[:, other].max() < (900, 1600)[other], "inside on the other axis"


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
    assert not c.handle_event({"event_type": "wheel", "dx": 0, "dy": 0})
    assert not c.handle_event("not an event")
    c.handle_event(pointer("down", 0, 0))
    c.handle_event(pointer("move", 10, 0, buttons=()))  # the release happened outside the canvas
    assert not c.rotating
    assert not c.update(0.0)
    with pytest.raises(ValueError, match="dt"):
        c.update(-1.0)
    c.handle_event({"event_type": "resize", "width": 640, "height": 360})
    assert c.viewport == (640.0, 360.0)


def test_bad_settings():
    cam = wc.Camera()
    with pytest.raises(ValueError, match="speed"):
        wc.CameraController(cam, speed=0)
    with pytest.raises(ValueError, match="sensitivity"):
        wc.CameraController(cam, sensitivity=-1)
    with pytest.raises(ValueError, match="sprint"):
        wc.CameraController(cam, sprint=0.5)
    with pytest.raises(ValueError, match="zoom_rate"):
        wc.CameraController(cam, zoom_rate=0)
    with pytest.raises(TypeError, match="camera"):
        wc.CameraController("cam")
    c = wc.CameraController(cam)
    with pytest.raises(ValueError, match="pivot"):
        c.set_pivot(cam.position - cam.forward())  # behind the camera
    with pytest.raises(ValueError, match="factor"):
        c.zoom(0.0)


def test_sun_angles_invert_sun_direction():
    for az, el in ((0.3, 0.5), (-2.0, 0.1), (3.0, 1.2), (1.0, -0.4)):
        got = wc.light.sun_angles(wc.sun_direction(az, el))
        assert got == pytest.approx((az, el), abs=1e-12)
    assert wc.light.sun_angles((0, -1, 0)) == pytest.approx((0.0, math.pi / 2))
    with pytest.raises(ValueError, match="direction"):
        wc.light.sun_angles((0, 0, 0))
