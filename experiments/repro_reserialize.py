"""Minimal reproducer: an XLA:CPU executable that JAX loaded from its persistent
compilation cache, serialised again with ``jax.experimental.serialize_executable``,
fails when run ("Function ... not found").  jaxrt/xla/program_cache.py therefore files
only programs XLA compiled in the same process.

Run twice (the first run fills the cache and works; the second fails):

    python experiments/repro_reserialize.py /tmp/repro-cache
    python experiments/repro_reserialize.py /tmp/repro-cache

Seen with jax / jaxlib 0.10.2 on x86-64 Linux.
"""

from __future__ import annotations

import sys

import jax
import jax.monitoring
import jax.numpy as jnp
from jax.experimental import serialize_executable

jax.config.update("jax_compilation_cache_dir", sys.argv[1] if len(sys.argv) > 1 else "/tmp/repro-cache")
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
hits: list[str] = []
jax.monitoring.register_event_listener(lambda name, **_: hits.append(name) if name.endswith("cache_hits") else None)

compiled = jax.jit(lambda x: jnp.sin(x) * 2 + jnp.cos(x[::-1])).lower(jnp.zeros(1000)).compile()
print("loaded from the persistent cache" if hits else "compiled")
again = serialize_executable.deserialize_and_load(
    *serialize_executable.serialize(compiled), execution_devices=jax.devices()[:1]
)
print("re-serialised executable:", again(jnp.ones(1000))[:2])
