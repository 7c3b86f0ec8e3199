"""Compiled programs filed on disk by jaxrt's own key (jaxrt/xla/program_cache.py):
read back instead of traced, refiled when unreadable, and missed whenever what the
program depends on changes.  tests/test_cli.py runs the console script twice and sees
the second run read the render pass without tracing it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.integrators import path_refill
from jaxrt.xla import program_cache
from jaxrt.xla.program_cache import load_or_compile, program_key, tagged


def _affine(x):
    return 2.0 * x + 1.0


class _Lowering:
    """The `lower` argument, counting its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self, tag):
        self.calls += 1
        return jax.jit(tagged(_affine, tag)).lower(jnp.zeros(5, jnp.float32))


def test_a_filed_program_is_read_back_without_lowering(tmp_path):
    x = jnp.arange(5, dtype=jnp.float32)
    first, second = _Lowering(), _Lowering()

    compiled = load_or_compile(tmp_path, ("affine", 5, str(tmp_path)), first)
    loaded = load_or_compile(tmp_path, ("affine", 5, str(tmp_path)), second)

    assert (first.calls, second.calls) == (1, 0)
    assert len(list((tmp_path / program_cache.FOLDER).glob("*.pkl"))) == 1
    np.testing.assert_array_equal(np.asarray(loaded(x)), np.asarray(compiled(x)))
    np.testing.assert_array_equal(np.asarray(loaded(x)), 2 * np.arange(5) + 1)


def test_other_parts_are_another_program(tmp_path):
    load_or_compile(tmp_path, ("affine", 5, str(tmp_path)), _Lowering())
    other = _Lowering()

    load_or_compile(tmp_path, ("affine", 6, str(tmp_path)), other)

    assert other.calls == 1
    assert len(list((tmp_path / program_cache.FOLDER).glob("*.pkl"))) == 2


def test_an_unreadable_entry_is_compiled_again_and_refiled(tmp_path):
    load_or_compile(tmp_path, ("affine", 5, str(tmp_path)), _Lowering())
    (entry,) = (tmp_path / program_cache.FOLDER).glob("*.pkl")
    entry.write_bytes(entry.read_bytes()[:100])  # truncated, as by a full disk
    again, after = _Lowering(), _Lowering()

    compiled = load_or_compile(tmp_path, ("affine", 5, str(tmp_path)), again)
    load_or_compile(tmp_path, ("affine", 5, str(tmp_path)), after)

    assert (again.calls, after.calls) == (1, 0)
    np.testing.assert_array_equal(np.asarray(compiled(jnp.ones(5))), 3.0)


def test_a_damaged_payload_never_reaches_xlas_deserialiser(tmp_path, monkeypatch):
    """XLA's deserialiser may abort the process on damaged bytes, so the payload's
    checksum is compared first and a damaged entry is compiled again."""
    from jax.experimental import serialize_executable

    parts = ("affine", 5, str(tmp_path))
    load_or_compile(tmp_path, parts, _Lowering())
    (entry,) = (tmp_path / program_cache.FOLDER).glob("*.pkl")
    import pickle

    data = bytearray(entry.read_bytes())
    payload = next(x for x in pickle.loads(bytes(data)) if isinstance(x, bytes) and len(x) > 1000)
    at = bytes(data).find(payload) + len(payload) // 2
    data[at] ^= 0xFF  # one byte inside the executable: the pickle still loads
    entry.write_bytes(bytes(data))
    deserialised = []
    real = serialize_executable.deserialize_and_load
    monkeypatch.setattr(serialize_executable, "deserialize_and_load",
                        lambda *a, **k: deserialised.append(1) or real(*a, **k))  # fmt: skip
    again = _Lowering()

    compiled = load_or_compile(tmp_path, parts, again)

    assert again.calls == 1 and not deserialised
    np.testing.assert_array_equal(np.asarray(compiled(jnp.ones(5))), 3.0)


def test_an_unwritable_folder_still_gives_the_program(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")  # a file where the folder should go
    lowering = _Lowering()

    compiled = load_or_compile(blocker, ("affine", 5, str(tmp_path)), lowering)

    assert lowering.calls == 1
    np.testing.assert_array_equal(np.asarray(compiled(jnp.zeros(5))), 1.0)


@pytest.mark.parametrize(
    "change",
    [
        pytest.param(lambda mp: mp.setattr(path_refill, "PATHS_PER_SLOT", path_refill.PATHS_PER_SLOT + 1),
                     id="a module constant set at run time"),  # fmt: skip
        pytest.param(lambda mp: mp.setattr(program_cache, "_source_digest", lambda: "edited"), id="jaxrt's source"),
        pytest.param(lambda mp: mp.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false"), id="XLA flags"),
        pytest.param(lambda mp: mp.setattr(jax, "__version__", "0.0.1"), id="the jax version"),
    ],
)
def test_the_key_changes_with_what_the_program_depends_on(monkeypatch, change):
    before = program_key(("affine", 5))

    change(monkeypatch)

    assert program_key(("affine", 5)) != before


def test_the_key_changes_with_a_jax_setting():
    before = program_key(("affine", 5))
    saved = jax.config.jax_numpy_rank_promotion
    jax.config.update("jax_numpy_rank_promotion", "warn")
    try:
        assert program_key(("affine", 5)) != before
    finally:
        jax.config.update("jax_numpy_rank_promotion", saved)


def test_the_key_is_the_same_in_another_process():
    """Nothing in the key may vary between processes (an address in a repr did once):
    the same parts give the same key in a fresh interpreter."""
    import subprocess
    import sys

    code = (
        "import jaxrt.integrators.path_refill, jaxrt.progressive;"
        "from jaxrt.xla.program_cache import program_key; print(program_key(('affine', 5)))"
    )
    keys = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True).stdout
        for _ in range(2)
    ]
    assert keys[0] == keys[1] and "affine" in keys[0]


_PROCESS = """
import sys
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
from jaxrt.xla import program_cache
from jaxrt.xla.program_cache import load_or_compile, tagged
def sin_cos(x):
    return jnp.sin(x) * 2 + jnp.cos(x[::-1])
lower = lambda tag: jax.jit(tagged(sin_cos, tag)).lower(jnp.zeros(1000))
if len(sys.argv) > 3:  # as if jaxrt's code had changed: another key of ours, same program
    program_cache._source_digest = lambda: sys.argv[3]
out = load_or_compile(sys.argv[2], ("sin-cos", 1000), lower)(jnp.ones(1000))
np.testing.assert_allclose(np.asarray(out), 2 * np.sin(1.0) + np.cos(1.0), rtol=1e-6)
"""


def test_programs_are_filed_beside_xlas_persistent_cache_and_run(tmp_path):
    """jaxlib's CPU executables loaded from XLA's persistent cache fail when run after
    being serialised again (experiments/repro_reserialize.py).  So a program of ours is
    compiled under a name of its key, a miss for XLA's cache too: after jaxrt's code
    changed (a new key, the same program) it is compiled and filed again; where XLA's
    cache holds the name already (another programs folder, or an entry lost), it is
    compiled under a fresh name and filed.  Every filed program must run in a later
    process."""
    import subprocess
    import sys

    xla_cache, first, second = tmp_path / "xla", tmp_path / "programs-1", tmp_path / "programs-2"

    def run(programs, *digest):
        proc = subprocess.run([sys.executable, "-c", _PROCESS, str(xla_cache), str(programs), *digest],
                              capture_output=True, text=True, timeout=300)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]

    def filed(programs):
        return sorted(p.name for p in (programs / program_cache.FOLDER).glob("*.pkl"))

    run(first)  # compiled: filed in first, and in XLA's cache under the tagged name
    run(first, "edited")  # jaxrt "changed": another key, compiled afresh and filed
    assert len(filed(first)) == 2
    run(second)  # XLA's cache holds this key's name: compiled under a fresh one and filed
    assert len(filed(second)) == 1
    run(first)  # both filed programs read back and run
    run(first, "edited")
    run(second)
    assert len(filed(first)) == 2
    for entry in (first / program_cache.FOLDER).glob("*.pkl"):
        entry.unlink()  # lost, while XLA's copies stay: compiled under a fresh name and filed again
    run(first)
    assert len(filed(first)) == 1
    run(first)


_LAPACK_PROCESS = """
import sys
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
from jaxrt.xla.program_cache import load_or_compile, tagged
def least_squares(a, b):
    return jnp.linalg.lstsq(a, b)[0]  # an SVD: a LAPACK call
lower = lambda tag: jax.jit(tagged(least_squares, tag)).lower(jnp.zeros((6, 3)), jnp.zeros(6))
a = np.vander(np.linspace(0, 1, 6), 3).astype(np.float32)
x = np.asarray(load_or_compile(sys.argv[1], ("lstsq", 6, 3), lower)(a, a @ np.float32([1, 2, 3])))
np.testing.assert_allclose(x, [1, 2, 3], rtol=1e-4)
"""


def test_a_filed_program_with_a_lapack_call_runs_in_a_process_that_lowered_nothing(tmp_path):
    """jaxlib binds LAPACK's kernels when it lowers a LAPACK call; a process that only
    reads a filed program with one (the fit's step: an SVD) crashed on a null pointer
    until the loader bound them."""
    import subprocess
    import sys

    for _ in range(2):  # compiled and filed, then read back in a fresh process
        proc = subprocess.run([sys.executable, "-c", _LAPACK_PROCESS, str(tmp_path)], capture_output=True, text=True,
                              timeout=300)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert len(list((tmp_path / program_cache.FOLDER).glob("*.pkl"))) == 1


def test_tables_are_read_back_and_recomputed_when_unreadable_or_changed(tmp_path, monkeypatch):
    """jaxrt/xla/table_cache.py: the host tables (rough plastic's integrals) a later
    process reads instead of computing."""
    from jaxrt.xla.table_cache import FOLDER, cached_tables

    calls = []

    def compute():
        calls.append(1)
        return {"transmittance": np.linspace(0.1, 0.9, 64), "internal": np.float64(0.25)}

    first = cached_tables(("plastic", 1.5, 0.2), compute, tmp_path)
    again = cached_tables(("plastic", 1.5, 0.2), compute, tmp_path)
    other = cached_tables(("plastic", 1.5, 0.3), compute, tmp_path)
    assert len(calls) == 2  # the repeat was read back
    np.testing.assert_array_equal(again["transmittance"], first["transmittance"])
    assert float(again["internal"]) == 0.25 and set(other) == {"transmittance", "internal"}

    for entry in (tmp_path / FOLDER).glob("*.npz"):
        entry.write_bytes(b"not a zip file")
    cached_tables(("plastic", 1.5, 0.2), compute, tmp_path)
    monkeypatch.setattr(program_cache, "_source_digest", lambda: "edited")
    cached_tables(("plastic", 1.5, 0.2), compute, tmp_path)
    assert len(calls) == 4  # unreadable, then jaxrt's code "changed"


def test_the_rough_plastic_tables_read_back_equal_the_computed_ones(tmp_path, monkeypatch):
    import functools

    from jaxrt.bsdfs import specular_albedo
    from jaxrt.xla.table_cache import FOLDER, cached_tables

    tables = specular_albedo.mitsuba_plastic_tables.__wrapped__  # past the in-process lru_cache
    monkeypatch.setattr(specular_albedo, "cached_tables", lambda parts, compute: compute())
    computed = tables(1.5, 0.2, 1, 1, 16)
    monkeypatch.setattr(specular_albedo, "cached_tables", functools.partial(cached_tables, directory=tmp_path))
    filed = tables(1.5, 0.2, 1, 1, 16)
    monkeypatch.setattr(specular_albedo, "specular_albedo", None)  # reading back computes nothing
    read = tables(1.5, 0.2, 1, 1, 16)

    assert len(list((tmp_path / FOLDER).glob("*.npz"))) == 1
    for result in (filed, read):
        np.testing.assert_array_equal(result[0], computed[0])
        assert result[1] == computed[1] and not result[0].flags.writeable
