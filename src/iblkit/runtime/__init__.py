"""Loading baked IBL products onto a GPU: a bindless-style registry, fallback, lifetimes."""

from iblkit.runtime.lighting import EnvironmentLighting, bake_from_folder, resolve_bake
from iblkit.runtime.registry import Handle, ResourceRegistry, StaleHandleError
from iblkit.runtime.upload import Uploaded, choose_format, upload_ktx2

__all__ = [
    "EnvironmentLighting",
    "Handle",
    "ResourceRegistry",
    "StaleHandleError",
    "Uploaded",
    "bake_from_folder",
    "choose_format",
    "resolve_bake",
    "upload_ktx2",
]
