"""Adapter choice: wgpu's own high-performance answer when it is a GPU, every adapter listed
only when a name must match or the answer is a CPU driver (through a stand-in for wgpu)."""

from __future__ import annotations

from typing import Any

import pytest

from iblkit.errors import GpuError
from iblkit.gpu import device


class FakeAdapter:
    def __init__(self, name: str, adapter_type: str, backend: str = "Vulkan") -> None:
        self.info = {"device": name, "vendor": "v", "backend_type": backend,
                     "adapter_type": adapter_type, "description": f"{name} driver",
                     "vendor_id": 1, "device_id": 2}
        self.features = {"timestamp-query", "shader-f16", "shader-f64"}
        self.limits = {"max-buffer-size": 1 << 30, "max-compute-workgroups-per-dimension": 65535}
        self.requested_features: list[str] | None = None

    def request_device_sync(self, *, label: str, required_features: list[str],
                            required_limits: dict[str, int]) -> Any:
        self.requested_features = list(required_features)
        return type("FakeDevice", (), {"queue": object(), "limits": dict(self.limits)})()


class FakeGpu:
    """Counts how often each wgpu entry point is called."""

    def __init__(self, answer: FakeAdapter | Exception, listed: list[FakeAdapter]) -> None:
        self.answer, self.listed = answer, listed
        self.requests = self.enumerations = 0

    def request_adapter_sync(self, *, power_preference: str) -> FakeAdapter:
        assert power_preference == "high-performance"
        self.requests += 1
        if isinstance(self.answer, Exception):
            raise self.answer
        return self.answer

    def enumerate_adapters_sync(self) -> list[FakeAdapter]:
        self.enumerations += 1
        return list(self.listed)


@pytest.fixture
def fake(monkeypatch):
    def install(answer: FakeAdapter | Exception, listed: list[FakeAdapter]) -> FakeGpu:
        gpu = FakeGpu(answer, listed)
        monkeypatch.setattr(device, "_wgpu", lambda spec, listing, times: gpu)
        return gpu
    return install


def test_a_gpu_answer_is_taken_without_listing_every_adapter(fake):
    nvidia = FakeAdapter("NVIDIA H200", "DiscreteGPU")
    gpu = fake(nvidia, [FakeAdapter("llvmpipe", "CPU"), nvidia])
    ctx = device.GpuContext(None)
    assert (gpu.requests, gpu.enumerations) == (1, 0)
    assert ctx.adapter is nvidia and ctx.chosen_by == "requested"
    assert ctx.info.name == "NVIDIA H200" and ctx.info.adapter_type == "DiscreteGPU"
    assert "instance_adapters" in ctx.open_ms and "device" in ctx.open_ms


def test_a_cpu_answer_is_checked_against_every_adapter(fake):
    lavapipe, gpu_adapter = FakeAdapter("llvmpipe", "CPU"), FakeAdapter("Radeon", "IntegratedGPU")
    gpu = fake(lavapipe, [lavapipe, gpu_adapter])
    ctx = device.GpuContext(None)
    assert (gpu.requests, gpu.enumerations) == (1, 1)
    assert ctx.adapter is gpu_adapter and ctx.chosen_by == "enumerated"


def test_the_import_time_is_the_first_calls(monkeypatch):
    """A listing after a request finds wgpu imported: the opening keeps the first figure."""
    times = {"wgpu_import": 123.0}
    device._wgpu(None, False, times)
    assert times["wgpu_import"] == 123.0
    fresh: dict[str, float] = {}
    device._wgpu(None, False, fresh)
    assert fresh["wgpu_import"] >= 0


def test_a_cpu_only_machine_still_gets_its_cpu_driver(fake):
    lavapipe = FakeAdapter("llvmpipe", "CPU")
    gpu = fake(lavapipe, [lavapipe])
    assert device.GpuContext(None).info.adapter_type == "CPU"
    assert gpu.enumerations == 1


@pytest.mark.parametrize("answer", [FakeAdapter("GL thing", "DiscreteGPU", backend="OpenGL"),
                                    FakeAdapter("odd", "Unknown")])
def test_an_answer_pick_would_not_trust_is_checked(fake, answer):
    vulkan = FakeAdapter("Vulkan GPU", "DiscreteGPU")
    gpu = fake(answer, [answer, vulkan])
    assert device.GpuContext(None).adapter is vulkan and gpu.enumerations == 1


def test_a_name_is_matched_over_every_adapter_and_never_requested(fake):
    a, b = FakeAdapter("NVIDIA H100", "DiscreteGPU"), FakeAdapter("AMD MI300", "DiscreteGPU")
    gpu = fake(a, [a, b])
    assert device.GpuContext("mi300").adapter is b
    assert (gpu.requests, gpu.enumerations) == (0, 1)
    with pytest.raises(GpuError, match="no adapter matches"):
        device.GpuContext("no-such-gpu")


def test_no_answer_falls_to_the_listing_and_its_error(fake):
    gpu = fake(RuntimeError("Request adapter failed"), [])
    with pytest.raises(GpuError, match="no GPU adapter found"):
        device.GpuContext(None)
    assert gpu.enumerations == 1


def test_the_device_asks_only_for_features_iblkit_uses(fake):
    nvidia = FakeAdapter("NVIDIA H200", "DiscreteGPU")
    fake(nvidia, [nvidia])
    ctx = device.GpuContext(None)
    # shader-f64: available, unused (shader-f16: the BC5/BC4 search)
    assert nvidia.requested_features == ["shader-f16", "timestamp-query"]
    assert ctx.features == {"shader-f16", "timestamp-query"}
