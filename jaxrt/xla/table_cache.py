"""Host-computed tables kept on disk beside the compiled programs.

Mitsuba's rough plastic needs two integrals per material (:mod:`jaxrt.bsdfs.
specular_albedo`), computed by a JAX program at load time: 2.5 s of every load of
envmap-sun, mis-plates and spot-point with XLA's cache on (the trace of the BSDF
code and the cached programs' loads), 5.5 s with it off.  Their results are a few
hundred bytes, so they are kept as ``.npz`` files under the compilation cache's
folder, keyed as :func:`jaxrt.xla.program_cache.program_key` keys a program (the
arguments, jaxrt's source, the versions, flags and CPU), and read back without
running anything.  Off when the compilation cache is off when the scene loads (the
command line turns it on first; the Python API at the first render).
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Callable

import numpy as np

FOLDER = "jaxrt-tables"


def cached_tables(parts, compute: Callable[[], dict[str, np.ndarray]], directory=None) -> dict[str, np.ndarray]:
    """``compute()`` (a dict of arrays), or the dict it gave for the same `parts` in
    an earlier process.  `parts` is a repr-able description of the arguments;
    `directory` defaults to the compilation cache's (none: computed every time)."""
    import jax

    from jaxrt.xla.program_cache import entry_path, program_key, write_entry

    try:
        key = program_key(("tables", parts))
        path = entry_path(directory or jax.config.jax_compilation_cache_dir, FOLDER, key, ".npz")
    except Exception:  # noqa: BLE001  (the cache never fails a load)
        path = None
    if path is None:
        return compute()
    check = hashlib.sha512(key.encode()).hexdigest()  # the key itself is some 15 kB
    try:
        with np.load(path, allow_pickle=False) as stored:
            if str(stored["__key__"]) == check:
                return {name: stored[name] for name in stored.files if name != "__key__"}
    except FileNotFoundError:
        pass
    except Exception:  # noqa: BLE001  (an unreadable entry is computed again and overwritten)
        pass
    tables = compute()
    data = io.BytesIO()
    np.savez(data, __key__=np.array(check), **tables)
    write_entry(path, data.getvalue())
    return tables
