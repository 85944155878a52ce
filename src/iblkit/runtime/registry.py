"""A bindless-style registry: fixed arrays of 2-D texture slots and cubemap slots.

Shaders address a registered texture by its slot index, the way a bindless renderer indexes
``textures[]`` and ``cubemaps[]``. A :class:`Handle` carries (kind, index, generation); every
unregister bumps the slot's generation, so a handle kept past its ``unregister`` is detected
(:class:`StaleHandleError`) instead of silently reading whatever reuses the slot.

Binding paths (docs/runtime.md):

- **individual bindings** (always available, the one used today): slot ``i`` of the 2-D array
  is binding ``texture_base + i`` and slot ``j`` of the cube array is binding ``cube_base + j``
  of one bind group; free slots hold a 1×1 placeholder. :meth:`ResourceRegistry.wgsl` emits the
  declarations and ``registry_sample_2d(index, ...)`` / ``registry_sample_cube(index, ...)``
  functions that switch on the index, so shaders index slots exactly as with binding arrays.
- **binding arrays** (``binding_array<texture_cube<f32>, N>`` as one bind-group entry) need the
  device feature "texture-binding-array" (not requested by GpuContext) and a binding that
  passes an array of views in one entry, which wgpu-py 0.32's ``create_bind_group`` cannot.
  :attr:`ResourceRegistry.binding_arrays_available` reports the device feature;
  :attr:`ResourceRegistry.binding_mode` is ``"individual"`` until both exist.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import wgpu

from iblkit.errors import GpuError, IblkitError

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

KINDS = ("texture", "cube")


class StaleHandleError(IblkitError):
    """A handle whose slot was unregistered (and maybe reused) since it was handed out."""


@dataclass(frozen=True)
class Handle:
    """A registered resource: its slot kind ("texture" or "cube"), index and generation."""

    kind: str
    index: int
    generation: int


class _SlotArray:
    def __init__(self, kind: str, count: int) -> None:
        self.kind = kind
        self.views: list[Any] = [None] * count
        self.generations = [0] * count
        # LIFO free list, lowest index on top: a freed slot is the next one reused
        self.free = list(range(count - 1, -1, -1))


class ResourceRegistry:
    """Slots for sampled textures, handed out by index; see the module docstring."""

    def __init__(self, ctx: GpuContext, texture_slots: int = 4, cube_slots: int = 8) -> None:
        if texture_slots < 1 or cube_slots < 1:
            raise GpuError("resource registry", "needs at least one slot of each kind")
        limit = ctx.limits.get("max-sampled-textures-per-shader-stage", 16)
        if texture_slots + cube_slots > limit:
            raise GpuError(
                "resource registry",
                f"{texture_slots + cube_slots} slots exceed the adapter's {limit} sampled "
                "textures per shader stage",
            )
        self._ctx = ctx
        self._arrays = {"texture": _SlotArray("texture", texture_slots),
                        "cube": _SlotArray("cube", cube_slots)}
        self.texture_base = 0
        self.cube_base = texture_slots
        #: whether the device could index binding arrays (see the module docstring)
        self.binding_arrays_available = "texture-binding-array" in getattr(
            ctx.device, "features", ())
        self.binding_mode = "individual"
        self._placeholders: dict[str, Any] = {}
        self._groups: dict[tuple, Any] = {}
        self._version = 0

    # -- slots --------------------------------------------------------------------------------

    @property
    def texture_slots(self) -> int:
        return len(self._arrays["texture"].views)

    @property
    def cube_slots(self) -> int:
        return len(self._arrays["cube"].views)

    def register_texture(self, view: Any) -> Handle:
        """Put a 2-D texture view into a free slot."""
        return self._register("texture", view)

    def register_cubemap(self, view: Any) -> Handle:
        """Put a cube texture view into a free slot."""
        return self._register("cube", view)

    def unregister(self, handle: Handle) -> None:
        """Free the handle's slot; the handle (and every copy of it) becomes stale."""
        arr = self._check(handle)
        arr.views[handle.index] = None
        arr.generations[handle.index] += 1
        arr.free.append(handle.index)
        self._changed()

    def view(self, handle: Handle) -> Any:
        """The view registered under ``handle``; StaleHandleError if it was unregistered."""
        return self._check(handle).views[handle.index]

    def is_valid(self, handle: Handle | None) -> bool:
        if handle is None:
            return False
        try:
            self._check(handle)
        except StaleHandleError:
            return False
        return True

    def in_use(self, kind: str) -> int:
        arr = self._arrays[kind]
        return len(arr.views) - len(arr.free)

    def _register(self, kind: str, view: Any) -> Handle:
        if view is None:
            raise GpuError("resource registry", f"cannot register an empty {kind} view")
        arr = self._arrays[kind]
        if not arr.free:
            raise GpuError("resource registry", f"all {len(arr.views)} {kind} slots are in use")
        index = arr.free.pop()
        arr.views[index] = view
        self._changed()
        return Handle(kind, index, arr.generations[index])

    def _check(self, handle: Handle) -> _SlotArray:
        arr = self._arrays.get(handle.kind)
        if arr is None or not 0 <= handle.index < len(arr.views):
            raise StaleHandleError(f"handle {handle}", "not a slot of this registry")
        if arr.generations[handle.index] != handle.generation or arr.views[handle.index] is None:
            raise StaleHandleError(
                f"handle {handle}",
                f"stale: slot {handle.index} is at generation {arr.generations[handle.index]}"
                + ("" if arr.views[handle.index] is not None else " and free"),
            )
        return arr

    def _changed(self) -> None:
        self._version += 1
        self._groups.clear()

    # -- binding ------------------------------------------------------------------------------

    def wgsl(self, group: int = 1) -> str:
        """WGSL declarations of every slot plus the index-addressed sampling functions."""
        lines = [f"// resource registry: {self.texture_slots} 2-D slots, {self.cube_slots} "
                 f"cube slots, group {group}"]
        for i in range(self.texture_slots):
            lines.append(f"@group({group}) @binding({self.texture_base + i}) "
                         f"var registry_tex_{i}: texture_2d<f32>;")
        for j in range(self.cube_slots):
            lines.append(f"@group({group}) @binding({self.cube_base + j}) "
                         f"var registry_cube_{j}: texture_cube<f32>;")
        lines += _switch_fn("registry_sample_2d", "uv: vec2<f32>", "uv", "registry_tex",
                            self.texture_slots)
        lines += _switch_fn("registry_sample_cube", "dir: vec3<f32>", "dir", "registry_cube",
                            self.cube_slots)
        return "\n".join(lines) + "\n"

    def bind_group(self, layout: Any, kinds: tuple[str, ...] = KINDS) -> Any:
        """A bind group of every slot of ``kinds`` for ``layout`` (free slots get
        placeholders); cached until the next register or unregister.

        An auto layout keeps only the bindings its shader uses: a shader that samples only
        cubes passes ``kinds=("cube",)``.
        """
        key = (id(layout), kinds)
        found = self._groups.get(key)
        if found is None:
            entries = []
            for kind in kinds:
                base = self.texture_base if kind == "texture" else self.cube_base
                for i, v in enumerate(self._arrays[kind].views):
                    entries.append({"binding": base + i,
                                    "resource": v if v is not None else self._placeholder(kind)})
            group = self._ctx.device.create_bind_group(layout=layout, entries=entries)
            found = self._groups[key] = (layout, group)  # the layout stays alive with its id
        return found[1]

    def _placeholder(self, kind: str) -> Any:
        if kind not in self._placeholders:
            tex = self._ctx.device.create_texture(
                label=f"registry-empty-{kind}", size=(1, 1, 6 if kind == "cube" else 1),
                format="rgba16float", usage=wgpu.TextureUsage.TEXTURE_BINDING,
            )
            dim = "cube" if kind == "cube" else "2d"
            self._placeholders[kind] = (tex, tex.create_view(dimension=dim))
        return self._placeholders[kind][1]

    def close(self) -> None:
        """Drop the bind groups and placeholders; registered views belong to their owners."""
        self._groups.clear()
        for tex, _ in self._placeholders.values():
            tex.destroy()
        self._placeholders.clear()


def _switch_fn(name: str, arg: str, arg_name: str, var: str, count: int) -> list[str]:
    out = [f"fn {name}(index: u32, s: sampler, {arg}, lod: f32) -> vec4<f32> {{",
           "    switch index {"]
    for i in range(count):
        head = f"case {i}u" if i < count - 1 else f"case {i}u, default"
        call = f"textureSampleLevel({var}_{i}, s, {arg_name}, lod)"
        out.append(f"        {head} {{ return {call}; }}")
    out += ["    }", "}"]
    return out

