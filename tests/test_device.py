"""Adapter choice: a missing driver is one clear error that says how to install one; choices by name work."""

import pytest

from wgpu_csm.gpu import device


def test_no_adapter_says_how_to_install_a_driver():
    with pytest.raises(device.NoAdapterError, match="mesa-vulkan-drivers"):
        device._choose([], None)


def test_unknown_adapter_choice_lists_what_is_there():
    with pytest.raises(device.NoAdapterError, match="Available"):
        device._choose(device._adapters(), "no-such-gpu-anywhere")


def test_cpu_choice_and_default_context():
    ctx = device.get_context()
    assert ctx.device is device.get_context().device, "one device per process, shared"
    adapters = device._adapters()
    if any(a.info.get("adapter_type") == "CPU" for a in adapters):
        assert device._choose(adapters, "cpu").info["adapter_type"] == "CPU"
    assert "Vulkan" in ctx.summary()


def test_bad_backend_setting(monkeypatch):
    monkeypatch.setenv("WGPU_CSM_BACKEND", "Glide")
    with pytest.raises(ValueError, match="WGPU_CSM_BACKEND"):
        device._configure_instance()
