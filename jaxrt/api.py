"""The Python entry points: load a scene, render it, save the image."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from jaxrt.bvh.build import DEFAULT_LEAF_SIZE
from jaxrt.image_io import write_image
from jaxrt.scene.compile import compile_scene
from jaxrt.scene.load import load_description
from jaxrt.scene.types import CompiledScene


def load_scene(
    source: str | Path | Mapping,
    *,
    spp: int | None = None,
    width: int | None = None,
    height: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    leaf_size: int = DEFAULT_LEAF_SIZE,
    accel: str = "auto",
) -> CompiledScene:
    """Load a YAML scene (or an equivalent mapping) and compile it for rendering.

    `spp`, `width`, `height` override the scene's film; `overrides` sets any other key
    path (``{"camera.fov": 30}``).  Raises :class:`jaxrt.errors.SceneError` naming the
    file and key for invalid input.  `leaf_size` and `accel` choose the ray-query
    structure (:func:`jaxrt.scene.compile.compile_scene`).
    """
    merged = dict(overrides or {})
    for key, value in (("film.spp", spp), ("film.width", width), ("film.height", height)):
        if value is not None:
            merged[key] = value
    desc = load_description(source, overrides=merged or None)
    return compile_scene(desc, leaf_size=leaf_size, accel=accel)


def save_image(
    path: str | Path,
    result,
    *,
    scene_file: str = "",
    exposure: float = 0.0,
    transfer: str = "srgb",
    gamma: float = 2.2,
) -> None:
    """Write a :class:`~jaxrt.progressive.RenderResult`: EXR (linear float32, with spp,
    seed, timings and the scene in its header, and the per-pixel variance of the
    estimate as a second layer, ``variance.R/G/B``, NaN at 1 spp where it is
    unknown), Radiance HDR, or PNG, encoded by `transfer` (``"srgb"``: the IEC
    61966-2-1 piecewise curve; ``"gamma"``: x^(1/`gamma`); ``"linear"``: none) after
    `exposure` in stops."""

    meta = dict(result.metadata(), scene=str(scene_file))
    write_image(
        path, result.image, meta, extra_channels={"variance": result.variance},
        exposure=exposure, transfer=transfer, gamma=gamma,
    )  # fmt: skip
