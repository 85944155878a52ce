"""The named workloads, what runs with what, and the figures derived across workloads.

Workload modules import iblkit and the peers inside their functions, so a missing package or
an unfinished iblkit module makes that one workload "skipped" in its child, never the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from benchmarks import limits
from benchmarks.api import Param, Run
from benchmarks.workloads import alias as alias_wl
from benchmarks.workloads import (
    bake,
    batch,
    bc6h,
    checks,
    codecs,
    device,
    gpu_textures,
    host,
    materials,
    prefilter,
    processes,
    scaling,
    sheen,
    texture_host,
    view,
)


@dataclass(frozen=True)
class Workload:
    name: str
    title: str
    run: Run
    prepare: Run | None = None  # makes inputs in ``opts.work`` once, untimed
    in_quick: bool = True
    once: bool = False  # a derived step, not a timing: one repetition
    companions: tuple[str, ...] = ()  # selected with it by --only (peers, follow-up steps)
    #: environment of its child processes (e.g. BLAS pinned to one thread before numpy loads):
    #: set by the harness at launch, never by a module on import
    env: tuple[tuple[str, str], ...] = ()
    #: its own options (``--param NAME=VALUE``), read through ``opts.param(NAME)``
    params: tuple[Param, ...] = ()


_LIST = [
    Workload("limits", "GPU ceilings: trilinear cube-sample rate and copy bandwidth", limits.run),
    Workload("prefilter", "GGX prefilter alone, 1024 samples, from the sunrise source cube",
             prefilter.run, companions=("gltf-ibl-sampler", "prefilter-accuracy", "limits")),
    Workload("prefilter-schedules", "GGX prefilter GPU time per mip: one thread per texel "
             "against shared taps", prefilter.run_schedules),
    Workload("prefilter-maps", "prefilter accuracy on every shared map against a float64 "
             "direct summation: default, one thread per texel, no mip selection",
             prefilter.run_maps, once=True),
    Workload("gltf-ibl-sampler", "peer: glTF-IBL-Sampler GGX cube, same size/mips/samples",
             prefilter.run_peer, companions=("prefilter-accuracy",)),
    Workload("prefilter-accuracy", "prefilter error against a float64 direct-summation "
             "reference (iblkit and peer)", prefilter.run_accuracy, once=True),
    Workload("bc6h", "BC6H on the sunrise cube faces: iblkit GPU vs ispc-texcomp",
             codecs.run_bc6h, companions=("limits",)),
    Workload("textures", "PBR set to BC7/BC5 with mips; raw encoders side by side",
             codecs.run_textures),
    Workload("alias", "alias-table build (shared host pool)", alias_wl.run),
    Workload("alias-variance", "Monte Carlo irradiance variance: alias-table sampling against "
             "uniform and cosine sampling (seeded, against the exact sum)", alias_wl.run_variance,
             once=True),
    Workload("alias-build", "alias-table build per part, map size and thread count "
             "(synthetic half maps; BLAS on one thread)", alias_wl.run_build,
             env=alias_wl.ONE_BLAS_THREAD),
    Workload("bake-1k", "full default bake of the 1024×512 sunrise, cold cache",
             bake.runner(None), companions=("gltf-ibl-sampler", "processes")),
    Workload("bake-4k", "full default bake, sunrise upsampled to 4096×2048 (face 1024; "
             "--quick: 1024×512)", bake.runner(4096), prepare=bake.preparer(4096)),
    Workload("bake-8k", "full default bake, sunrise upsampled to 8192×4096 (face 2048; "
             "--quick: 2048×1024)", bake.runner(8192), prepare=bake.preparer(8192)),
    Workload("sheen-cost", "what --sheen costs: uncached bakes without and with it (4096 and "
             "1024 Charlie taps), GPU ms per stage", bake.run_sheen_cost),
    Workload("processes", "whole processes, alternated: `iblkit bake --no-cache` (EXR and "
             ".hdr) and glTF-IBL-Sampler GGX 256²×8, 512²×10 and Lambertian 32²",
             processes.run),
    Workload("batch-bake", "`iblkit batch` of 100 1024×512 maps in one process (--quick: 12, "
             "tiny recipe): maps/s and GPU busy share", batch.run, prepare=batch.prepare),
    Workload("encoder-check", "which BC6H encoder --encoder auto picks here, and that it "
             "changes none of its bytes (fails otherwise)", processes.run_encoder_check),
    Workload("host-upload", "the HDR load and the equirect upload of the 8k map (fresh "
             "processes; with --base SRC alternated with another checkout)", host.run_upload,
             prepare=host.prepare_upload),
    Workload("bytecode-startup", "a cached `iblkit bake` process with and without cached "
             "bytecode, alternated", host.run_bytecode),
    Workload("checks", "times that used to be test limits: an absurd EXR rejected, the demo "
             "pictures", checks.run_checks),
    Workload("cold-compile", "per kernel: creation and first dispatch on an empty shader cache "
             "against a second dispatch", checks.run_cold_compile),
    Workload("cold-bakes", "whole bakes of the sample on a fresh Mesa shader cache: first, "
             "second, warm", checks.run_cold_bakes),
    Workload("bake-stages", "host time per stage of `iblkit bake --no-cache` processes "
             "(1024×512 EXR); with --base SRC alternated with another checkout",
             processes.run_stages),
    # --- what were scripts with their own options (``--param NAME=VALUE``; not in --quick) ---
    Workload("bc6h-maps", "BC6H on every shared map's cube: iblkit fast/default/best against "
             "ispc-texcomp basic/slow/veryslow (RMSLE, PSNR, Mtexel/s)", bc6h.run_maps,
             in_quick=False, params=bc6h.MAPS_PARAMS),
    Workload("bc6h-speed", "BC6H encode speed of one cube level (synthetic or a shared map)",
             bc6h.run_speed, in_quick=False, params=bc6h.SPEED_PARAMS),
    Workload("bc6h-hashes", "XXH3 of BC6H blocks at every quality, this tree and --base SRC's "
             "(fails when they differ)", bc6h.run_hashes, in_quick=False, once=True,
             params=bc6h.HASH_PARAMS),
    Workload("bc6h-stress", "BC6H stress corpus: worst per-block MSLE ratio to ispc-texcomp "
             "slow per quality", bc6h.run_stress, in_quick=False, once=True,
             params=bc6h.STRESS_PARAMS),
    Workload("bc6h-cpu-profiles", "which ispc-texcomp BC6H profile stands in for each GPU "
             "quality (RMSLE on bake products, CPU time)", bc6h.run_cpu_profiles,
             in_quick=False, once=True, params=bc6h.PROFILE_PARAMS),
    Workload("sheen-accuracy", "sheen (Charlie) cube and LUT of iblkit and glTF-IBL-Sampler "
             "against float64 references", sheen.run, in_quick=False, once=True,
             params=sheen.PARAMS),
    Workload("texture-encoders", "BC7/BC5: every iblkit preset against raw ispc-texcomp, "
             "etcpak and quicktex; the pipeline per preset", materials.run_encoders,
             in_quick=False, params=materials.ENCODER_PARAMS),
    Workload("texture-corpus", "every BC7 encoder and preset on every corpus image; BC5 on "
             "the normal cases", materials.run_corpus, in_quick=False,
             params=materials.CORPUS_PARAMS),
    Workload("bc7-default", "issue 14's bar: CPU BC7 default against raw ispc-texcomp basic "
             "(quality and time, alternated)", materials.run_bc7_default, in_quick=False,
             params=materials.DEFAULT_PARAMS),
    Workload("bc4-bc1", "BC4 (mask) and BC1 against quicktex, ispc-texcomp and etcpak",
             materials.run_bc4_bc1, in_quick=False, params=materials.BC4_BC1_PARAMS),
    Workload("alpha", "the alpha policy, keep against ignore, through the pipeline; issue "
             "30's bars (fails when one is missed)", materials.run_alpha, in_quick=False,
             params=materials.ALPHA_PARAMS),
    Workload("gpu-batch", "several textures per GPU submission against one per texture",
             gpu_textures.run_gpu_batch, in_quick=False, params=gpu_textures.BATCH_PARAMS),
    Workload("batch-textures", "`iblkit batch` textures on the GPU: one shared batcher "
             "against one submission per texture", gpu_textures.run_batch_textures,
             in_quick=False, params=gpu_textures.BATCH_TEXTURE_PARAMS),
    Workload("texture-host", "the host's CPU per 1024² PBR texture, stage by stage (load, "
             "levels, quality, write): what one core sustains; with --base SRC alternated",
             texture_host.run, in_quick=False, params=texture_host.PARAMS),
    Workload("batch-scaling", "items/s of `iblkit batch`: local executor, then Ray with each "
             "actor pool size (private network namespace)", scaling.run, in_quick=False,
             params=scaling.PARAMS),
    Workload("bc7-gpu", "GPU BC7/BC5 chains per size and quality: GPU ms, Gtexel/s, passes, "
             "submissions; with --base SRC alternated with another tree",
             gpu_textures.run_bc7_gpu, in_quick=False, params=gpu_textures.BC7_PARAMS),
    Workload("device-open", "opening the GPU, fresh processes alternated: adapter request "
             "against enumerate, device creation per optional feature", device.run_device_open,
             in_quick=False, params=device.OPEN_PARAMS),
    Workload("queue-lock", "does one thread's GPU wait stall another's upload and submit on "
             "one device", device.run_queue_lock, in_quick=False, params=device.LOCK_PARAMS),
    Workload("view-fps", "frame rate of the `iblkit view` page in Chromium (default scene, "
             "1920×1080)", view.run, prepare=view.prepare, in_quick=False,
             params=view.PARAMS),
]
WORKLOADS: dict[str, Workload] = {w.name: w for w in _LIST}


def select(only: list[str] | None, quick: bool, companions: bool = True) -> list[str]:
    """Workload names to run, in registry order; unknown names raise KeyError."""
    if not only:
        return [w.name for w in _LIST if w.in_quick or not quick]
    for name in only:
        if name not in WORKLOADS:
            raise KeyError(name)
    chosen = set(only)
    grow = list(only) if companions else []
    while grow:
        for comp in WORKLOADS[grow.pop()].companions:
            if comp not in chosen:
                chosen.add(comp)
                grow.append(comp)
    return [w.name for w in _LIST if w.name in chosen]


def check_params(names: list[str], params: dict[str, str]) -> None:
    """ValueError naming each given parameter that none of the workloads ``names`` declares."""
    known = {p.name for n in names for p in WORKLOADS[n].params}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"--param {', '.join(unknown)}: not a parameter of "
                         f"{', '.join(names)} (their parameters: "
                         f"{', '.join(sorted(known)) or 'none'}; see `list`)")


# --- figures across workloads -----------------------------------------------------------------

def _find(workloads: dict[str, Any], wl: str, row_name: str | None) -> dict[str, Any] | None:
    entry = workloads.get(wl)
    if not entry or entry.get("status") != "ok":
        return None
    if row_name is None:
        return {"e2e_s": entry.get("process_s"), "metrics": {}}
    return next((r for r in entry["rows"] if r["name"] == row_name), None)


def _median(r: dict[str, Any] | None, key: str) -> float | None:
    if r is None:
        return None
    val = r.get(key)
    if isinstance(val, dict):
        return val.get("median")
    return r["metrics"].get(key)


def _comparisons() -> list[dict[str, Any]]:
    """(label, ours, peer, quality) specs: (workload, row, key); quality adds a label."""
    pf = prefilter
    out = []
    for size, mips in pf.CONFIGS:
        ours, peer = pf.case("iblkit", size, mips), pf.case("glTF-IBL-Sampler", size, mips)
        quality = ("prefilter-accuracy", ours, peer, "rmsle", "prefilter RMSLE vs reference")
        if (size, mips) == pf.HEADLINE:
            out.append({"label": f"full bake-1k (all products, BC6H, alias, LUT) vs peer GGX "
                        f"{size}²×{mips} mips", "ours": ("bake-1k", pf.BAKE_1K, "e2e_s"),
                        "peer": ("gltf-ibl-sampler", peer, "e2e_s")})
        out.append({"label": f"prefilter {size}²×{mips}×{pf.SAMPLES}, launch to result",
                    "ours": ("prefilter", ours, "e2e_s"), "peer": ("gltf-ibl-sampler", peer,
                                                                    "e2e_s"),
                    "quality": quality})
        out.append({"label": f"prefilter {size}²×{mips}×{pf.SAMPLES}, iblkit warm in-process",
                    "ours": ("prefilter", ours, "wall_s"), "peer": ("gltf-ibl-sampler", peer,
                                                                     "e2e_s")})
    for q, p in (("default", "basic"), ("default", "slow"), ("fast", "basic")):
        out.append({"label": f"BC6H iblkit {q} (GPU) vs ispc-texcomp {p} (1 thread)",
                    "ours": ("bc6h", f"iblkit {q}", "wall_s"),
                    "peer": ("bc6h", f"ispc-texcomp {p}", "wall_s"),
                    "quality": ("bc6h", f"iblkit {q}", f"ispc-texcomp {p}", "rmsle", "RMSLE")})
    for ours, peer, key in codecs.TEXTURE_PAIRS:
        out.append({"label": f"{ours} vs {peer}", "ours": ("textures", ours, "wall_s"),
                    "peer": ("textures", peer, "wall_s"),
                    "quality": ("textures", ours, peer, key, key.replace("_", " "))})
    return out


def derive(workloads: dict[str, Any]) -> dict[str, Any]:
    """Ratios iblkit/peer, and the limits (measured time over the floor)."""
    comps = []
    for spec in _comparisons():
        ours = _median(_find(workloads, spec["ours"][0], spec["ours"][1]), spec["ours"][2])
        peer = _median(_find(workloads, spec["peer"][0], spec["peer"][1]), spec["peer"][2])
        if ours is None or peer is None:
            continue
        item = {"label": spec["label"], "ours_s": ours, "peer_s": peer, "ratio": ours / peer}
        if "quality" in spec:
            wl, a, b, key, label = spec["quality"]
            item.update(quality=label, ours_q=_median(_find(workloads, wl, a), key),
                        peer_q=_median(_find(workloads, wl, b), key))
        comps.append(item)
    return {"comparisons": comps, "limits": limits.floors(workloads)}


def derived_markdown(record: dict[str, Any]) -> list[str]:
    from benchmarks.report import fmt as _fmt
    from benchmarks.report import table as _table

    lines: list[str] = []
    comps = record.get("comparisons", [])
    if comps:
        lines += ["### iblkit against the peers (same run)", "",
                  "Time ratio < 1: iblkit is faster. Medians.", ""]
        lines += _table(["comparison", "iblkit (s)", "peer (s)", "iblkit / peer", "quality",
                         "iblkit", "peer"],
                        [[c["label"], _fmt(c["ours_s"]), _fmt(c["peer_s"]), _fmt(c["ratio"]),
                          c.get("quality", ""), _fmt(c.get("ours_q"), 4),
                          _fmt(c.get("peer_q"), 4)] for c in comps])
    lines += processes.markdown(record["workloads"].get("processes"))
    lines += processes.stages_markdown(record["workloads"].get("bake-stages"))
    lines += prefilter.accuracy_markdown(record["workloads"].get("prefilter-accuracy"))
    lines += limits.markdown(record.get("limits"))
    return lines
