"""XLA's persistent compilation cache for the command line and the Python API (the
render's and the fit's first compile turn it on): a scene compiled once is read back
from disk by every later run with the same program.

A scene's render pass takes 5-22 s to compile on 2 cores (the Mitsuba reference
scenes) and often under a second to render at the spp of a quick look, so a user who
renders a scene again (another seed, spp, exposure, output or `--set` of a value the
program takes as data) paid the compile again in each new process.  With the cache
the second run of envmap-sun at 16 spp reported "compile 3.84 s" (tracing the
program and loading it) instead of 19.09 s, and took 10 s of wall time instead of 29
(2026-12-18).  Dr.Jit, under Mitsuba, keeps a kernel cache on disk the same way.

JAX keys an entry by the compiled program, its compile options and the jaxlib
version, so a changed scene structure, a changed jaxrt or a new jaxlib compiles
afresh; a stale entry cannot be used.  Entries are about 0.5-1.5 MB per scene
structure.  The folder is not pruned (as Dr.Jit's is not): JAX's size cap needs the
`filelock` package, which jaxrt does not otherwise need; delete the folder to clear it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ENV = "JAXRT_CACHE_DIR"


def default_directory() -> Path:
    """``$XDG_CACHE_HOME/jaxrt/xla``, or ``~/.cache/jaxrt/xla``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "jaxrt" / "xla"


def enable_compile_cache(directory: str | os.PathLike | None = None) -> Path | None:
    """Turn on XLA's persistent compilation cache; returns its directory, or None
    when it stays off.

    - A cache already configured (``JAX_COMPILATION_CACHE_DIR``, or
      ``jax_compilation_cache_dir`` set in this process) is left as it is and
      returned.
    - Otherwise the directory is `directory`, else ``JAXRT_CACHE_DIR``, else
      :func:`default_directory`.  ``JAXRT_CACHE_DIR`` set to the empty string or
      ``off`` keeps the cache off.
    - A directory that cannot be created leaves the cache off, with one line on
      stderr: a render never fails over its cache.
    """
    import jax

    configured = jax.config.jax_compilation_cache_dir
    if configured:
        return Path(configured)
    if directory is None:
        env = os.environ.get(ENV)
        if env is not None and env.strip().lower() in ("", "off"):
            return None
        directory = env or default_directory()
    path = Path(directory).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"jaxrt: compilation cache off: cannot create {path}: {e.strerror or e}", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    return path
