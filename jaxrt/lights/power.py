"""Host-side power estimates of the lights next event estimation can sample, in
luminance watts: what the ``power`` light-selection strategy weights by
(:mod:`jaxrt.lights.selection` gives the formulas).  Spots and projectors supply
their own (:func:`jaxrt.lights.spot.spot_power`, :func:`jaxrt.lights.projector.projector_power`).
Numpy, not jittable."""

from __future__ import annotations

import math

import numpy as np

from jaxrt.color import luminance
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


def _environment_mean_luminance(emitters) -> float | None:
    """Mean luminance of the environment's radiance over the sphere, or None."""
    if getattr(emitters, "constant_radiance", None) is not None:
        return float(luminance(np.asarray(emitters.constant_radiance, np.float64).reshape(3)))
    if getattr(emitters, "envmap", None) is not None:
        env = emitters.envmap
        image = np.asarray(env.image, np.float64) * np.asarray(env.scale, np.float64)
        h = image.shape[0]
        sin_theta = np.sin((np.arange(h) + 0.5) / h * math.pi)
        return float(np.average(luminance(image).mean(axis=1), weights=sin_theta))
    if getattr(emitters, "skybox", None) is not None:
        cube = emitters.skybox
        return float(luminance(np.asarray(cube.faces, np.float64) * np.asarray(cube.scale, np.float64)).mean())
    return None


def light_power(emitters, geometry, scene_radius: float | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Host-side power estimates of every light NEE can sample (see the module docstring).

    **Arguments:**

    - `emitters`: the compiled scene's ``Emitters``.
    - `geometry`: the compiled scene's ``Geometry`` (triangle areas, scene extent).
    - `scene_radius`: radius for directional lights; default half the diagonal of the
      triangles' bounding box.

    **Returns:** ``{kind name: (indices, power)}`` for the kinds present: (k,) int64
    indices within the kind and (k,) float64 power estimates in luminance watts.
    Area entries are only the emissive, non-degenerate triangles.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if emitters.area_radiance is not None:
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
        emissive = np.flatnonzero(np.any(radiance > 0, axis=-1) & (areas > 0) & (owner < 0))
        if emissive.size:
            out["area"] = (emissive, power[emissive])
    if emitters.point_intensity is not None:
        intensity = np.asarray(emitters.point_intensity, np.float64)
        factor = 1.0
        if getattr(emitters, "point_flux_factor", None) is not None:
            factor = np.asarray(emitters.point_flux_factor, np.float64)
        out["point"] = (np.arange(len(intensity)), 4 * math.pi * np.maximum(luminance(intensity), 0) * factor)
    if getattr(emitters, "spot_intensity", None) is not None:
        law_name = {code: name for name, code in FALLOFF_CODES.items()}
        y = np.maximum(luminance(np.asarray(emitters.spot_intensity, np.float64)), 0)
        inner = np.degrees(np.asarray(emitters.spot_inner, np.float64))
        outer = np.degrees(np.asarray(emitters.spot_outer, np.float64))
        laws = np.asarray(emitters.spot_falloff)
        power = [spot_power(float(y[i]), float(inner[i]), float(outer[i]), law_name[int(laws[i])]) for i in range(len(y))]
        out["spot"] = (np.arange(len(y)), np.asarray(power))
    if getattr(emitters, "projectors", None) is not None:
        out["projector"] = (np.arange(len(emitters.projectors)), np.asarray([projector_power(p) for p in emitters.projectors]))
    if emitters.directional_irradiance is not None:
        irradiance = np.asarray(emitters.directional_irradiance, np.float64)
        r = scene_radius_of(geometry) if scene_radius is None else float(scene_radius)
        out["directional"] = (np.arange(len(irradiance)), math.pi * r * r * np.maximum(luminance(irradiance), 0))
    mean_radiance = _environment_mean_luminance(emitters)
    if mean_radiance is not None:
        r = scene_radius_of(geometry) if scene_radius is None else float(scene_radius)
        out["environment"] = (np.zeros(1, np.int64), np.array([4 * math.pi**2 * r * r * max(mean_radiance, 0.0)]))
    return out
