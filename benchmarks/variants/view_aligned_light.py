"""The light's rotation about its own axis turned so that the shadow maps' rows follow the screen's rows (the camera's
right vector projected into light space along +x), or their columns (+90 degrees: the same boxes, rows across the
screen): does the order in which lavapipe's pixels read the maps' memory matter? A little, and the current basis is
already between the two: ``ab_variants.py benchmarks/variants/view_aligned_light.py --configs still,pcf_redrawn
--rounds 4 --frames 8`` measured rows along the screen 0.94-1.03x (still camera) and 0.99-1.05x (maps redrawn) of the
current wall time, columns 0.99-1.07x and 1.03-1.09x. Not adopted: within the machine's noise of the current one, and
the basis would turn with the camera (every map redrawn, and its texels turning, at each turn of the view). For
scale: the same still view with maps of 512 instead of 2048 texels took ~8 ms less of the GPU's time (memory
traffic), the layout at most ~3 ms."""

P = "wgpu_csm/shadow.py"
OLD = "    rot = light_rotation(light_dir)  # light view rotation rows\n"


def turned(extra: float):
    return [(P, OLD, OLD + f"""    _cr = rot @ camera.right()
    _a = math.atan2(_cr[1], _cr[0]) + {extra!r}
    rot = np.array([[math.cos(_a), math.sin(_a), 0.0], [-math.sin(_a), math.cos(_a), 0.0], [0.0, 0.0, 1.0]]) @ rot
""")]


VARIANTS = {"current": [], "rows along the screen": turned(0.0), "columns along the screen": turned(1.5707963267948966)}
