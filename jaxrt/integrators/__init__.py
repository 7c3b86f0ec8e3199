"""Integrators by name: each maps camera rays to radiance estimates.

An integrator is ``radiance(scene, spec, key, sample, pixels, origins, directions,
t_min) -> (L (n, 3), counters)``, pure and jittable with `spec` static; `counters` is
a dict of int32 scalars for the pass (always ``"rays"``; the path tracer adds
``"rr_terminated"``).
"""

from jaxrt.integrators.ambient_occlusion import ao_radiance, normals_radiance
from jaxrt.integrators.path import path_radiance

INTEGRATORS = {"ao": ao_radiance, "normals": normals_radiance, "path": path_radiance}

__all__ = ["INTEGRATORS"]
