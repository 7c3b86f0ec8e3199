"""Integrators by name: each maps camera rays to radiance estimates.

An integrator is ``radiance(scene, spec, key, sample, pixels, origins, directions,
t_min) -> (L (n, 3), rays_traced ())``, pure and jittable with `spec` static.
"""

from jaxrt.integrators.ambient_occlusion import ao_radiance, normals_radiance

INTEGRATORS = {"ao": ao_radiance, "normals": normals_radiance}

__all__ = ["INTEGRATORS"]
