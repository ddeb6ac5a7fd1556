"""ShadowConfig: validated on construction and on assignment; errors name the field and the valid range."""

import pytest

import wgpu_csm as wc

BAD = [
    ("cascade_count", 0, r"\[1, 4\]"),
    ("cascade_count", 5, r"\[1, 4\]"),
    ("cascade_count", 2.5, "integer"),
    ("cascade_count", True, "cascade_count"),
    ("split_lambda", -0.1, r"\[0.0, 1.0\]"),
    ("split_lambda", 1.5, r"\[0.0, 1.0\]"),
    ("split_lambda", float("nan"), "split_lambda"),
    ("max_distance", 0.0, r"\(0.0"),
    ("max_distance", -5.0, "max_distance"),
    ("max_distance", float("inf"), "max_distance"),
    ("resolution", 1000, "power of two"),
    ("resolution", 256, r"\[512, 4096\]"),
    ("resolution", 8192, r"\[512, 4096\]"),
    ("resolution", 2048.0, "power of two"),
    ("pcf_radius", -1, r"\[0, 5\]"),
    ("pcf_radius", 6, r"\[0, 5\]"),
    ("shadow_mode", "soft", "'hard', 'pcf', 'pcss'"),
    ("shadow_mode", 1, "shadow_mode"),
    ("slope_bias", -1.0, r"\[0.0, 10.0\]"),
    ("slope_bias", 11.0, r"\[0.0, 10.0\]"),
    ("normal_offset", -0.5, r"\[0.0, 5.0\]"),
    ("normal_offset", 6.0, r"\[0.0, 5.0\]"),
    ("blend_width", 0.6, r"\[0.0, 0.5\]"),
    ("distance_fade_width", 1.5, r"\[0.0, 1.0\]"),
    ("light_angular_diameter", 0.0, r"\(0.0, 0.2\]"),
    ("light_angular_diameter", 0.5, r"\(0.0, 0.2\]"),
    ("pcss_quality", "ultra", "'low', 'medium', 'high'"),
    ("fit", "loose", "'tight', 'stable'"),
    ("clip_to_scene", "yes", "True or False"),
    ("caster_cull", "back", "'auto', 'none', 'material'"),
    ("split_lambda", "0.5", "split_lambda"),
]


@pytest.mark.parametrize(("field", "value", "message"), BAD)
def test_bad_values_raise_naming_field_and_range(field, value, message):
    with pytest.raises(ValueError, match=field):
        wc.ShadowConfig(**{field: value})
    cfg = wc.ShadowConfig()
    before = getattr(cfg, field)
    with pytest.raises(ValueError, match=message):
        setattr(cfg, field, value)
    assert getattr(cfg, field) == before, "a rejected assignment must leave the config unchanged"


def test_defaults_follow_the_reference_except_the_normal_offset():
    cfg = wc.ShadowConfig()
    assert (cfg.cascade_count, cfg.split_lambda, cfg.resolution, cfg.pcf_radius) == (4, 0.75, 2048, 1)
    assert cfg.shadow_mode is wc.ShadowMode.PCF and cfg.pcss_quality is wc.PcssQuality.MEDIUM
    assert (cfg.slope_bias, cfg.normal_offset, cfg.blend_width, cfg.distance_fade_width) == (1.5, 0.5, 0.1, 0.1)
    assert cfg.light_angular_diameter == 0.00925
    assert cfg.max_distance is None
    assert cfg.pcss_samples == (16, 25)


def test_strings_and_enums_both_work():
    cfg = wc.ShadowConfig(shadow_mode="hard", pcss_quality=wc.PcssQuality.HIGH, fit="stable")
    assert cfg.shadow_mode is wc.ShadowMode.HARD and cfg.shadow_mode == "hard"
    assert cfg.pcss_samples == (32, 49)
    cfg.shadow_mode = wc.ShadowMode.PCSS
    assert cfg.shadow_mode == "pcss"


def test_unknown_field_is_an_error():
    cfg = wc.ShadowConfig()
    with pytest.raises(AttributeError, match="cascade_count"):
        cfg.cascade_cnt = 3
    with pytest.raises(TypeError):
        wc.ShadowConfig(cascades=3)


def test_replace_validates():
    cfg = wc.ShadowConfig(cascade_count=2)
    assert cfg.replace(pcf_radius=3).cascade_count == 2
    with pytest.raises(ValueError, match="pcf_radius"):
        cfg.replace(pcf_radius=9)
