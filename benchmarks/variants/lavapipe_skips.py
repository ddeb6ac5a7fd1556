"""What lavapipe skips (docs/design.md, "Pipeline specialisation"): a block of 24 sin/cos added to the forward
shader behind an `if` no pixel takes, in a loop that runs zero times for every pixel, and in one that runs once.
Run on the shadow-free frame: ``ab_variants.py benchmarks/variants/lavapipe_skips.py --configs off``.
Measured (Mesa 22.3.6, 2 cores): each of the first two added about as much as the block itself (+22-24 ms on a
22-34 ms frame), the one-trip loop twice that (2.41-2.49x wall on a 34 ms frame, 3.0x on a 22 ms one): a skipped
branch still runs its arithmetic, and a loop's body runs once more than its longest-running pixel needs."""

F = "wgsl/forward.wgsl"
ANCHOR = "    var mapped = tone_map(hdr * frame.camera_pos_exposure.w, TONEMAP);"
HEAVY = "acc = sin(acc * 1.1 + 0.3) * 1.7 + cos(acc); " * 24


def _after_tone_map(body: str) -> tuple[str, str, str]:
    return (F, ANCHOR, ANCHOR + "\n    var acc = in.view_depth;\n" + body + "\n    mapped += vec3f(acc * 1e-30);")


VARIANTS = {
    "current": [],
    "if never taken": [_after_tone_map("    if (in.view_depth < -5.0) { " + HEAVY + " }")],
    "loop, zero trips": [_after_tone_map("    let trips = select(0u, 1u, in.view_depth < -5.0);\n"
                                         "    for (var k = 0u; k < trips; k++) { " + HEAVY + " }")],
    "loop, one trip": [_after_tone_map("    let trips = select(0u, 1u, in.view_depth > -5.0);\n"
                                       "    for (var k = 0u; k < trips; k++) { " + HEAVY + " }")],
}
