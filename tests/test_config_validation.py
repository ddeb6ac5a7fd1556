"""ShadowConfig integer fields given inf or NaN: a ValueError naming the field (was an OverflowError)."""

from __future__ import annotations

import numpy as np
import pytest

import wgpu_csm as wc

NAN, INF = float("nan"), float("inf")


# ---- shadow config --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["cascade_count", "pcf_radius", "contact_steps", "resolution"])
@pytest.mark.parametrize("value", [INF, -INF, NAN, np.float32("inf"), 1e300])
def test_shadow_config_integer_fields_reject_non_finite(field, value):
    # int(inf) is an OverflowError and int(nan) a ValueError that names nothing: both must name the field.
    with pytest.raises(ValueError, match=field):
        wc.ShadowConfig(**{field: value})
    cfg = wc.ShadowConfig()
    with pytest.raises(ValueError, match=field):
        setattr(cfg, field, value)
