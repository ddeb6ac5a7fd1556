"""PCSS's parts, each cut to one tap (``ab_variants.py benchmarks/variants/pcss_parts.py --configs pcss,pcf``): the
25-tap filter, the 16-tap blocker search, both. Measured (Mesa 22.3.6, 2 cores, 3 rounds x 8 frames, CPU ms; PCF
85 in the same run): PCSS 138, without the filter 126, without the search 105, without both 93. So a blocker tap
costs ~2 ms of CPU a frame and a filter tap ~0.5 ms: the 16 blocker taps run at every pixel, the filter's loop
only in the blocks where some pixel has a penumbra (~10 % here: without the early returns before it, the frame was
1.62-1.67x; docs/design.md). Not the taps' memory locality: the search's radius forced to 2 texels changed the frame
by 3-4 %, the filter's forced to 1 texel and one search rotation for every pixel (instead of one per pixel) by at
most 3 %. With the search shared by each 2 x 2 pixel quad at 4 taps a pixel (an intermediate form, before every
pixel took the innermost ring itself; 5 rounds x 8 frames, CPU time): the filter cut to one tap 0.90-0.96x, the
search cut to one tap 0.92-1.04x, both 0.82-0.96x."""

S = "wgsl/shadow.wgsl"
FILTER = """    for (var i = 0u; i < n; i++) {
        sum += shadow_tap(p, frame, disk_offset(poisson[POISSON_FILTER_BASE + i], axes));
    }"""
SEARCH = """        acc = pcss_blocker_core(p, frame, own_axes);
        if (PCSS_QUAD_SHARED) {
            acc += pcss_blocker_share(p, frame, share_axes, q);
        } else {"""
ONE_BLOCKER_TAP = """        let one = disk_offset(vec2f(0.1, 0.2), own_axes);
        acc = blocker_tap(vec2f(0.0), p, frame, one);
        if (false) {
        } else if (false) {"""

VARIANTS = {
    "current": [],
    "filter: 1 tap": [(S, FILTER, FILTER.replace("i < n;", "i < 1u;"))],
    "search: 1 tap": [(S, SEARCH, ONE_BLOCKER_TAP)],
    "both: 1 tap": [(S, FILTER, FILTER.replace("i < n;", "i < 1u;")), (S, SEARCH, ONE_BLOCKER_TAP)],
}
