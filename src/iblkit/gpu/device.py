"""Adapter selection and the device every kernel runs on.

iblkit never falls back silently: the chosen adapter is recorded in every report and manifest,
and an adapter request that matches nothing is an error, not a quiet switch to another one.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from concurrent.futures import Future
from dataclasses import asdict, dataclass
from typing import Any

from iblkit.errors import GpuError, UsageError
from iblkit.timing import section

#: Features iblkit uses when the adapter has them; none is required. The device is created
#: with these only (WebGPU adds none later): BC textures (the BC6H quality check, runtime
#: uploads), timestamps (pass timing) and the runtime's upload formats. No kernel uses
#: ``shader-f16``, so it is not asked for (on lavapipe no feature changes the device's
#: creation time measurably; the device-open benchmark measures it per driver).
OPTIONAL_FEATURES = (
    "texture-compression-bc",
    "timestamp-query",
    "float32-filterable",
    "texture-format16bit-norm",
    "shader-f16",  # the BC5/BC4 search in f16 (codecs/bc5_gpu.py)
)

#: Limits raised to the adapter's maximum, because large cubemaps and equirects need them.
_RAISED_LIMITS = (
    "max-buffer-size",
    "max-storage-buffer-binding-size",
    "max-compute-workgroup-storage-size",
    "max-compute-invocations-per-workgroup",
    "max-compute-workgroup-size-x",
    "max-compute-workgroup-size-y",
    "max-storage-buffers-per-shader-stage",
    "max-storage-textures-per-shader-stage",
    "max-texture-dimension-2d",
    "max-texture-array-layers",
)

_NO_ADAPTER_HINT = (
    "no GPU adapter found; install a Vulkan driver (on headless Debian/Ubuntu: "
    "`apt-get install mesa-vulkan-drivers` gives the CPU driver lavapipe)"
)


@dataclass(frozen=True)
class AdapterInfo:
    """What identifies an adapter in reports and manifests."""

    name: str
    vendor: str
    backend: str
    adapter_type: str
    driver: str
    vendor_id: int
    device_id: int

    @property
    def label(self) -> str:
        return f"{self.name} ({self.backend}, {self.adapter_type}, {self.driver})"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _info_of(adapter: Any) -> AdapterInfo:
    info = adapter.info
    return AdapterInfo(
        name=str(info.get("device", "") or "unknown"),
        vendor=str(info.get("vendor", "")),
        backend=str(info.get("backend_type", "")),
        adapter_type=str(info.get("adapter_type", "")),
        driver=str(info.get("description", "")),
        vendor_id=int(info.get("vendor_id", 0) or 0),
        device_id=int(info.get("device_id", 0) or 0),
    )


#: Backends wgpu's instance is created with, from IBLKIT_WGPU_BACKENDS (comma-separated).
BACKENDS_ENV = "IBLKIT_WGPU_BACKENDS"
_BACKEND_FLAGS = {"all": "All", "primary": "Primary", "vulkan": "Vulkan", "metal": "Metal",
                  "dx12": "DX12", "d3d12": "DX12", "gl": "GL", "opengl": "GL"}
_instance_lock = threading.Lock()
_instance_done = False


def instance_backends(spec: str | None, *, listing: bool = False) -> list[str] | None:
    """wgpu instance backends for this process; None means all of them.

    Bringing up the OpenGL/EGL backend costs tens to hundreds of milliseconds per process and
    compute never picks it by itself, so only the primary backends (Vulkan, Metal, D3D12) are
    created unless an adapter spec names GL, adapters are being listed, or IBLKIT_WGPU_BACKENDS
    says otherwise (``all``, or names such as ``vulkan,gl``).
    """
    raw = os.environ.get(BACKENDS_ENV, "").strip().lower()
    if raw:
        names = [n.strip() for n in raw.split(",") if n.strip()]
        bad = [n for n in names if n not in _BACKEND_FLAGS]
        if bad or not names:
            raise UsageError(f"{BACKENDS_ENV}={raw!r}", f"unknown backend {bad[0]!r} (use "
                             f"{', '.join(_BACKEND_FLAGS)}, comma-separated)" if bad else
                             "names no backend")
        flags = sorted({_BACKEND_FLAGS[n] for n in names})
        return None if "All" in flags else flags
    if listing or (spec and "gl" in spec.lower()):
        return None
    return ["Primary"]


def _create_instance(spec: str | None, listing: bool) -> None:
    """Create wgpu's process-wide instance once, with :func:`instance_backends`."""
    global _instance_done
    with _instance_lock:
        if _instance_done:
            return
        backends = instance_backends(spec, listing=listing)  # a bad setting raises every time
        _instance_done = True
        if backends is None:
            return  # wgpu creates an instance with every backend on first use
        try:
            from wgpu.backends.wgpu_native.extras import set_instance_extras
        except ImportError:
            return
        # an instance made earlier by the embedding program wins: keep it as it is
        with contextlib.suppress(RuntimeError):
            set_instance_extras(backends=backends)


def _wgpu(spec: str | None, listing: bool, times: dict[str, float] | None) -> Any:
    """wgpu's ``gpu`` object, its backend loaded and the process's instance created."""
    t0 = time.perf_counter()
    import wgpu

    from iblkit.gpu import driver_cache, prebuilt_ffi
    from iblkit.gpu._cffi_types import speed_up_wgpu
    from iblkit.gpu._headless import quiet_display_probes

    quiet_display_probes()
    driver_cache.prepare()
    if not prebuilt_ffi.install():  # the backend without parsing wgpu.h in this process
        speed_up_wgpu()  # else wgpu's cdef parsed it: speed up its later type parses
    if times is not None:  # the first call's (a listing after a request finds it imported)
        times.setdefault("wgpu_import", (time.perf_counter() - t0) * 1e3)
    _create_instance(spec, listing)
    return wgpu.gpu


def _enumerate(spec: str | None = None, *, listing: bool = False,
               times: dict[str, float] | None = None) -> list[Any]:
    try:
        gpu = _wgpu(spec, listing, times)
        t1 = time.perf_counter()
        return list(gpu.enumerate_adapters_sync())
    except UsageError:
        raise
    except Exception as exc:  # wgpu-native raises plain Exceptions when no loader exists
        raise GpuError("gpu", f"{_NO_ADAPTER_HINT} ({exc})") from exc
    finally:
        if times is not None and "t1" in locals():
            times["instance_adapters"] = times.get("instance_adapters", 0.0) + (
                time.perf_counter() - t1) * 1e3


def _requested(times: dict[str, float]) -> Any | None:
    """The adapter wgpu itself prefers for compute ("high-performance"), without building
    every adapter's Python object; None when that answer needs the full list to be trusted.

    wgpu ranks discrete, integrated, virtual and CPU adapters as :func:`_pick` does, so a GPU
    answer on a Vulkan/Metal/D3D12 backend is the pick. A CPU driver, an OpenGL adapter, a
    type wgpu does not know or no answer at all goes through :func:`_pick` over every
    adapter: iblkit never settles for a CPU driver, or fails, while a GPU may exist.
    """
    try:
        gpu = _wgpu(None, False, times)
    except UsageError:
        raise
    except Exception:
        return None  # enumerating says why, in the usual words
    t1 = time.perf_counter()
    try:
        adapter = gpu.request_adapter_sync(power_preference="high-performance")
    except Exception:
        return None
    finally:
        times["instance_adapters"] = (time.perf_counter() - t1) * 1e3
    info = _info_of(adapter)
    if _BACKEND_RANK.get(info.backend) == 0 and _TYPE_RANK.get(info.adapter_type, 3) < 3:
        return adapter
    return None


def list_adapters() -> list[AdapterInfo]:
    """Every adapter wgpu can see, in its order."""
    return [_info_of(a) for a in _enumerate(listing=True)]


# Compute needs a modern backend; the GL backend is a last resort and only when asked for by name.
_BACKEND_RANK = {"Vulkan": 0, "Metal": 0, "D3D12": 0, "OpenGL": 2}
_TYPE_RANK = {"DiscreteGPU": 0, "IntegratedGPU": 1, "VirtualGPU": 2, "CPU": 3}


def _pick(adapters: list[Any], spec: str | None) -> Any:
    infos = [_info_of(a) for a in adapters]
    if not adapters:
        raise GpuError("gpu", _NO_ADAPTER_HINT)
    if spec:
        wanted = spec.strip().lower()
        if wanted == "cpu":
            matches = [i for i, info in enumerate(infos) if info.adapter_type == "CPU"]
        else:
            matches = [
                i
                for i, info in enumerate(infos)
                if wanted in f"{info.name} {info.vendor} {info.driver} {info.backend}".lower()
            ]
        if not matches:
            seen = "; ".join(sorted({info.label for info in infos}))
            raise GpuError(
                f"adapter {spec!r}",
                f"no adapter matches (available: {seen}); set IBLKIT_ADAPTER or --adapter "
                "to a substring of one of them, or to 'cpu'",
            )
    else:
        matches = list(range(len(adapters)))
    best = min(
        matches,
        key=lambda i: (
            _BACKEND_RANK.get(infos[i].backend, 1),
            _TYPE_RANK.get(infos[i].adapter_type, 2),
        ),
    )
    if not spec and infos[best].backend == "OpenGL":
        raise GpuError("gpu", _NO_ADAPTER_HINT + " (only an OpenGL adapter was found)")
    return adapters[best]


class GpuContext:
    """One wgpu device with the optional features iblkit can use, and its limits.

    Use :func:`get_context` rather than constructing it: contexts are shared per adapter spec.
    """

    def __init__(self, spec: str | None = None) -> None:
        self.created_at = time.perf_counter()
        #: Opened by :func:`open_early` for the next bake, which reports ``open_ms``.
        self.opened_early = False
        #: How long opening took (ms): wgpu_import, instance_adapters, device.
        self.open_ms: dict[str, float] = {}
        #: How the adapter was found: "requested" (wgpu's own high-performance answer, a
        #: GPU) or "enumerated" (every adapter listed: a name to match, or a CPU driver first).
        self.chosen_by = "enumerated"
        adapter = None if spec else _requested(self.open_ms)
        if adapter is not None:
            self.chosen_by = "requested"
        else:
            adapter = _pick(_enumerate(spec, times=self.open_ms), spec)
        t_device = time.perf_counter()
        self.spec = spec
        self.adapter = adapter
        self.info = _info_of(adapter)
        available = set(adapter.features)
        self.features = frozenset(f for f in OPTIONAL_FEATURES if f in available)
        limits = dict(adapter.limits)
        required = {k: limits[k] for k in _RAISED_LIMITS if k in limits}
        try:
            self.device = adapter.request_device_sync(
                label="iblkit",
                required_features=sorted(self.features),
                required_limits=required,
            )
        except Exception as exc:
            raise GpuError(self.info.label, f"cannot create a device: {exc}") from exc
        self.queue = self.device.queue
        _keep_driver_cache(self.info)
        self.limits = {k: int(v) for k, v in dict(self.device.limits).items() if v is not None}
        self.open_ms["device"] = (time.perf_counter() - t_device) * 1e3
        #: Driver compile time (ms) per pipeline label, on whichever thread compiled it, and
        #: when each compile finished (perf_counter).
        self.compile_ms: dict[str, float] = {}
        self.compiled_at: dict[str, float] = {}
        self._pipelines: dict[tuple, Future] = {}
        self._lock = threading.Lock()

    def has(self, feature: str) -> bool:
        return feature in self.features

    @property
    def max_workgroups_per_dimension(self) -> int:
        return self.limits.get("max-compute-workgroups-per-dimension", 65535)

    @property
    def max_storage_binding(self) -> int:
        return self.limits.get("max-storage-buffer-binding-size", 128 << 20)

    def describe(self) -> dict[str, Any]:
        """JSON-ready report: adapter, features used and available, limits."""
        return {
            "adapter": self.info.to_dict(),
            "chosen_by": self.chosen_by,
            "features_used": sorted(self.features),
            "features_available": sorted(str(f) for f in self.adapter.features),
            "limits": dict(sorted(self.limits.items())),
        }

    def pipeline(self, shader: str, entry_point: str = "main", *, code: str | None = None,
                 **constants: float) -> Any:
        """The compute pipeline for ``shaders/<shader>.wgsl`` (cached, auto layout).

        ``code`` is generated WGSL to compile instead (``shader`` then only labels it), e.g.
        the preview's registry bindings followed by its kernel. Compiling is done outside the
        cache lock, so :meth:`warm` can compile several pipelines at once; a second caller of
        the same key waits for the first.
        """
        key = (shader, entry_point, tuple(sorted(constants.items())), code)
        with self._lock:
            pending = self._pipelines.get(key)
            owner = pending is None
            if owner:
                pending = Future()
                self._pipelines[key] = pending
        if not owner and pending.done():
            return pending.result()
        with section("pipelines"):  # the calling thread waits for (or does) the compile
            if owner:
                try:
                    pending.set_result(self._compile(shader, entry_point, constants, code))
                except BaseException as exc:
                    with self._lock:
                        del self._pipelines[key]
                    pending.set_exception(exc)
            return pending.result()

    def warm(self, specs: list[tuple[str, str, dict[str, float]]]) -> None:
        """Start compiling ``(shader, entry_point, constants)`` pipelines in the background.

        Driver compilation (LLVM on lavapipe) is slow and single-threaded per pipeline; a bake
        warms its kernels while it hashes and loads the input. Errors surface when the
        pipeline is used.
        """
        for shader, entry, constants in specs:
            threading.Thread(target=self._warm_one, args=(shader, entry, constants),
                             daemon=True, name=f"compile {shader}").start()

    def _warm_one(self, shader: str, entry: str, constants: dict[str, float]) -> None:
        with contextlib.suppress(Exception):
            self.pipeline(shader, entry, **constants)

    def _compile(self, shader: str, entry_point: str, constants: dict[str, float],
                 code: str | None = None) -> Any:
        from iblkit.gpu.kernels import shader_source

        t0 = time.perf_counter()
        module = self.device.create_shader_module(
            label=shader, code=shader_source(shader) if code is None else code)
        compute: dict[str, Any] = {"module": module, "entry_point": entry_point}
        if constants:
            compute["constants"] = dict(constants)
        label = f"{shader}:{entry_point}"
        pipeline = self.device.create_compute_pipeline(label=label, layout="auto",
                                                       compute=compute)
        self.compiled_at[label] = time.perf_counter()
        self.compile_ms[label] = (self.compiled_at[label] - t0) * 1e3
        return pipeline


_settle_registered = False


def _keep_driver_cache(info: AdapterInfo) -> None:
    """On Mesa drivers, let the shader cache writes of this process land before it exits."""
    global _settle_registered
    if _settle_registered or "mesa" not in f"{info.driver} {info.name}".lower():
        return
    import atexit

    from iblkit.gpu.driver_cache import settle

    atexit.register(settle)
    _settle_registered = True


_contexts: dict[str | None, GpuContext] = {}
_contexts_lock = threading.Lock()


def open_early(adapter: str | None = None) -> None:
    """Start opening the context :func:`get_context` will return, on a worker thread.

    The command line calls it before importing the bake: wgpu-native's instance, adapter and
    device creation run in C without the GIL, so they overlap the imports. A failure is left
    for the real :func:`get_context` call to raise; the first bake after it reports the
    opening's times as its own (``opened_early``).
    """
    spec = _spec(adapter)

    def work() -> None:
        with _contexts_lock:
            if spec in _contexts:
                return
            try:
                ctx = GpuContext(spec)
            except Exception:
                return
            ctx.opened_early = True  # before any other thread can see it
            _contexts[spec] = ctx

    threading.Thread(target=work, daemon=True, name="iblkit-open-gpu-early").start()


def _spec(adapter: str | None) -> str | None:
    return adapter if adapter else (os.environ.get("IBLKIT_ADAPTER") or None)


def get_context(adapter: str | None = None) -> GpuContext:
    """The shared context for ``adapter`` (a name substring or ``cpu``).

    ``None`` uses the ``IBLKIT_ADAPTER`` environment variable, else the best adapter
    (a discrete GPU on a Vulkan/Metal/D3D12 backend first, a CPU driver last).
    """
    spec = _spec(adapter)
    with _contexts_lock:
        ctx = _contexts.get(spec)
        if ctx is None:
            ctx = GpuContext(spec)
            _contexts[spec] = ctx
        return ctx
