"""The command line's persistent compilation cache (jaxrt/xla/compile_cache.py).

The branches run in-process with JAX's cache setting cleared for the test and put
back after it (the suite itself runs with a cache of its own, tests/conftest.py);
tests/test_cli.py runs the console script twice and sees the second run load the
render pass from the cache."""

from __future__ import annotations

import jax
import pytest

from jaxrt.xla.compile_cache import ENV, default_directory, enable_compile_cache


@pytest.fixture
def no_cache_configured(monkeypatch):
    saved = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", None)
    monkeypatch.delenv(ENV, raising=False)
    yield
    jax.config.update("jax_compilation_cache_dir", saved)


def test_a_configured_cache_is_left_alone(tmp_path):
    configured = jax.config.jax_compilation_cache_dir
    assert configured, "the suite runs with a cache of its own (tests/conftest.py)"
    assert str(enable_compile_cache(tmp_path / "other")) == configured
    assert jax.config.jax_compilation_cache_dir == configured
    assert not (tmp_path / "other").exists()


def test_the_environment_picks_the_folder(no_cache_configured, tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, str(tmp_path / "a" / "b"))
    path = enable_compile_cache()
    assert path == tmp_path / "a" / "b" and path.is_dir()
    assert jax.config.jax_compilation_cache_dir == str(path)


def test_an_argument_wins_over_the_environment(no_cache_configured, tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, str(tmp_path / "env"))
    assert enable_compile_cache(tmp_path / "arg") == tmp_path / "arg"
    assert not (tmp_path / "env").exists()


@pytest.mark.parametrize("value", ["", "off", " OFF "])
def test_an_empty_or_off_environment_keeps_it_off(no_cache_configured, monkeypatch, value):
    monkeypatch.setenv(ENV, value)
    assert enable_compile_cache() is None
    assert jax.config.jax_compilation_cache_dir is None


def test_the_default_folder_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_directory() == tmp_path / "jaxrt" / "xla"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert default_directory().parts[-3:] == (".cache", "jaxrt", "xla")


def test_a_folder_that_cannot_be_made_leaves_it_off_with_one_line(no_cache_configured, tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(ENV, str(blocker / "cache"))
    assert enable_compile_cache() is None
    assert jax.config.jax_compilation_cache_dir is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "compilation cache off" in err and str(blocker / "cache") in err


def test_the_python_api_uses_the_cache_by_default(tmp_path):
    """jaxrt.render from Python writes the render pass to JAXRT_CACHE_DIR as the command
    line does (a fresh process with nothing else set; JAX's one-second threshold for
    writing an entry lowered so a tiny scene will do).  JAXRT_CACHE_DIR= keeps it off
    through the same enable_compile_cache (tested above)."""
    import os
    import subprocess
    import sys

    cache = tmp_path / "cache"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAXRT_"))}
    env[ENV] = str(cache)
    env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    scene = {"camera": {"fov": 40, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
             "film": {"width": 4, "height": 4, "spp": 1}, "integrator": {"type": "ao"},
             "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
             "shapes": [{"type": "rectangle", "material": "m"}]}
    code = f"import jaxrt; jaxrt.render(jaxrt.load_scene({scene!r}), progress=False)"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert any(p.is_file() for p in cache.rglob("*")), proc.stderr
