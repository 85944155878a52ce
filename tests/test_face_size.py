"""`--face-size` up to 4096 (issue 16 item 4): validation, digest, adapter limit, report."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import pytest

from iblkit.errors import UsageError
from iblkit.ibl.bake import _check_face_fits
from iblkit.ibl.recipe import BakeRecipe, digest


@pytest.mark.parametrize("face", [16, 4096])
def test_bounds_are_accepted(face):
    BakeRecipe(face_size=face).validate()


def test_default_rule_and_explicit_face_share_a_digest():
    # the digest holds the resolved face: --face-size equal to the default changes nothing
    default, explicit = BakeRecipe(), BakeRecipe(face_size=512)
    assert digest(default.cube_fields(512)) == digest(explicit.cube_fields(512))
    assert digest(explicit.cube_fields(512)) != digest(replace(explicit, face_size=4096)
                                                       .cube_fields(4096))


def test_a_face_over_the_adapters_limit_is_an_error():
    small = SimpleNamespace(limits={"max-texture-dimension-2d": 2048},
                            info=SimpleNamespace(name="tiny"))
    with pytest.raises(UsageError, match="up to 2048"):
        _check_face_fits(small, 4096)  # type: ignore[arg-type]
    _check_face_fits(small, 2048)  # type: ignore[arg-type]
