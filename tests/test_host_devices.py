"""The XLA flags jaxrt sets when imported (jaxrt/host_devices.py)."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp

import jaxrt  # noqa: F401  (sets the flags before the backend starts)
from jaxrt.host_devices import configure_library_fusions

_DOT = "import jax, jax.numpy as jnp; print(jax.jit(lambda a, b: jnp.sum(a * b, axis=-1)).lower(jnp.ones((8192, 3)), jnp.ones((8192, 3))).compile().as_text())"


def _compiled_dot(env_flags: str, import_jaxrt: bool) -> str:
    env = dict(os.environ, XLA_FLAGS=env_flags, JAXRT_HOST_DEVICES="1")
    code = ("import jaxrt; " if import_jaxrt else "") + _DOT
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout


def test_reductions_stay_in_xla_loops():
    # A dot product compiled in this process (jaxrt imported first) is XLA's own
    # fusion, no YNNPACK library call that would split the surrounding kernel.
    text = jax.jit(lambda a, b: jnp.sum(a * b, axis=-1)).lower(jnp.ones((8192, 3)), jnp.ones((8192, 3))).compile().as_text()
    assert "__ynn_fusion" not in text
    # The check can see the difference: asking for reduce fusions brings them back.
    assert "__ynn_fusion" in _compiled_dot("--xla_cpu_experimental_ynn_fusion_type=reduce", import_jaxrt=True)
    assert "__ynn_fusion" not in _compiled_dot("", import_jaxrt=True)


def test_library_fusion_flag_respects_the_users_setting(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_experimental_ynn_fusion_type=reduce")
    assert configure_library_fusions() is False
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_experimental_ynn_fusion_type=reduce"
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
    assert configure_library_fusions() is True
    assert os.environ["XLA_FLAGS"] == "--xla_force_host_platform_device_count=2 --xla_cpu_experimental_ynn_fusion_type="
