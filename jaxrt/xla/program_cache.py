"""Compiled programs kept on disk by jaxrt's own key, so that a later process skips
tracing and lowering as well as XLA's compile.

XLA's persistent cache (:mod:`jaxrt.xla.compile_cache`) is keyed by the lowered
program, so even a hit costs the Python trace and the lowering, about 0.8 s of the
README's 256x256 Cornell box (trace 0.54 s, lowering 0.28 s, against 0.24 s to load
the executable).  Here the key is what determines the program before it is traced:

- the caller's key parts (the scene's static spec, the pytree structure and the
  leaves' shapes and dtypes, the device count, static sizes);
- the bytes of every ``.py`` file of the jaxrt package, so any change of jaxrt's
  code is a miss, and the values of the package's module-level UPPER_CASE constants,
  so a constant set at run time (tests do) is a miss too;
- jaxrt's version, the jax and jaxlib versions, ``XLA_FLAGS``, JAX's settings
  that change a trace (x64, promotion, matmul precision, checks), the devices, and
  the CPU's model and features (an executable holds machine code for them).

Only a program XLA compiled in this process is filed: one that XLA's persistent cache
served cannot be serialised again (jaxlib's CPU executables then lack their kernels).
So a program is jitted under a name that holds its key's hash (:func:`tagged`): the
name is part of XLA's cache key, and a new key of ours (after any change of jaxrt's
code) is a miss there too and compiles afresh, once; XLA's cache keeps a copy of its
own under that name.

A function replaced at run time (monkeypatching) is *not* seen, which is why only the
command line asks for this cache; the Python API traces every new process.  A file
that cannot be read back (truncated, another jaxlib) is compiled afresh and
rewritten, and one JAX cannot serialise is simply not filed: the cache never fails
a render.  An entry holds machine code, so the folder must be as trusted as JAX's own
cache beside it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
from collections.abc import Callable
from pathlib import Path

FOLDER = "jaxrt-programs"


@functools.cache
def _source_digest() -> str:
    """A hash of jaxrt's version and of every regular ``.py`` file of the package (an
    unreadable one, such as an editor's lock link, counts by its name only)."""
    from jaxrt._version import __version__

    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        try:
            if path.is_file():
                h.update(path.read_bytes())
        except OSError:
            pass
    return h.hexdigest()


def read_source() -> None:
    """Hash jaxrt's source now (the command line does so before loading a scene), so
    that an edit made while a scene loads cannot be filed under the new code's key."""
    _source_digest()


def _plain(value) -> bool:
    if isinstance(value, tuple):
        return all(_plain(v) for v in value)
    return isinstance(value, (bool, int, float, str))


def _constants() -> list:
    """Module-level UPPER_CASE constants of the loaded jaxrt modules, by name."""
    out = []
    for name in sorted(m for m in list(sys.modules) if m == "jaxrt" or m.startswith("jaxrt.")):
        module = sys.modules[name]
        for attr, value in sorted(vars(module).items()):
            if attr.isupper() and _plain(value):
                out.append((name, attr, repr(value)))
    return out


@functools.cache
def _cpu_flags() -> str:
    """The CPU's model and instruction-set features (x86 ``flags``, Arm ``Features``)."""
    import platform

    lines = ""
    try:
        with open("/proc/cpuinfo") as f:
            seen = set()
            for line in f:
                field = line.split(":")[0].strip()
                if field in ("flags", "Features", "model name", "CPU part") and field not in seen:
                    seen.add(field)
                    lines += line
    except OSError:
        pass
    return f"{platform.machine()} {platform.processor()} {lines}"


_HITS = [0]


def _count_hit(name: str, **_) -> None:
    if name == "/jax/compilation_cache/cache_hits":
        _HITS[0] += 1


@functools.cache
def _listen() -> None:
    import jax.monitoring

    jax.monitoring.register_event_listener(_count_hit)


def _xla_cache_hits() -> int:
    """Programs loaded from XLA's persistent cache in this process so far."""
    _listen()
    return _HITS[0]


def tagged(fn: Callable, tag: str) -> Callable:
    """`fn` under the name ``<its name>_<tag>`` (what jit names the program by)."""

    @functools.wraps(fn)
    def renamed(*args, **kwargs):
        return fn(*args, **kwargs)

    renamed.__name__ = renamed.__qualname__ = f"{fn.__name__}_{tag}"
    return renamed


def entry_path(directory, folder: str, key: str, suffix: str) -> Path | None:
    """Where the entry for `key` lives under a local cache `directory` (None for no
    directory or a remote one, such as ``gs://``: entries are filed only locally)."""
    import jax

    if not directory or "://" in str(directory) or "://" in str(jax.config.jax_compilation_cache_dir or ""):
        return None
    return Path(directory) / folder / (hashlib.sha256(key.encode()).hexdigest() + suffix)


def write_entry(path: Path, data: bytes) -> None:
    """Write an entry atomically (a reader never sees half of one); a folder that
    cannot be written leaves it unwritten."""
    from jaxrt.atomic_file import replace_file

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        replace_file(path, data)
    except OSError:
        pass


def program_key(parts) -> str:
    """The text a program is filed under (hashed for its name, compared on load)."""
    import jax
    import jaxlib

    devices = [(d.platform, d.device_kind) for d in jax.devices()]
    # JAX settings that change what a trace produces.
    settings = [
        repr(getattr(jax.config, name, None))
        for name in ("jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_rank_promotion",
                     "jax_numpy_dtype_promotion", "jax_enable_checks", "jax_debug_nans", "jax_debug_infs")
    ]  # fmt: skip
    return repr(
        (
            parts, _source_digest(), _constants(), jax.__version__, jaxlib.__version__,
            os.environ.get("XLA_FLAGS", ""), settings, devices, _cpu_flags(),
        )
    )  # fmt: skip


def load_or_compile(directory: Path, parts, lower: Callable):
    """The compiled program for `parts`: read from `directory` when filed there,
    else ``lower().compile()``, filed for the next process.

    **Arguments:**

    - `directory`: the compilation-cache folder; programs go in its ``jaxrt-programs``.
    - `parts`: a repr-able description of everything static the program depends on,
      beyond jaxrt's code and the environment (which :func:`program_key` adds).
    - `lower`: ``lower(tag)`` returns the ``jax.stages.Lowered`` program, jitted
      under a name that contains the string `tag` (:func:`tagged`).  The name is
      part of XLA's own cache key, so a program filed under a new key of ours is
      compiled afresh rather than served by XLA's cache, whose executables cannot be
      filed (see the module docstring).

    **Returns:** a ``jax.stages.Compiled``.
    """
    import jax
    from jax.experimental import serialize_executable

    try:
        key = program_key(parts)
        path = entry_path(directory, FOLDER, key, ".pkl")
    except Exception:  # noqa: BLE001  (the cache never fails a render: compile as without it)
        path = None
    if path is None:
        return lower("uncached").compile()
    digest = path.stem
    try:
        with open(path, "rb") as f:
            stored_key, checksum, device_ids, payload, in_tree, out_tree = pickle.load(f)
        # A damaged payload must not reach XLA's deserialiser, which may abort.
        if stored_key == key and hashlib.sha256(payload).hexdigest() == checksum:
            _initialize_lapack()
            by_id = {d.id: d for d in jax.devices()}
            devices = [by_id[i] for i in device_ids]
            return serialize_executable.deserialize_and_load(payload, in_tree, out_tree, execution_devices=devices)
    except FileNotFoundError:
        pass
    except Exception:  # noqa: BLE001  (an unreadable entry is compiled again and overwritten)
        pass
    compiled, fresh = _compile_fresh(lower(digest[:16]))
    if not fresh:
        # XLA's cache served this name (our entry was lost, or a process stopped between
        # XLA's write and ours).  Such an executable cannot be filed: compile once more
        # under a name XLA has not seen.
        compiled, fresh = _compile_fresh(lower(digest[:12] + os.urandom(4).hex()))
        if not fresh:
            return compiled
    try:
        device_ids = [d.id for d in compiled.runtime_executable().local_devices()]
        payload, in_tree, out_tree = serialize_executable.serialize(compiled)
        checksum = hashlib.sha256(payload).hexdigest()
        write_entry(path, pickle.dumps((key, checksum, device_ids, payload, in_tree, out_tree)))
    except Exception:  # noqa: BLE001  (a program JAX cannot serialise is not filed)
        pass
    return compiled


def _initialize_lapack() -> None:
    """Load LAPACK's kernels, which jaxlib binds only when it lowers a LAPACK call:
    a filed program with one (the fit's SVD) would otherwise jump to a null pointer
    in a process that lowered none (jax.export initialises them the same way)."""
    try:
        from jax._src.lax import linalg

        linalg.initialize_lapack()
    except (ImportError, AttributeError):  # another jax: its loader binds them itself
        pass


def _compile_fresh(lowered):
    """``(compiled, whether XLA compiled it here)``: False when XLA's persistent cache
    served it, whose executables fail when serialised again
    (experiments/repro_reserialize.py)."""
    hits = _xla_cache_hits()
    compiled = lowered.compile()
    return compiled, _xla_cache_hits() == hits
