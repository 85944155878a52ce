"""One TextureOptions from the command line to the encoders; recipes (cache keys) kept."""

from __future__ import annotations

import dataclasses

import ispc_texcomp
import pytest
import quicktex

from iblkit.errors import UsageError
from iblkit.texture.batch import process_textures
from iblkit.texture.options import SETTINGS, TextureOptions
from iblkit.texture.pack import pack_orm
from iblkit.texture.process import process_texture
from iblkit.texture.recipe import recipe
from iblkit.texture.roles import Role


def test_options_are_frozen_and_varied_with_replace():
    opts = TextureOptions(preset="fast", zstd=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.preset = "best"  # type: ignore[misc]
    assert dataclasses.replace(opts, preset="best") == TextureOptions(preset="best", zstd=3)
    assert TextureOptions.given(opts) is opts
    assert TextureOptions.given(None) == TextureOptions()
    with pytest.raises(UsageError, match="expected a TextureOptions"):
        TextureOptions.given({"preset": "fast"})  # type: ignore[arg-type]


#: The public texture functions, each with the arguments before its ``options``.
TEXTURE_CALLS = {"process_texture": (process_texture, ("missing.png", "color")),
                 "pack_orm": (pack_orm, (None, "missing_roughness.png", None)),
                 "process_textures": (process_textures, ([("missing.png", "color")], None, None))}


@pytest.mark.parametrize("call", TEXTURE_CALLS)
@pytest.mark.parametrize("setting", SETTINGS)
def test_settings_are_not_keywords_of_the_texture_functions(call, setting):
    """Settings come in one TextureOptions only: a setting as a keyword of its own is
    Python's TypeError, before any work (the files named here do not exist)."""
    fn, args = TEXTURE_CALLS[call]
    value = getattr(TextureOptions(), setting)
    with pytest.raises(TypeError, match=f"unexpected keyword argument '{setting}'"):
        fn(*args, **{setting: value})


@pytest.mark.parametrize("call", TEXTURE_CALLS)
def test_options_that_are_not_texture_options_are_a_usage_error(call):
    fn, args = TEXTURE_CALLS[call]
    for given in ({"preset": "fast"}, "fast"):
        with pytest.raises(UsageError, match="expected a TextureOptions"):
            fn(*args, given)
        with pytest.raises(UsageError, match="expected a TextureOptions"):
            fn(*args, options=given)


def test_options_of_a_mapping_names_unknown_settings():
    assert TextureOptions.of({"preset": "fast"}) == TextureOptions(preset="fast")
    assert TextureOptions.of(None) == TextureOptions()
    with pytest.raises(UsageError, match="texture options colour: unknown"):
        TextureOptions.of({"colour": "red"})
    assert set(SETTINGS) >= {"preset", "normal_y", "format", "max_size", "mips", "zstd",
                             "encoder"}


@pytest.mark.parametrize(("field", "value", "message"), [
    ("preset", "ultra", "unknown preset"),
    ("normal_y", "up", "expected 'keep' or 'flip'"),
    ("format", "bc3", "unknown format"),
    ("max_size", 3, "at least 4"),
    ("max_size", True, "at least 4"),
    ("mips", 1, "True or False"),
    ("zstd", 23, "1 to 22"),
    ("encoder", "fpga", "expected one of auto, cpu, gpu"),
])
def test_every_setting_is_checked(field, value, message):
    with pytest.raises(UsageError, match=message):
        TextureOptions(**{field: value}).check()


def test_a_format_the_role_cannot_take_is_checked_with_the_role():
    TextureOptions(format="bc1").check()
    with pytest.raises(UsageError, match="the normal role is always BC5_UNORM"):
        TextureOptions(format="bc1").check(Role.NORMAL.value)


def test_default_recipes_are_unchanged():
    """The recipes (and so the cache keys) of the default settings, written out: a change
    here serves nobody's cache again, so it must come with a reason (RECIPE_VERSION)."""
    ispc = ispc_texcomp.__version__
    bc7 = f"ispc-bc7-basic+opaque-fit-r4-redo8+refine11110111@{ispc}"
    base = {"recipe": 1, "preset": "default",
            "filter": "mitchell(b=c=1/3) down, catmull-rom up, clamp, from previous level"}
    assert recipe(Role.COLOR, TextureOptions()) == {
        **base, "role": "color", "format": "BC7_SRGB_BLOCK", "encoder": bc7}
    assert recipe(Role.LINEAR, TextureOptions(zstd=5, max_size=512, mips=False)) == {
        **base, "role": "linear", "format": "BC7_UNORM_BLOCK", "encoder": bc7, "zstd": 5,
        "max_size": 512, "mips": False}
    normal = recipe(Role.NORMAL, TextureOptions(normal_y="flip"))
    assert normal == {**base, "role": "normal", "format": "BC5_UNORM_BLOCK",
                      "normal_y": "flip", "encoder": normal["encoder"]}
    assert normal["encoder"].endswith(f"@{quicktex.__version__}")
    assert recipe(Role.MASK, TextureOptions())["format"] == "BC4_UNORM_BLOCK"
