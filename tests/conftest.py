"""Suite-wide settings.

XLA's persistent compilation cache, in a fresh directory for each test session: many
tests build the same scene programs again (a Cornell box with other seeds, spp or a
new `jax.jit` wrapper), and jit's in-memory cache only knows a wrapper it has seen,
so each of those compiled in full (tests/test_path.py took 144 s without the cache
and 118 s with it).  The directory starts empty and is removed at exit, so every run
still compiles every program at least once and a stale entry cannot hide a change.
A cache the user configured (``JAX_COMPILATION_CACHE_DIR``) is left as it is.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import jax

if not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
    _CACHE = tempfile.mkdtemp(prefix="jaxrt-tests-xla-cache-")
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
    jax.config.update("jax_compilation_cache_dir", _CACHE)
