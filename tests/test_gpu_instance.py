"""Which backends the wgpu instance is created with (IBLKIT_WGPU_BACKENDS, adapter specs)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from iblkit.errors import UsageError
from iblkit.gpu.device import BACKENDS_ENV, instance_backends


def test_default_is_the_primary_backends(monkeypatch):
    monkeypatch.delenv(BACKENDS_ENV, raising=False)
    assert instance_backends(None) == ["Primary"]
    assert instance_backends("cpu") == ["Primary"]
    assert instance_backends("nvidia") == ["Primary"]


def test_gl_only_when_asked_for(monkeypatch):
    monkeypatch.delenv(BACKENDS_ENV, raising=False)
    assert instance_backends("OpenGL") is None  # an adapter spec naming GL gets every backend
    assert instance_backends(None, listing=True) is None  # `iblkit gpu --all` lists them all


def test_environment_overrides(monkeypatch):
    monkeypatch.setenv(BACKENDS_ENV, "all")
    assert instance_backends(None) is None
    monkeypatch.setenv(BACKENDS_ENV, " Vulkan, gl ")
    assert instance_backends(None) == ["GL", "Vulkan"]
    assert instance_backends(None, listing=True) == ["GL", "Vulkan"]
    monkeypatch.setenv(BACKENDS_ENV, "vulcan")
    with pytest.raises(UsageError, match="unknown backend 'vulcan'"):
        instance_backends(None)


_PROBE = ("import json; from iblkit.gpu import device; device.get_context(); "
          "print(json.dumps(sorted({a.info['backend_type'] for a in device._enumerate()})))")


def _backends_in_fresh_process(env_value: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k not in (BACKENDS_ENV, "IBLKIT_ADAPTER")}
    if env_value is not None:
        env[BACKENDS_ENV] = env_value
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                         text=True, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_bad_setting_fails_every_time_and_names_the_variable(monkeypatch):
    from iblkit.gpu import device

    monkeypatch.setattr(device, "_instance_done", False)
    monkeypatch.setenv(BACKENDS_ENV, "vulcan")
    for _ in range(2):
        with pytest.raises(UsageError, match=BACKENDS_ENV):
            device._create_instance(None, listing=False)
    assert device._instance_done is False


def test_a_bake_process_does_not_bring_up_opengl():
    everything = _backends_in_fresh_process("all")
    if "OpenGL" not in everything:
        pytest.skip(f"no OpenGL adapter on this machine ({everything})")
    default = _backends_in_fresh_process(None)
    assert "OpenGL" not in default and default
