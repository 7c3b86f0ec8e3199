"""What a film costs in memory, against what the machine has: a film too large for
either is refused before anything is allocated, with both numbers, rather than
failing in XLA's allocator (``RESOURCE_EXHAUSTED``) after the compile."""

from __future__ import annotations

import os

from jaxrt.film.splat import film_channels

#: Copies of a pixel's float32 sums a render holds at its peak: the device films
#: before and after a pass, their host copies, and the developed image, second moment
#: and variance.  Measured: 146 bytes a pixel for the importance film (6 + 6 channels
#: of sums would be 24 bytes a copy), so six copies.
FILM_COPIES = 6


def film_bytes(camera_spec) -> int:
    """Bytes a render of this film holds at its peak (:data:`FILM_COPIES`)."""
    c1, c2 = film_channels(camera_spec)
    return FILM_COPIES * 4 * (c1 + c2) * camera_spec.width * camera_spec.height


def available_bytes() -> int | None:
    """Memory the default device can still take: an accelerator's allocation limit,
    or the host's available memory (Linux's MemAvailable); None when unknown."""
    import jax

    device = jax.devices()[0]
    if device.platform != "cpu":
        stats = device.memory_stats() or {}
        limit = stats.get("bytes_limit")
        return None if limit is None else int(limit) - int(stats.get("bytes_in_use", 0))
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _gb(n: int) -> str:
    return f"{n / 1e9:.3g} GB"


def check_film_fits(camera_spec, available: int | None = None, file: str | None = None) -> None:
    """Refuse (:class:`~jaxrt.errors.JaxrtInputError`, key ``film`` of the scene
    `file`) a film whose render would need more memory than `available` (default
    :func:`available_bytes`)."""
    from jaxrt.errors import JaxrtInputError

    need = film_bytes(camera_spec)
    have = available_bytes() if available is None else available
    if have is not None and need > have:
        raise JaxrtInputError(
            f"a {camera_spec.width} x {camera_spec.height} film needs about {_gb(need)} for its sums and "
            f"images, and this machine has {_gb(have)} available; render a smaller film",
            file=file, key="film",
        )  # fmt: skip
