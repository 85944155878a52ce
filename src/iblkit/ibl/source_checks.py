"""Checks of an equirect source that are not errors but must not pass silently."""

from __future__ import annotations

from pathlib import Path


def source_warnings(src: Path | str, width: int, height: int) -> list[str]:
    """Warnings for the manifest and summary: a map that is not 2:1 is almost always a
    mistake (a cross, a crop, a 360° photo's wrong export), baked as if it were one."""
    if width == 2 * height:
        return []
    return [f"{src}: {width}×{height} is not 2:1; baked as an equirect anyway (stretched), "
            "which is almost always a mistake"]
