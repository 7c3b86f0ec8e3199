"""Light sampling for next event estimation.

- :mod:`jaxrt.lights.area`: points on emissive triangles uniformly by area, and the
  area-to-solid-angle pdf conversion.
- :mod:`jaxrt.lights.selection`: which light to sample (power-proportional or
  uniform), with the selection pmf for MIS.
"""

from jaxrt.lights.area import area_to_solid_angle_pdf, sample_triangle, triangle_area, triangle_to_square
from jaxrt.lights.selection import (
    AREA,
    DIRECTIONAL,
    ENVIRONMENT,
    LIGHT_KIND_NAMES,
    POINT,
    PROJECTOR,
    SPHERE,
    SPOT,
    LightTable,
    build_light_table,
    light_pmf,
    light_pmf_of_sphere_triangle,
    light_pmf_of_triangle,
    select_light,
    select_light_at,
    selection_scale,
)

__all__ = [
    "area_to_solid_angle_pdf",
    "sample_triangle",
    "triangle_area",
    "triangle_to_square",
    "AREA",
    "DIRECTIONAL",
    "ENVIRONMENT",
    "SPHERE",
    "SPOT",
    "PROJECTOR",
    "LIGHT_KIND_NAMES",
    "POINT",
    "LightTable",
    "build_light_table",
    "light_pmf",
    "light_pmf_of_sphere_triangle",
    "light_pmf_of_triangle",
    "select_light",
    "select_light_at",
    "selection_scale",
]
