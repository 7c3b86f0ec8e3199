"""Host-side power estimates of the lights next event estimation can sample, in
luminance watts: what the ``power`` light-selection strategy weights by
(:mod:`jaxrt.lights.selection` gives the formulas).  Each kind's estimate is a
function of :data:`ESTIMATES`; spots, projectors and environment maps supply their own
pieces (:func:`jaxrt.lights.spot.spot_power`, :func:`jaxrt.lights.projector.projector_power`,
:func:`jaxrt.lights.envmap.envmap_mean_luminance`, :func:`jaxrt.lights.cubemap.cube_mean_luminance`).
Numpy, not jittable."""

from __future__ import annotations

import math

import numpy as np

from jaxrt.color import luminance
from jaxrt.lights.cubemap import cube_mean_luminance
from jaxrt.lights.envmap import envmap_mean_luminance
from jaxrt.lights.projector import projector_power
from jaxrt.lights.spot import FALLOFF_CODES, spot_power

__all__ = ["light_power", "primitive_areas", "scene_radius_of"]


def _triangle_areas(vertices: np.ndarray) -> np.ndarray:
    c = np.cross(vertices[:, 1] - vertices[:, 0], vertices[:, 2] - vertices[:, 0])
    return 0.5 * np.linalg.norm(c, axis=-1)


def primitive_areas(geometry) -> np.ndarray:
    """(N + S + K,) areas of the triangles, then of the analytic spheres (4 pi r^2),
    then of the analytic disks (pi |a_u x a_v|)."""
    areas = _triangle_areas(np.asarray(geometry.vertices, np.float64))
    if getattr(geometry, "sphere_radius", None) is not None:
        r = np.asarray(geometry.sphere_radius, np.float64)
        areas = np.concatenate([areas, 4 * math.pi * r * r])
    if getattr(geometry, "disk_axes", None) is not None:
        axes = np.asarray(geometry.disk_axes, np.float64)
        areas = np.concatenate([areas, math.pi * np.linalg.norm(np.cross(axes[:, 0], axes[:, 1]), axis=-1)])
    return areas


def scene_radius_of(geometry) -> float:
    """Half the diagonal of the bounding box of the triangles and analytic spheres
    and disks."""
    flat = np.asarray(geometry.vertices, np.float64).reshape(-1, 3)
    lo, hi = flat.min(0), flat.max(0)
    if getattr(geometry, "sphere_radius", None) is not None:
        c = np.asarray(geometry.sphere_center, np.float64)
        r = np.asarray(geometry.sphere_radius, np.float64)[:, None]
        lo, hi = np.minimum(lo, (c - r).min(0)), np.maximum(hi, (c + r).max(0))
    if getattr(geometry, "disk_axes", None) is not None:
        c = np.asarray(geometry.disk_center, np.float64)
        axes = np.asarray(geometry.disk_axes, np.float64)
        # The disk's box: its centre plus |x a_u + y a_v| <= |a_u| + |a_v| per axis.
        r = np.abs(axes[:, 0]) + np.abs(axes[:, 1])
        lo, hi = np.minimum(lo, (c - r).min(0)), np.maximum(hi, (c + r).max(0))
    return 0.5 * float(np.linalg.norm(hi - lo))


def _area_and_sphere_power(emitters, geometry, radius):
    """Emissive triangles and disks: ``Y(L) A pi``, doubled when two-sided; a sphere
    light, the sum over its primitives."""
    out = {}
    if emitters.area_radiance is None:
        return out
    radiance = np.asarray(emitters.area_radiance, np.float64)
    areas = primitive_areas(geometry)
    sides = np.where(np.asarray(emitters.area_two_sided, bool), 2.0, 1.0)
    power = np.maximum(luminance(radiance), 0) * areas * math.pi * sides
    owner = np.full(len(areas), -1)
    if getattr(emitters, "sphere_of_triangle", None) is not None:
        owner = np.asarray(emitters.sphere_of_triangle)
        n_spheres = int(np.shape(emitters.sphere_radius)[0])
        sphere_power = np.bincount(owner[owner >= 0], weights=power[owner >= 0], minlength=n_spheres)
        out["sphere"] = (np.arange(n_spheres), sphere_power)
    # An emitter of zero radiance keeps its slots (of weight 0), so that setting a
    # radiance to zero changes no array's shape and no compiled program.
    if getattr(emitters, "area_emitter", None) is not None:
        is_emitter = np.asarray(emitters.area_emitter) >= 0
    else:
        is_emitter = np.any(radiance > 0, axis=-1)
    emissive = np.flatnonzero(is_emitter & (areas > 0) & (owner < 0))
    if emissive.size:
        out["area"] = (emissive, power[emissive])
    return out


def _point_power(emitters, geometry, radius):
    """``4 pi Y(I)``, times an IES profile's flux factor."""
    if emitters.point_intensity is None:
        return {}
    intensity = np.asarray(emitters.point_intensity, np.float64)
    factor = 1.0
    if getattr(emitters, "point_flux_factor", None) is not None:
        factor = np.asarray(emitters.point_flux_factor, np.float64)
    return {"point": (np.arange(len(intensity)), 4 * math.pi * np.maximum(luminance(intensity), 0) * factor)}


def _spot_power(emitters, geometry, radius):
    """``Y(I)`` times the integral of the falloff (and an IES profile) over the sphere."""
    if getattr(emitters, "spot_intensity", None) is None:
        return {}
    law_name = {code: name for name, code in FALLOFF_CODES.items()}
    y = np.maximum(luminance(np.asarray(emitters.spot_intensity, np.float64)), 0)
    inner = np.degrees(np.asarray(emitters.spot_inner, np.float64))
    outer = np.degrees(np.asarray(emitters.spot_outer, np.float64))
    laws = np.asarray(emitters.spot_falloff)
    profiles = getattr(emitters, "spot_ies", None) or (None,) * len(y)
    power = [spot_power(float(y[i]), float(inner[i]), float(outer[i]), law_name[int(laws[i])], profiles[i])
             for i in range(len(y))]
    return {"spot": (np.arange(len(y)), np.asarray(power))}


def _projector_power(emitters, geometry, radius):
    if getattr(emitters, "projectors", None) is None:
        return {}
    return {"projector": (np.arange(len(emitters.projectors)), np.asarray([projector_power(p) for p in emitters.projectors]))}


def _directional_power(emitters, geometry, radius):
    """``Y(E) pi r^2``: the power crossing the disc the scene presents to the light."""
    if emitters.directional_irradiance is None:
        return {}
    irradiance = np.asarray(emitters.directional_irradiance, np.float64)
    r = radius()
    return {"directional": (np.arange(len(irradiance)), math.pi * r * r * np.maximum(luminance(irradiance), 0))}


def _environment_power(emitters, geometry, radius):
    """``Y(L) 4 pi^2 r^2`` of the environment's mean luminance (pbrt's infinite light)."""
    if getattr(emitters, "constant_radiance", None) is not None:
        mean_radiance = float(luminance(np.asarray(emitters.constant_radiance, np.float64).reshape(3)))
    elif getattr(emitters, "envmap", None) is not None:
        mean_radiance = envmap_mean_luminance(emitters.envmap)
    elif getattr(emitters, "skybox", None) is not None:
        mean_radiance = cube_mean_luminance(emitters.skybox)
    else:
        return {}
    r = radius()
    return {"environment": (np.zeros(1, np.int64), np.array([4 * math.pi**2 * r * r * max(mean_radiance, 0.0)]))}


# Each kind's estimate, asked in turn; a kind the scene lacks answers nothing.
ESTIMATES = (_area_and_sphere_power, _point_power, _spot_power, _projector_power, _directional_power, _environment_power)


def light_power(emitters, geometry, scene_radius: float | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Host-side power estimates of every light NEE can sample (see the module docstring).

    **Arguments:**

    - `emitters`: the compiled scene's ``Emitters``.
    - `geometry`: the compiled scene's ``Geometry`` (triangle areas, scene extent).
    - `scene_radius`: radius for directional lights and the environment; default half
      the diagonal of the scene's bounding box.

    **Returns:** ``{kind name: (indices, power)}`` for the kinds present: (k,) int64
    indices within the kind and (k,) float64 power estimates in luminance watts.
    Area entries are only the emissive, non-degenerate triangles.
    """

    def radius() -> float:
        return scene_radius_of(geometry) if scene_radius is None else float(scene_radius)

    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for estimate in ESTIMATES:
        out.update(estimate(emitters, geometry, radius))
    return out
