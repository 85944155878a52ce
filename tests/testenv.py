"""Where the tests find their shared data and what they do without a GPU adapter.

Kept out of conftest.py so the rules can be tested as plain functions (tests/test_testenv.py).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

#: Environment variable naming the shared folder (the one holding data/, reference/, ...).
SHARED_ENV = "IBLKIT_SHARED_DIR"
_TRUE = {"1", "true", "yes", "on"}


def find_shared_dir(start: Path, environ: Mapping[str, str] = os.environ) -> Path | None:
    """The shared folder: $IBLKIT_SHARED_DIR, else the nearest ``shared/`` with a ``data/``
    folder in ``start`` or any folder above it; None when there is none.

    A set variable is taken as given (a wrong path is not silently replaced by a search), so a
    typo shows as skips that name the path the user asked for.
    """
    given = environ.get(SHARED_ENV)
    if given:
        return Path(given).expanduser().resolve()
    for folder in (start.resolve(), *start.resolve().parents):
        if (folder / "shared" / "data").is_dir():
            return folder / "shared"
    return None


def in_ci(environ: Mapping[str, str] = os.environ) -> bool:
    """True where a CI service sets CI (GitHub, GitLab, ... set CI=true)."""
    return environ.get("CI", "").strip().lower() in _TRUE


def no_adapter_outcome(error: Exception, environ: Mapping[str, str] = os.environ
                       ) -> tuple[str, str]:
    """("fail" | "skip", reason) for a test that needs a GPU adapter none could give.

    On CI an adapter (lavapipe) is required, so a missing one fails loudly instead of
    turning every GPU test into a quiet skip.
    """
    why = f"no GPU adapter: {error}"
    if in_ci(environ):
        return "fail", f"{why} (CI is set, where an adapter is required)"
    return "skip", why


_SHARED = find_shared_dir(Path(__file__).parent)
#: The shared data folder (may not exist: tests that need it skip with its path).
SHARED_DATA = (_SHARED / "data") if _SHARED else Path(f"<set {SHARED_ENV}>") / "data"
HDRI = SHARED_DATA / "hdri"
