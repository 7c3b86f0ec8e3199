"""Fit configs: read a YAML file (or a mapping), apply ``key=value`` overrides and
validate everything, the scene and the target included, before the first render.

The format is documented in ``docs/fitting.md``.  Every problem raises a
:class:`~jaxrt.errors.JaxrtInputError` naming the config file and the key path
(``parameters.emitters[0].intensity.init``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jaxrt.config_reader import ConfigReader as _Reader
from jaxrt.config_reader import read_config_source
from jaxrt.errors import JaxrtInputError
from jaxrt.image_io import read_image
from jaxrt.limits import MAX_SEED
from jaxrt.scene.compile import compile_scene
from jaxrt.scene.load import load_description
from jaxrt.scene.parameters import Parameter, check_in_range, parameter_table, resolve
from jaxrt.scene.types import CompiledScene

#: Top-level keys of a fit config.
FIT_KEYS = (
    "name", "description", "scene", "target", "parameters", "solver", "spp", "spp_max", "max_steps",
    "seed", "loss", "mask", "downscale", "learning_rate", "rtol", "atol", "jacobian_samples", "derivatives",
    "stage_exit",
)
SOLVERS = ("levenberg-marquardt", "gauss-newton", "dogleg", "bfgs", "adam")
LEAST_SQUARES_SOLVERS = ("levenberg-marquardt", "gauss-newton", "dogleg")
LOSSES = ("l2", "relative-l2", "l1")
DERIVATIVES = ("auto", "forward", "reverse")
#: Above this many fitted scalars `derivatives: auto` takes reverse mode (first-order
#: solvers): a forward-mode pass carries one tangent per scalar, an adjoint pass costs
#: about 3.4 renders whatever their number; they cross near 50 scalars
#: (experiments/bench_fit_modes.py, experiments/results/fitting.md).
FORWARD_MAX_SCALARS = 48
#: A least-squares solver's Jacobian has one forward-mode tangent per scalar.
LEAST_SQUARES_MAX_SCALARS = 64
_NAME = re.compile(r"[A-Za-z0-9._=+-]+")


@dataclasses.dataclass(frozen=True)
class FitParameter:
    """A fitted parameter: the scene's :class:`~jaxrt.scene.parameters.Parameter`,
    the name the config used, its start value and the bounds the fit keeps it in
    (None: unbounded on that side)."""

    parameter: Parameter
    key: str
    init: np.ndarray
    lower: float | None
    upper: float | None


@dataclasses.dataclass(frozen=True)
class FitConfig:
    """A validated fit problem (see ``docs/fitting.md`` for each key's meaning)."""

    name: str
    file: str | None
    scene_file: str
    scene: CompiledScene
    target: np.ndarray  # (H, W, 3) float32 linear radiance, at the rendered film size
    weight: np.ndarray  # (H, W) float32: 1 where the mask counts, else 0
    parameters: tuple[FitParameter, ...]
    solver: str
    spp: int
    spp_max: int
    max_steps: int
    seed: int
    loss: str
    learning_rate: float
    jacobian_samples: str  # "independent" or "shared" (jaxrt.fitting.objective)
    stage_exit: str  # "noise" or "tolerance" (jaxrt.fitting.solve.SETTLE_FRACTION)
    derivatives: str  # "forward" or "reverse", resolved from the config's auto
    rtol: float
    atol: float
    downscale: int


def _apply_overrides(r: _Reader, raw: dict, overrides: Iterable) -> None:
    """``key=value`` strings or (key, value) pairs; a key is a top-level key or
    ``parameters.NAME.init|lower|upper``."""
    for item in overrides:
        if isinstance(item, str):
            if "=" not in item:
                raise JaxrtInputError(f"expected KEY=VALUE (e.g. spp=8), got {item!r}", key=item)
            key, text = (s.strip() for s in item.split("=", 1))
            try:
                value = yaml.safe_load(text)
            except yaml.YAMLError as e:
                raise JaxrtInputError(f"cannot parse the value: {' '.join(str(e).split())}", key=key) from None
        else:
            key, value = item
        if key.startswith("parameters."):
            name, _, field = key[len("parameters."):].rpartition(".")
            if field not in ("init", "lower", "upper") or not name:
                raise r.error(key, "a parameter override is parameters.NAME.init, .lower or .upper")
            params = raw.setdefault("parameters", {})
            if not isinstance(params, dict):
                raise r.error("parameters", "expected a mapping of parameter names")
            spec = params.get(name, {})
            params[name] = dict(spec) if isinstance(spec, Mapping) else {"init": spec}
            params[name][field] = value
        elif key in FIT_KEYS:
            raw[key] = value
        else:
            raise r.error(key, f"unknown key '{key}'; allowed keys: {', '.join(FIT_KEYS)}")


def _vector(r: _Reader, v: Any, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(v, np.float64)
    except (TypeError, ValueError):
        raise r.error(key, f"expected a number or a list of numbers of shape {shape}, got {v!r}") from None
    if a.dtype == object or not np.all(np.isfinite(a)):
        raise r.error(key, f"expected finite numbers, got {v!r}")
    if a.shape != shape:
        if a.shape in ((), (3,)) and shape[-1:] == (3,):
            return np.broadcast_to(a, shape).copy()  # a grey or one colour for every texel
        raise r.error(key, f"expected shape {shape}, got {a.shape} ({v!r})")
    return a


def _read_target(r: _Reader, path: Path, key: str, height: int, width: int, downscale: int) -> np.ndarray:
    if not path.is_file():
        raise r.error(key, f"{key} image does not exist: {path}")
    linear = path.suffix.lower() in (".exr", ".hdr")
    if key == "target" and not linear:
        # An 8-bit image is display-encoded and clipped, not radiance.
        raise r.error(key, f"expected a linear-radiance image (.exr or .hdr), got {path.name}")
    try:
        image = read_image(path) if linear else read_image(path, transfer="linear")
    except JaxrtInputError as e:
        raise r.error(key, e.message) from None
    image = np.asarray(image, np.float32)
    expected = (height * downscale, width * downscale)
    if image.shape[:2] != expected:
        raise r.error(key, f"{key} is {image.shape[1]}x{image.shape[0]} pixels; expected the scene's film, "
                           f"{expected[1]}x{expected[0]}")
    if not np.all(np.isfinite(image)):
        raise r.error(key, f"{key} has NaN or infinite pixels")
    if downscale > 1:
        image = image.reshape(height, downscale, width, downscale, 3).mean(axis=(1, 3))
    return image


def _check_spot_cones(r: _Reader, scene: CompiledScene, table: dict[str, Parameter],
                      fitted: list[FitParameter]) -> None:
    """A spot's inner angle must stay below its outer one: refuse starts that cross,
    and keep a fitted inner angle below a fixed outer one."""
    by_name = {f.parameter.name: i for i, f in enumerate(fitted)}
    for f in list(fitted):
        name = f.parameter.name
        if not (name.endswith("inner_angle") or name.endswith("beam_width")):
            continue
        outer_name = name.replace("inner_angle", "outer_angle").replace("beam_width", "cutoff_angle")
        if outer_name in by_name:
            outer = fitted[by_name[outer_name]].init
            if not np.all(f.init < outer):
                raise r.error(f"parameters.{f.key}.init", f"the inner angle ({float(f.init):g}) must be below the "
                                                          f"outer angle's init ({float(outer):g})")
        else:
            outer = float(table[outer_name].get(scene.scene))
            if not np.all(f.init < outer):
                raise r.error(f"parameters.{f.key}.init", f"the inner angle ({float(f.init):g}) must be below the "
                                                          f"spot's outer angle ({outer:g})")
            if f.upper is None or f.upper > outer:
                fitted[fitted.index(f)] = dataclasses.replace(f, upper=outer)


def load_fit_config(source: str | Path | Mapping, overrides: Iterable = ()) -> FitConfig:
    """Read, override and validate a fit config.

    **Arguments:** `source`: a YAML file (relative paths resolve against its folder) or
    a mapping (paths resolve against the current directory); `overrides`:
    ``"key=value"`` strings or (key, value) pairs.

    **Returns:** a :class:`FitConfig` with the scene loaded and the target read.

    **Raises:** :class:`~jaxrt.errors.JaxrtInputError` naming the file and key.
    """
    file, base, raw = read_config_source(source, "fit config")
    r = _Reader(file, "<fit config>")
    if not isinstance(raw, dict):
        raise r.error("", f"a fit config must be a mapping with keys {', '.join(FIT_KEYS)}")
    _apply_overrides(r, raw, overrides)
    r.mapping(raw, "", FIT_KEYS)
    for k in ("scene", "target", "parameters"):
        if k not in raw:
            raise r.error(k, f"missing required key '{k}'")
    name = raw.get("name", Path(file).stem if file else "fit")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise r.error("name", f"expected a name of letters, digits and . _ = + -, got {name!r}")

    solver = r.choice(raw.get("solver", "gauss-newton"), "solver", SOLVERS)
    default_samples = "independent" if solver in ("gauss-newton", "adam") else "shared"
    jacobian_samples = r.choice(raw.get("jacobian_samples", default_samples), "jacobian_samples",
                                ("independent", "shared"))
    if jacobian_samples == "independent" and solver not in ("gauss-newton", "adam"):
        raise r.error("jacobian_samples", f"{solver} compares predicted with actual decrease, which needs the "
                                          "Jacobian of the same samples; use shared, or solver gauss-newton")
    loss = r.choice(raw.get("loss", "l2"), "loss", LOSSES)
    if loss == "l1" and solver in LEAST_SQUARES_SOLVERS:
        raise r.error("loss", f"loss l1 is not a least-squares loss; use solver bfgs or adam, not {solver}")
    spp = r.int(raw.get("spp", 4), "spp", 1)
    spp_max = r.int(raw.get("spp_max", max(spp, 64) if solver in LEAST_SQUARES_SOLVERS else spp), "spp_max", spp)
    max_steps = r.int(raw.get("max_steps", 100 if solver != "adam" else 400), "max_steps", 1)
    seed = r.int(raw.get("seed", 0), "seed", 0, MAX_SEED)
    downscale = r.int(raw.get("downscale", 1), "downscale", 1)
    learning_rate = r.number(raw.get("learning_rate", 0.05), "learning_rate")
    rtol = r.number(raw.get("rtol", 1e-4), "rtol")
    atol = r.number(raw.get("atol", 1e-6), "atol")
    stage_exit = r.choice(raw.get("stage_exit", "noise"), "stage_exit", ("noise", "tolerance"))

    if not isinstance(raw["scene"], str):
        raise r.error("scene", f"expected a scene file path, got {raw['scene']!r}")
    scene_file = (base / Path(raw["scene"]).expanduser()).resolve()
    if not scene_file.is_file():
        raise r.error("scene", f"scene file does not exist: {scene_file}")
    # One parse and one build: the film is shrunk in the description before compiling.
    desc = load_description(scene_file)
    width, height = desc.film.width, desc.film.height
    if width % downscale or height % downscale:
        raise r.error("downscale", f"the film ({width}x{height}) is not a whole multiple of {downscale}")
    film = dataclasses.replace(desc.film, width=width // downscale, height=height // downscale)
    scene = compile_scene(dataclasses.replace(desc, film=film))
    if scene.spec.integrator != "path":
        raise r.error("scene", f"fitting needs the path integrator; the scene's is {scene.spec.integrator!r}")

    if not isinstance(raw["target"], str):
        raise r.error("target", f"expected an image file path, got {raw['target']!r}")
    h, w = scene.spec.height, scene.spec.width
    target = _read_target(r, (base / raw["target"]).resolve(), "target", h, w, downscale)
    weight = np.ones((h, w), np.float32)
    if "mask" in raw:
        if not isinstance(raw["mask"], str):
            raise r.error("mask", f"expected an image file path, got {raw['mask']!r}")
        mask = _read_target(r, (base / raw["mask"]).resolve(), "mask", h, w, downscale)
        weight = (mask.max(axis=-1) > 0).astype(np.float32)
        if not weight.any():
            raise r.error("mask", "the mask selects no pixel")

    table = parameter_table(scene)
    params_raw = raw["parameters"]
    if not isinstance(params_raw, Mapping) or not params_raw:
        raise r.error("parameters", "expected a mapping from parameter name to {init: value}")
    fitted: list[FitParameter] = []
    seen: dict[str, str] = {}
    for pname, spec in params_raw.items():
        key = f"parameters.{pname}"
        try:
            p = resolve(table, str(pname), where=key)
        except JaxrtInputError as e:
            raise r.error(key, e.message) from None
        if p.name in seen:
            raise r.error(key, f"names the same parameter as parameters.{seen[p.name]}")
        seen[p.name] = str(pname)
        if not isinstance(spec, Mapping):
            spec = {"init": spec}
        r.mapping(spec, key, ("init", "lower", "upper"))
        if "init" not in spec:
            raise r.error(key, "missing required key 'init'")
        init = _vector(r, spec["init"], f"{key}.init", p.shape)
        try:
            check_in_range(p, init, f"{key}.init")
        except JaxrtInputError as e:
            raise r.error(f"{key}.init", e.message) from None
        lower = r.number(spec["lower"], f"{key}.lower", positive=False) if "lower" in spec else p.lower
        upper = r.number(spec["upper"], f"{key}.upper", positive=False) if "upper" in spec else p.upper
        if p.lower is not None and lower is not None and lower < p.lower:
            raise r.error(f"{key}.lower", f"{p.name} cannot go below {p.lower:g} ({p.unit}); got {lower:g}")
        if p.upper is not None and upper is not None and upper > p.upper:
            raise r.error(f"{key}.upper", f"{p.name} cannot go above {p.upper:g} ({p.unit}); got {upper:g}")
        if lower is not None and upper is not None and not lower < upper:
            raise r.error(key, f"lower ({lower:g}) must be below upper ({upper:g})")
        if (lower is not None and np.any(init <= lower)) or (upper is not None and np.any(init >= upper)):
            raise r.error(f"{key}.init", f"init {init.tolist()} must lie strictly inside the bounds "
                                         f"({lower if lower is not None else '-inf'}, "
                                         f"{upper if upper is not None else 'inf'})")
        current = np.asarray(p.get(scene.scene), np.float64)
        if p.emitter and p.positive and not np.any(current > 0):
            raise r.error(key, f"{p.name} is black in the scene file, so next event estimation never samples it "
                               "(its selection weight is built from the file); give it a non-zero value there")
        fitted.append(FitParameter(p, str(pname), init, lower, upper))
    _check_spot_cones(r, scene, table, fitted)
    derivatives = _derivatives(r, raw.get("derivatives", "auto"), solver, sum(f.init.size for f in fitted))
    return FitConfig(
        name=name, file=file, scene_file=str(scene_file), scene=scene, target=target, weight=weight,
        parameters=tuple(fitted), solver=solver, spp=spp, spp_max=spp_max, max_steps=max_steps, seed=seed,
        loss=loss, learning_rate=learning_rate, jacobian_samples=jacobian_samples, rtol=rtol, atol=atol, downscale=downscale,
        derivatives=derivatives, stage_exit=stage_exit,
    )


def _derivatives(r: _Reader, value, solver: str, scalars: int) -> str:
    """Forward mode for least squares and for few scalars, reverse mode for many."""
    mode = r.choice(value, "derivatives", DERIVATIVES)
    if solver in LEAST_SQUARES_SOLVERS:
        if mode == "reverse":
            raise r.error("derivatives", f"{solver} needs the Jacobian, which is built in forward mode; "
                                         "reverse mode serves the first-order solvers bfgs and adam")
        if scalars > LEAST_SQUARES_MAX_SCALARS:
            raise r.error("parameters", f"{scalars} fitted scalars would need a Jacobian of {scalars} forward-mode "
                                        f"tangents per step (at most {LEAST_SQUARES_MAX_SCALARS}); use solver adam "
                                        "or bfgs, which differentiate in reverse mode")
        return "forward"
    if mode == "auto":
        return "forward" if scalars <= FORWARD_MAX_SCALARS else "reverse"
    return mode
