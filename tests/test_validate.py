"""The shared validators in wgpu_csm._validate: ranges, messages, and the same behaviour as the copies they
replace (the renderer, cameras.py, batch.py and the CLI import these)."""

from __future__ import annotations

import numpy as np
import pytest

from wgpu_csm import _validate as v
from wgpu_csm import cameras as camsets

SIZES = [(1, 1), (8192, 8192), (0, 5), (5, 0), (8193, 5), (-1, 5), (2.0, 5), (True, 5), (np.int64(7), 3), ("6", 4)]
ACCUMULATIONS = [(1, 0), (1024, 5), (0, 0), (1025, 0), (2, -1), (1.0, 0), (True, 0), (2, True), (2, 2.0),
                 (np.int32(3), np.int64(4))]
COLOURS = [(1, 2, 3), (1, 2, 3, 1), (1, 2, 3, 4), (1, 2), (-1, 0, 0), (np.nan, 0, 0), "red", [[1, 2, 3]]]
COUNTS = [1, 5, np.int64(3), 0, -2, 1.0, True, "3", None]


def outcome(fn, *args):
    try:
        out = fn(*args)
    except Exception as exc:  # noqa: BLE001 - comparing the two implementations' behaviour exactly
        return type(exc), str(exc)
    return "ok", repr(out.tolist() if isinstance(out, np.ndarray) else out)


def test_check_size_limits_and_messages():
    assert v.check_size(np.int64(640), 480) == (640, 480)
    assert type(v.check_size(np.int64(640), 480)[0]) is int
    with pytest.raises(ValueError, match=r"width must be an integer in \[1, 8192\], got 0"):
        v.check_size(0, 10)
    with pytest.raises(ValueError, match=r"height must be an integer in \[1, 8192\], got 8193"):
        v.check_size(10, 8193)


def test_check_accumulation_check_rgb_check_count_messages():
    with pytest.raises(ValueError, match=r"accumulate must be an integer in \[1, 1024\], got 0"):
        v.check_accumulation(0, 0)
    with pytest.raises(ValueError, match="seed must be an integer >= 0, got -1"):
        v.check_accumulation(1, -1)
    # Sub-frame i of a seed is frame seed * accumulate + i of a 32-bit index: 2**53, 2**64 gave seed 0's image.
    v.check_accumulation(1, 2**32 - 1)
    v.check_accumulation(1024, 2**22 - 1)
    for accumulate, seed, top in ((1, 2**32, 2**32 - 1), (4, 2**53, 2**30 - 1), (1024, 2**22, 2**22 - 1)):
        with pytest.raises(ValueError, match=rf"seed must be an integer in \[0, {top}\] with accumulate={accumulate}"):
            v.check_accumulation(accumulate, seed)
    np.testing.assert_array_equal(v.check_rgb((0.1, 0.2, 0.3), "ambient"), [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"ambient must be 3 finite values in \[0, 1e\+06\] \(or 4, the 4th an alpha"):
        v.check_rgb((1, -1, 0), "ambient")
    with pytest.raises(ValueError, match=r"alpha in \[0, 1\]\), got \(1, 0, 0, 2\)"):  # was clamped to 1 in silence
        v.check_rgb((1, 0, 0, 2), "background")
    assert v.check_count(np.int64(4), "frames") == 4
    with pytest.raises(ValueError, match="frames must be an integer >= 1, got 0"):
        v.check_count(0, "frames")


def test_the_renderer_uses_the_shared_validators():
    from wgpu_csm import render_settings, renderer

    assert renderer.check_size is v.check_size and renderer.check_accumulation is v.check_accumulation
    assert render_settings.check_rgb is v.check_rgb  # the colour settings (background, ambient) are checked there


@pytest.mark.parametrize("args", SIZES)
def test_check_size_accepts_integers_in_range_and_names_the_bad_side(args):
    w, h = args
    ok = all(not isinstance(x, bool) and isinstance(x, (int, np.integer)) and 1 <= x <= 8192 for x in args)
    if ok:
        assert v.check_size(w, h) == (int(w), int(h))
    else:
        bad = "width" if not (not isinstance(w, bool) and isinstance(w, (int, np.integer)) and 1 <= w <= 8192) \
            else "height"
        with pytest.raises(ValueError, match=f"{bad} must be an integer in \\[1, 8192\\]"):
            v.check_size(w, h)


@pytest.mark.parametrize("value", COLOURS, ids=repr)
def test_check_rgb_names_the_colour(value):
    good = value in [(1, 2, 3), (1, 2, 3, 1), [[1, 2, 3]]]  # nested lists flatten to 3 values
    if good:
        assert v.check_rgb(value, "background").shape in ((3,), (4,))
    else:
        with pytest.raises(ValueError, match=r"background must be 3 finite values in \[0, 1e\+06\] \(or 4"):
            v.check_rgb(value, "background")


@pytest.mark.parametrize("n", COUNTS, ids=repr)
def test_camera_sets_use_check_count(n):
    expected = outcome(v.check_count, n)
    got = outcome(lambda k: len(camsets.orbit((0, 0, 0), 5.0, k)), n)
    assert got[0] == expected[0] and (got[0] == "ok" or got[1] == expected[1])
