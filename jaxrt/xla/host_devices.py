"""Use every CPU core: split the host into one XLA device per core.

The traversal loop runs on one core per XLA device (XLA's own threads barely help
it), so jaxrt shards ray batches over host devices (see
:func:`jaxrt.bvh.query._over_devices`).  XLA reads the device count once, when
its CPU backend starts, from ``XLA_FLAGS``; importing jaxrt therefore adds
``--xla_force_host_platform_device_count=<cores>`` unless the flag is already set or
``JAXRT_HOST_DEVICES`` says otherwise (``JAXRT_HOST_DEVICES=1`` disables it).  If JAX
has already started its backend, the flag has no effect and everything still works
on one device.
"""

from __future__ import annotations

import os

_FLAG = "--xla_force_host_platform_device_count"
# Not set, though measured faster: ``--xla_cpu_experimental_ynn_fusion_type=`` (no
# YNNPACK library fusions) made renders take 0.70-0.82x the time in jaxlib 0.10.2,
# by letting XLA fuse the reductions itself; but XLA:CPU then miscompiled the GGX
# sampler's weight inside some fusions (tests/test_bsdfs.py's white rough conductor
# mean weight came out 0.867 instead of 0.988, 12 % of samples near 0).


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
