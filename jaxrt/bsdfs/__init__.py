"""BSDFs in the local shading frame: pure, batched, jittable, differentiable.

Each material kind is a module with ``eval(params, wi, wo)``, ``pdf(params, wi, wo)``
and ``sample(params, wi, u_lobe, u) -> BSDFSample``; the conventions they share
(radiance transport, delta lobes, failed samples, gradients) are documented in
:mod:`jaxrt.bsdfs.bsdf_sample`.  :data:`BY_KIND` maps the material table's kinds to
their modules.

- :mod:`~jaxrt.bsdfs.fresnel`: dielectric and conductor Fresnel reflectance.
- :mod:`~jaxrt.bsdfs.microfacet`: GGX D, Smith G1 / G, visible-normal sampling.
- :mod:`~jaxrt.bsdfs.beckmann`: the same for Beckmann (exact Smith, exact VNDF sampling).
- :mod:`~jaxrt.bsdfs.distribution`: the per-row choice of distribution and shadowing.
- :mod:`~jaxrt.bsdfs.specular_albedo`: host-side rough-interface albedo tables (Mitsuba's roughplastic).
- :mod:`~jaxrt.bsdfs.diffuse`: Lambertian.
- :mod:`~jaxrt.bsdfs.conductor`: the ``conductor`` kind, dispatching per row to
  :mod:`~jaxrt.bsdfs.smooth_conductor` (mirror) or :mod:`~jaxrt.bsdfs.rough_conductor` (GGX).
- :mod:`~jaxrt.bsdfs.dielectric`: smooth glass (reflection / refraction / TIR).
- :mod:`~jaxrt.bsdfs.plastic`: the ``plastic`` kind, a diffuse base under a dielectric
  coat that is a delta mirror (smooth rows) or a GGX lobe (rough rows).
"""

from jaxrt.bsdfs import conductor, dielectric, diffuse, fresnel, microfacet, plastic, rough_conductor, smooth_conductor
from jaxrt.bsdfs.bsdf_sample import BSDFSample

BY_KIND = {"diffuse": diffuse, "conductor": conductor, "dielectric": dielectric, "plastic": plastic}


def check_supported(material_kinds: tuple[str, ...]) -> None:
    """Raise ``NotImplementedError`` naming the material kinds that have no BSDF module."""
    missing = [k for k in material_kinds if k not in BY_KIND]
    if missing:
        raise NotImplementedError(
            f"the path integrator has no BSDF for material kind(s) {', '.join(missing)} yet"
        )


__all__ = [
    "BSDFSample",
    "BY_KIND",
    "check_supported",
    "conductor",
    "dielectric",
    "diffuse",
    "fresnel",
    "microfacet",
    "plastic",
    "rough_conductor",
    "smooth_conductor",
]
