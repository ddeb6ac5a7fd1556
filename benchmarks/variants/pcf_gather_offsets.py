"""PCF at the default radius 1: the four gathers at one UV with constant texel offsets (``sample_shadow_pcf_r1``, the
current code) against the general loop's four gathers at four UVs (``sample_shadow_pcf_loop``), which computes the
same sums in the same order (the images are the same bit for bit). ``ab_variants.py
benchmarks/variants/pcf_gather_offsets.py --configs still,pcf,pcf_redrawn --rounds 6 --frames 8``; measured the
other way round while it was a variant, the offsets took 0.98-0.99x (still camera) and 0.96-0.99x (1 mm) of the loop's
CPU time, then 0.89-1.01x (1 mm) and 0.87-1.00x (maps redrawn) in a second run; as this file (the loop against the
offsets), 0.96-1.06x (still), 0.96-1.03x (1 mm) and 1.01-1.11x (maps redrawn). A gain of a few per cent at most, each
run within the machine's noise, kept because it changes no pixel: the sampler's coordinate arithmetic shared
between the gathers."""

S = "wgsl/shadow.wgsl"
VARIANTS = {"offsets (current)": [],
            "loop at r = 1": [(S, "    if (PCF_RADIUS == 1) {\n        return sample_shadow_pcf_r1(p);",
                               "    if (false) {\n        return sample_shadow_pcf_r1(p);")]}
