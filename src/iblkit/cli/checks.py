"""Argument checks shared by the subcommands, run before any work starts.

One wording and one exit code per kind of mistake: a bad number or an unusable output path
is a usage error (exit 2); a missing or unreadable input is an input error (exit 1).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from iblkit.errors import InputError, UsageError


def positive_int(text: str) -> int:
    """argparse type: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def finite_float(text: str) -> float:
    """argparse type: a finite number (``nan`` and ``inf`` are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def output_folder(path: Path) -> Path:
    """An output folder that exists as a folder or can be created (not an existing file)."""
    if path.exists() and not path.is_dir():
        raise UsageError(path, "output exists and is not a folder")
    return path


def output_file(path: Path, suffixes: tuple[str, ...]) -> Path:
    """An output file path with one of ``suffixes`` that is not an existing folder."""
    if path.suffix.lower() not in suffixes:
        raise UsageError(path, f"output must end with {' or '.join(suffixes)}")
    if path.is_dir():
        raise UsageError(path, "output exists and is a folder")
    return path


def input_file(path: Path) -> Path:
    """An input that exists and is a file."""
    if path.is_dir():
        raise InputError(path, "is a directory, not a file")
    if not path.exists():
        raise InputError(path, "no such file")
    return path


DEFAULT_ZSTD = 3


def zstd_level(text: str) -> int:
    """argparse type of ``--zstd``: an integer level from 1 to 22."""
    try:
        level = int(text)
    except ValueError:
        level = 0
    if not 1 <= level <= 22:
        raise argparse.ArgumentTypeError(f"zstd level must be an integer 1..22, got {text!r}")
    return level


def add_zstd_option(p: argparse.ArgumentParser) -> None:
    """``--zstd [LEVEL]``, shared with ``iblkit bake``."""
    p.add_argument(
        "--zstd", nargs="?", type=zstd_level, const=DEFAULT_ZSTD, default=None, metavar="LEVEL",
        help=f"zstd-supercompress the KTX2 levels (level 1..22, {DEFAULT_ZSTD} when omitted)",
    )
