"""GPU access: adapter choice, device features and limits, WGSL kernels and timing."""

from iblkit.gpu.device import (
    OPTIONAL_FEATURES,
    AdapterInfo,
    GpuContext,
    get_context,
    list_adapters,
)
from iblkit.gpu.kernels import PassTimer, shader_source, split_workgroups

__all__ = [
    "OPTIONAL_FEATURES",
    "AdapterInfo",
    "GpuContext",
    "PassTimer",
    "get_context",
    "list_adapters",
    "shader_source",
    "split_workgroups",
]
