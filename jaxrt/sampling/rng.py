"""Derived random numbers: one stream per (pixel, sample, bounce, purpose).

Random numbers are never threaded through the integrator by hand.  Each draw names
what it is for.  The pair ``(bounce, purpose)`` picks a *stream*, whose key is the
render seed's key hashed with the stream number; a draw is then one Threefry-2x32
hash of the counter ``(pixel, sample)`` under that key, two 32-bit words, so two
uniforms per hash (more dimensions hash again under a further key).  Two strategies
rendered with one seed therefore see the same numbers for the same decision, whatever
else they draw, and a pixel's numbers do not depend on the image size, on how pixels
are batched, or on which schedule (full-batch or slot refill) runs the paths.

Why not ``jax.random.fold_in`` per pixel: that costs two hashes per draw and a vmap;
one hash per draw with a precomputed stream table halves the generator's cost, and
the hash is written out round by round (:func:`threefry2x32`) so XLA fuses it.
"""

from __future__ import annotations

import dataclasses
import enum

import jax
import jax.numpy as jnp
from jax import lax

from jaxrt.xla.fusion import materialize


class Purpose(enum.IntEnum):
    """What a draw is for (the fixed dimension layout of one bounce)."""

    FILM = 0  # position inside the pixel (box filter)
    LENS = 1  # point on the aperture
    AMBIENT_OCCLUSION = 2
    BSDF = 3
    LIGHT_SELECT = 4
    LIGHT_POINT = 5
    ROULETTE = 6
    BSDF_LOBE = 7
    LIGHT_COMPONENT = 8  # a light's own discrete choice (a tessellated sky's triangle)


N_PURPOSES = 16  # room to grow without changing existing streams


def base_key(seed: int | jax.Array) -> jax.Array:
    """The root key of a render (a threefry key from an integer seed)."""
    return jax.random.key(seed) if not isinstance(seed, jax.Array) or not jnp.issubdtype(seed.dtype, jax.dtypes.prng_key) else seed


_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def threefry2x32(k0, k1, x0, x1) -> tuple[jax.Array, jax.Array]:
    """Threefry-2x32 with 20 rounds (Salmon et al. 2011), bit-identical to
    ``jax.extend.random.threefry2x32_p``, written as plain uint32 operations.

    Why not the primitive: on CPU JAX lowers it to a rolled loop (five trips of four
    rounds), a `while` whose every trip writes the whole batch to memory; we
    measured the five hashes of a path vertex at a third of its shading time.
    Unrolled, the 20 rounds fuse into the consumer's elementwise loop."""
    u32 = jnp.uint32
    k0, k1, x0, x1 = (jnp.asarray(a).astype(u32) for a in jnp.broadcast_arrays(k0, k1, x0, x1))
    ks = (k0, k1, k0 ^ k1 ^ u32(0x1BD11BDA))

    def rotl(v, r):
        return (v << u32(r)) | (v >> u32(32 - r))

    x0 = x0 + ks[0]
    x1 = x1 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x0 = x0 + x1
            x1 = rotl(x1, r) ^ x0
        x0 = x0 + ks[(i + 1) % 3]
        x1 = x1 + ks[(i + 2) % 3] + u32(i + 1)
    return x0, x1


def _stream_key(key: jax.Array, stream, block) -> tuple[jax.Array, jax.Array]:
    words = jax.random.key_data(base_key(key)).astype(jnp.uint32)
    return threefry2x32(words[0], words[1], stream, block)


def _to_unit(bits: jax.Array) -> jax.Array:
    # 23 random mantissa bits under exponent 0: a float in [1, 2), minus 1 -> [0, 1).
    one = jax.lax.bitcast_convert_type((bits >> jnp.uint32(9)) | jnp.uint32(0x3F800000), jnp.float32)
    return one - 1.0


def _draw(k0, k1, pixels, sample, dim, extra_keys) -> jax.Array:
    out = []
    for block in range((dim + 1) // 2):
        b0, b1 = (k0, k1) if block == 0 else extra_keys(block)
        x0, x1 = threefry2x32(b0, b1, pixels, sample)
        # Both numbers of a hash as one complex64 per lane, materialised: one buffer,
        # one hash per lane.  A draw feeds several stages (a BSDF sample's direction,
        # its pdf, each material kind), and XLA:CPU copies the unrolled hash into
        # every consumer's fusion (a mis-plates vertex computed 23 hashes for the 5
        # it draws); materialised as two arrays or an (n, 2) one, it still hashed
        # once per number.
        pair = materialize(lax.complex(_to_unit(x0), _to_unit(x1)))
        out.extend([jnp.real(pair), jnp.imag(pair)])
    return jnp.stack(out[:dim], axis=-1)


def uniforms(
    key: jax.Array, sample: jax.Array | int, bounce: int, purpose: Purpose, pixels: jax.Array, dim: int
) -> jax.Array:
    """Uniform samples in [0, 1) for a batch of pixels.

    **Arguments:**

    - `key`: the render's root key; `sample`: the sample index, a scalar or (n,)
      (traced is fine).
    - `bounce`: path vertex index (0 = camera), a Python int; per-lane bounces go
      through :class:`Streams`.  `purpose`: a :class:`Purpose`.
    - `pixels`: (n,) int32 pixel indices (row-major over the full film).
    - `dim`: numbers per pixel.

    **Returns:** (n, dim) float32.
    """
    stream = bounce * N_PURPOSES + int(purpose)
    k0, k1 = _stream_key(key, stream, 0)
    return _draw(k0, k1, pixels, sample, dim, lambda block: _stream_key(key, stream, block))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Streams:
    """The stream keys of bounces ``0 .. n_bounces - 1`` of a render, for paths whose
    bounce differs per lane (the slot-refill schedule).  Draws equal
    :func:`uniforms`' for the same (key, sample, bounce, purpose, pixel).  Build with
    :meth:`of`."""

    key: jax.Array
    table: jax.Array  # (n_bounces * N_PURPOSES, 2) uint32: block-0 key of each stream

    @staticmethod
    def of(key: jax.Array, n_bounces: int) -> Streams:
        streams = jnp.arange(n_bounces * N_PURPOSES, dtype=jnp.uint32)
        k0, k1 = _stream_key(key, streams, 0)
        return Streams(key=base_key(key), table=jnp.stack([k0, k1], axis=-1))

    def uniforms(self, sample: jax.Array, bounce: jax.Array, purpose: Purpose, pixels: jax.Array, dim: int) -> jax.Array:
        """(n, dim) uniforms; `sample`, `bounce`, `pixels` are (n,) (or scalars)."""
        if dim > 2:
            raise ValueError("Streams.uniforms draws at most 2 numbers per lane")
        stream = jnp.asarray(bounce, jnp.int32) * N_PURPOSES + int(purpose)
        row = jnp.clip(stream, 0, self.table.shape[0] - 1)
        # The lanes' keys as buffers of their own: fused into the hash's loop, the
        # table gather made XLA:CPU emit it as a scalar loop, twice as slow as the
        # vectorised hash (0.11 against 0.06 ms per 8192 lanes, one core); furnace
        # vertices 0.93-0.95x, cornell-box and envmap-sun 0.97-1.0x (2026-12-18).
        k0, k1 = materialize((self.table[row, 0], self.table[row, 1]))
        return _draw(k0, k1, pixels, sample, dim, None)
