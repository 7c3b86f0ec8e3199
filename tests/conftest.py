"""Suite-wide settings.

XLA's persistent compilation cache, in a fresh directory for each test session: many
tests build the same scene programs again (a Cornell box with other seeds, spp or a
new `jax.jit` wrapper), and jit's in-memory cache only knows a wrapper it has seen,
so each of those compiled in full (tests/test_path.py took 144 s without the cache
and 118 s with it).  The directory starts empty and is removed at exit, so every run
still compiles every program at least once and a stale entry cannot hide a change.
A cache the user configured (``JAX_COMPILATION_CACHE_DIR``) is left as it is.

The suite runs in two pytest-xdist workers (``addopts`` in pyproject.toml): XLA
compiles on one thread, so one process left a core idle for much of the run.  The
controlling process loads this file before it starts the workers, so it makes the
directory and hands it to them in the environment: a program compiled by one worker
is a cache hit for the other.  The controller, which exits last, removes it.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import jax
import pytest

_SHARED = "JAXRT_TESTS_XLA_CACHE"

if not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
    _cache = os.environ.get(_SHARED) if os.environ.get("PYTEST_XDIST_WORKER") else None
    if not _cache:
        _cache = tempfile.mkdtemp(prefix="jaxrt-tests-xla-cache-")
        os.environ[_SHARED] = _cache
        atexit.register(shutil.rmtree, _cache, ignore_errors=True)
    jax.config.update("jax_compilation_cache_dir", _cache)
    # Subprocesses running the jaxrt command line use it too, rather than the
    # user's ~/.cache/jaxrt/xla (jaxrt/xla/compile_cache.py).
    os.environ.setdefault("JAXRT_CACHE_DIR", _cache)


@pytest.fixture
def strict_promotion():
    """Strict dtype promotion and no implicit rank promotion, as Equinox's tests run:
    a float64 or a broadcast slipping into float32 code fails the test instead of
    silently changing its precision (test modules opt in with ``pytestmark``)."""
    with jax.numpy_rank_promotion("raise"), jax.numpy_dtype_promotion("strict"):
        yield
