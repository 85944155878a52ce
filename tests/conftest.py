"""Shared fixtures: the GPU context and the shared test data beside the repository."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.fixture(scope="session")
def ctx():
    """The GPU context every kernel test runs on (lavapipe on CI)."""
    from iblkit.gpu import get_context

    return get_context()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Every test gets its own cache root, so tests never see each other's files."""
    if "IBLKIT_TEST_KEEP_CACHE" not in os.environ:
        monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
