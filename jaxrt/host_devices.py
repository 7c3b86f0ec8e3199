"""Use every CPU core: split the host into one XLA device per core.

The traversal loop runs on one core per XLA device (XLA's own threads barely help
it), so jaxrt shards ray batches over host devices (see
:func:`jaxrt.bvh.traverse._over_devices`).  XLA reads the device count once, when
its CPU backend starts, from ``XLA_FLAGS``; importing jaxrt therefore adds
``--xla_force_host_platform_device_count=<cores>`` unless the flag is already set or
``JAXRT_HOST_DEVICES`` says otherwise (``JAXRT_HOST_DEVICES=1`` disables it).  If JAX
has already started its backend, the flag has no effect and everything still works
on one device.

The same import also turns off XLA:CPU's library fusions
(:func:`configure_library_fusions`).
"""

from __future__ import annotations

import os
from importlib import metadata

_FLAG = "--xla_force_host_platform_device_count"
# XLA:CPU (jaxlib 0.10) hands reductions such as a 3-vector dot product to YNNPACK
# as separate library calls.  Each one cuts the elementwise chain around it into its
# own kernels, with the intermediates written to memory: a Cornell-box path vertex
# ran as 283 kernels, 30 % of its time in these calls.  With the list empty XLA
# fuses the reductions into its own loops; a path-traced render took 0.70-0.82x the
# time (Cornell box and glass caustic, 16 spp, two alternating runs each).
_LIBRARY_FUSIONS = "--xla_cpu_experimental_ynn_fusion_type"


def configure_host_devices(count: int | None = None) -> int:
    """Request `count` host devices (default: ``JAXRT_HOST_DEVICES`` or the number of
    usable cores, at most 8).  Returns the count requested (1 = left alone)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if _FLAG in flags:
        return int(flags.split(_FLAG + "=")[1].split()[0])
    if count is None:
        env = os.environ.get("JAXRT_HOST_DEVICES")
        if env:
            count = int(env)
        else:
            try:
                count = len(os.sched_getaffinity(0))
            except AttributeError:  # not on Linux
                count = os.cpu_count() or 1
            count = min(count, 8)
    if count > 1:
        os.environ["XLA_FLAGS"] = f"{flags} {_FLAG}={count}".strip()
    return count


def configure_library_fusions() -> bool:
    """Ask XLA:CPU for no library (YNNPACK) fusions, unless ``XLA_FLAGS`` already
    sets them or the installed jaxlib predates the flag (older XLA rejects unknown
    flags at start-up).  Returns whether the flag was added."""
    flags = os.environ.get("XLA_FLAGS", "")
    if _LIBRARY_FUSIONS in flags:
        return False
    try:
        major, minor = (int(x) for x in metadata.version("jaxlib").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return False
    if (major, minor) < (0, 10):
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {_LIBRARY_FUSIONS}=".strip()
    return True


def host_mesh(axis: str = "rays"):
    """A 1-D mesh over the local CPU devices, or None with fewer than two (then code
    runs as a plain call)."""
    import jax
    import numpy as np

    devices = [d for d in jax.local_devices() if d.platform == "cpu"]
    if len(devices) < 2 or len(devices) != jax.local_device_count():
        return None
    from jax.sharding import Mesh

    return Mesh(np.array(devices), (axis,), axis_types=(jax.sharding.AxisType.Auto,))
