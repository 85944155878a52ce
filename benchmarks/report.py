"""The run record as markdown: header, timings, GPU stages, derived comparisons, skips."""

from __future__ import annotations

from typing import Any

from benchmarks.machine import machine_tag


def fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v != v:
            return "–"
        if v == 0 or 0.01 <= abs(v) < 10**6:
            return f"{v:.{digits}g}" if abs(v) < 10 else f"{v:,.1f}"
        return f"{v:.2e}"
    return str(v)


def spread(s: dict[str, float] | None, scale: float = 1.0) -> str:
    if not s:
        return "–"
    med = fmt(s["median"] * scale)
    if s["n"] < 2:
        return med
    return f"{med} ({fmt(s['min'] * scale)}–{fmt(s['max'] * scale)})"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return [*lines, ""]


def header_lines(record: dict[str, Any]) -> list[str]:
    m, v = record["machine"], record["versions"]
    ad = record.get("adapter", {}).get("adapter", {})
    feats = ", ".join(record.get("adapter", {}).get("features_used", [])) or "none"
    vers = ", ".join(f"{k} {val}" for k, val in v.items() if val)
    missing = ", ".join(k for k, val in v.items() if not val)
    git = record.get("git", {})
    reps = f"{record['repeat']} repetition{'s' if record['repeat'] > 1 else ''}"
    lines = [
        f"- Machine: {m['cpu']}, {m['cores']} cores, {m['ram_gb']} GB RAM ({m['os']})",
        f"- Adapter: {ad.get('name', '?')} ({ad.get('backend', '?')}, "
        f"{ad.get('adapter_type', '?')}), driver {record.get('driver') or '?'}; "
        f"features used: {feats}",
    ]
    if m.get("nvidia_smi"):
        lines.append(f"- nvidia-smi: {m['nvidia_smi']}")
    lines += [
        f"- Date: {record['date']}; iblkit commit {(git.get('commit') or '?')[:10]}"
        f"{' (uncommitted changes)' if git.get('dirty') else ''}",
        f"- Command: `{record['command']}` ({reps}"
        f"{', quick' if record['quick'] else ''}; "
        "each in a fresh process with a cold product cache)",
        f"- Versions: {vers}" + (f"; not installed: {missing}" if missing else ""),
    ]
    if record.get("params"):
        lines.append("- Workload parameters: " + ", ".join(
            f"`{k}={v}`" for k, v in record["params"].items()))
    bc = record.get("bytecode") or {}
    if bc.get("error"):
        lines.append(f"- **Bytecode unknown**: {bc['error']}")
    elif bc.get("without_bytecode"):
        pkgs = ", ".join(f"{k} {v}" for k, v in sorted(
            bc.get("packages_without", {}).items(), key=lambda kv: -kv[1]))
        lines.append(f"- **Start-up inflated**: {bc['without_bytecode']} of {bc['modules']} "
                     f"imported modules have no cached bytecode ({pkgs})"
                     + ("" if bc.get("writes_bytecode") else
                        " and PYTHONDONTWRITEBYTECODE is set, so every process compiles them")
                     + " (`python -m compileall` them where they are installed)")
    elif bc.get("modules"):
        lines.append(f"- Bytecode: all {bc['modules']} imported modules cached"
                     + (f" ({bc['compiled']} compiled by this run first)"
                        if bc.get("compiled") else ""))
    lines.append("")
    return lines


def markdown(record: dict[str, Any], derived: list[str] | tuple[str, ...] = ()) -> str:
    """The whole record as markdown: header, timings, GPU stages, ``derived`` (the figures
    across workloads, which the workloads make: this module imports none of them), skips."""
    parts = [f"## Benchmarks on {machine_tag(record)}", "", *header_lines(record)]
    rows, stages, skipped = [], [], []
    for name, wl in record["workloads"].items():
        if wl.get("status") != "ok":
            skipped.append([name, wl.get("status", "?"), wl.get("reason") or wl.get("error", "")])
            continue
        for r in wl["rows"]:
            figures = "; ".join(f"{k} {fmt(val)}" for k, val in r["metrics"].items()
                                if not isinstance(val, (dict, list)))
            rows.append([name, r["name"], spread(r["wall_s"]), spread(r["e2e_s"]),
                         spread(r["gpu_total_ms"]), figures])
            stages += [[name, r["name"], s, spread(st), ""] for s, st in r["gpu_ms"].items()]
            for key, suffix in (("wall_stages_ms", ""), ("open_gpu_ms", " (in open_gpu)"),
                                ("background_ms", " (other thread)")):
                extra = r["metrics"].get(key)
                if isinstance(extra, dict):
                    stages += [[name, r["name"], s + suffix, "", fmt(ms)]
                               for s, ms in extra.items()]
        rows.append([name, "*(whole process)*", "", spread(wl["process_s"]), "",
                     f"peak RSS {spread(wl['peak_rss_mb'])} MB"])
    parts += ["### Timings", "",
              "Median (min–max) over repetitions. *wall*: the timed operation; *e2e*: from "
              "process launch to result (interpreter, imports, device, decode, compile); *GPU*: "
              "timestamp queries, summed over passes.", ""]
    parts += table(["workload", "case", "wall (s)", "e2e (s)", "GPU (ms)", "figures"], rows)
    if stages:
        parts += ["### Time per stage", ""]
        parts += table(["workload", "case", "stage", "GPU (ms)", "wall (ms)"], stages)
    parts += list(derived)
    if skipped:
        parts += ["### Not run", ""]
        parts += table(["workload", "status", "why"], skipped)
    return "\n".join(parts).rstrip() + "\n"
