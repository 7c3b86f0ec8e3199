"""Experiment configs: load a YAML file, apply command-line overrides and sweeps, and
validate everything before a single sample is rendered.

An experiment compares estimator *strategies* (sets of the path integrator's keys:
MIS heuristic, Russian-roulette policy, light selection, ...) on one scene, at several
sample budgets, with independent repetitions.  The format is documented in
``configs/README.md``.  Every problem is raised as a
:class:`~jaxrt.errors.JaxrtInputError` naming the config file and the key path
(``strategies[1].mis``), so a typo costs a second, not a long render.

Overrides are ``key.path=value`` strings.  A key path is a config key (``spp``,
``film.width``, ``reference.spp``), a strategy key (``strategies[2].rr_p``), or a bare
path-integrator key (``rr_p``), which applies to every strategy.  A comma-separated
value on a strategy key is a *sweep*: each strategy it applies to becomes one strategy
per value (``rr_p=0.1,0.3,0.5``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from jaxrt.config_reader import ConfigReader as _Reader
from jaxrt.config_reader import read_config_source
from jaxrt.errors import JaxrtInputError
from jaxrt.limits import MAX_SEED

#: Top-level keys of an experiment config.
CONFIG_KEYS = (
    "name", "description", "scene", "film", "spp", "seconds", "repetitions", "seed",
    "reference", "eps", "strategies", "target_relmse", "baseline", "technique_images",
)
#: Keys of the path integrator that a strategy may set (docs/scene-format.md).
STRATEGY_KEYS = (
    "max_depth", "mis", "mis_beta", "rr", "rr_p", "rr_depth", "light_selection", "env_sampling",
    "env_compensation", "nee_samples", "technique",
)

_NAME = re.compile(r"[A-Za-z0-9._=+-]+")
_STRATEGY_PATH = re.compile(r"strategies\[(\d+)\]\.([A-Za-z_]+)")


@dataclasses.dataclass(frozen=True)
class Strategy:
    """One estimator configuration: `name` (file-name safe) and `integrator`, the
    path-integrator keys it sets (``{"mis": "power", "mis_beta": 2}``)."""

    name: str
    integrator: dict

    def overrides(self) -> dict:
        """The scene overrides that select this strategy (``integrator.*`` keys)."""
        return {"integrator.type": "path", **{f"integrator.{k}": v for k, v in self.integrator.items()}}


@dataclasses.dataclass(frozen=True)
class Budget:
    """A sample budget: `kind` is ``"spp"`` (samples per pixel, an int) or
    ``"seconds"`` (render wall time, passes are added until it is used)."""

    kind: str
    value: float

    @property
    def label(self) -> str:
        """File-name label: ``4`` for 4 spp, ``0.5s`` for half a second."""
        return str(int(self.value)) if self.kind == "spp" else f"{self.value:g}s"


def image_name(strategy: str, budget: Budget, repetition: int) -> str:
    """Path of a repetition's image inside the results folder."""
    return f"images/{strategy}_{budget.label}_r{repetition}.exr"


def technique_image_name(strategy: str, technique: str) -> str:
    """Path of a strategy's per-technique image (`technique` nee or bsdf) in the results folder."""
    return f"images/technique_{strategy}_{technique}.exr"


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment.

    - `name`; `file`: the config file (None for a mapping); `scene`: absolute scene path.
    - `width`, `height`: film override in pixels (None keeps the scene's).
    - `budgets`: :class:`Budget` list; `repetitions`; `seed`: repetition r uses
      ``seed + r`` for every strategy (common random numbers).
    - `reference`: ``{"spp": N, "seed": S, "strategy": name}`` or ``{"file": path}``.
    - `eps`: relMSE's denominator offset (radiance^2 units); `target_relmse` or None.
    - `strategies`: :class:`Strategy` list, sweeps expanded.
    - `baseline`: the strategy every other one is compared with, paired by
      repetition (default the first).
    - `resolved`: the config as a plain mapping, after overrides and sweeps, with
      absolute paths (written to the results folder as ``config.yaml``).
    """

    name: str
    file: str | None
    scene: Path
    width: int | None
    height: int | None
    budgets: list
    repetitions: int
    seed: int
    reference: dict
    eps: float
    target_relmse: float | None
    strategies: list
    resolved: dict
    baseline: str = ""
    technique_images: tuple = ()


# --------------------------------------------------------------------------------------
# reading values


# --------------------------------------------------------------------------------------
# overrides and sweeps


def parse_override(text: str) -> tuple[str, Any, bool]:
    """Split ``key.path=value`` into (key path, value, is_sweep).  The value is read as
    YAML; a comma-separated value not in brackets is a sweep and comes back as a list."""
    if "=" not in text:
        raise JaxrtInputError(f"expected KEY=VALUE (e.g. rr_p=0.3 or spp=1,2,4), got {text!r}", key=text)
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        if "," in raw and not raw.startswith(("[", "{")):
            return key, [yaml.safe_load(item.strip()) for item in raw.split(",")], True
        return key, yaml.safe_load(raw), False
    except yaml.YAMLError as e:
        raise JaxrtInputError(f"cannot parse the value: {' '.join(str(e).split())}", key=key) from None


def _set_path(reader: _Reader, raw: dict, key: str, value: Any) -> None:
    node = raw
    parts = key.split(".")
    for part in parts[:-1]:
        if part not in CONFIG_KEYS and node is raw:
            raise reader.error(key, f"unknown key '{part}'; allowed keys: {', '.join(CONFIG_KEYS)}")
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise reader.error(key, "override path does not exist ('{part}' is not a mapping)")
    node[parts[-1]] = value


def _apply_overrides(reader: _Reader, raw: dict, overrides: Iterable) -> list[tuple[str, int | None, list]]:
    """Apply plain overrides to `raw` in place; return the sweeps as
    (strategy key, strategy index or None for all, values), to expand after naming."""
    sweeps = []
    for item in overrides:
        key, value, sweep = parse_override(item) if isinstance(item, str) else (*item, False)
        m = _STRATEGY_PATH.fullmatch(key)
        target = None
        if m:
            index, key = int(m.group(1)), m.group(2)
            strategies = raw.get("strategies")
            if not isinstance(strategies, list) or index >= len(strategies):
                raise reader.error(f"strategies[{index}]", "override names a strategy that does not exist")
            target = index
        elif key.split(".")[0] not in STRATEGY_KEYS:
            if sweep and key not in ("spp", "seconds"):
                raise reader.error(key, "only strategy keys can be swept (e.g. rr_p=0.1,0.5); "
                                   f"allowed: {', '.join(STRATEGY_KEYS)}")
            _set_path(reader, raw, key, value)
            continue
        if key not in STRATEGY_KEYS:
            raise reader.error(key, f"unknown strategy key; allowed keys: {', '.join(STRATEGY_KEYS)}")
        if sweep:
            sweeps.append((key, target, value))
            continue
        strategies = raw.get("strategies")
        if not isinstance(strategies, list):
            raise reader.error("strategies", "expected a list of strategies to apply the override to")
        for i, s in enumerate(strategies):
            if (target is None or i == target) and isinstance(s, dict):
                s[key] = value
    return sweeps


def _label(keys: Mapping) -> str:
    """A strategy's default name, built from its keys: ``mis=power+mis_beta=2``."""
    return "+".join(f"{k}={v}" for k, v in keys.items()) or "default"


def _expand(strategies: list[Strategy], sweeps) -> list[tuple[int, Strategy]]:
    """Each sweep multiplies the strategies it applies to, one per value, in order.
    Returns (index of the written strategy it came from, strategy) pairs; a sweep's
    target index always refers to the strategies as written in the config."""
    pairs = list(enumerate(strategies))
    for key, target, values in sweeps:
        out = []
        for origin, s in pairs:
            if target is not None and origin != target:
                out.append((origin, s))
                continue
            for v in values:
                out.append((origin, Strategy(f"{s.name}+{key}={v}", {**s.integrator, key: v})))
        pairs = out
    return pairs


# --------------------------------------------------------------------------------------
# entry point


def load_config(source: str | Path | Mapping, overrides: Iterable = ()) -> ExperimentConfig:
    """Read, override, expand and validate an experiment config.

    **Arguments:**

    - `source`: a YAML file (relative paths inside resolve against its folder) or a
      mapping of the same structure (paths resolve against the current directory).
    - `overrides`: ``"key.path=value"`` strings or ``(key path, value)`` pairs.

    **Returns:** an :class:`ExperimentConfig`.  Every strategy is checked by loading
    the scene with its settings, so an invalid value fails here, before rendering.

    **Raises:** :class:`JaxrtInputError` naming the file and the key path.
    """
    file, base, raw = read_config_source(source, "experiment config")
    r = _Reader(file, "<experiment config>")
    if not isinstance(raw, dict):
        raise r.error("", f"an experiment config must be a mapping with keys {', '.join(CONFIG_KEYS)}")
    sweeps = _apply_overrides(r, raw, overrides)
    r.mapping(raw, "", CONFIG_KEYS)
    for k in ("name", "scene", "strategies"):
        if k not in raw:
            raise r.error(k, f"missing required key '{k}'")

    name = raw["name"]
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise r.error("name", f"expected a name of letters, digits and . _ = + -, got {name!r}")
    if not isinstance(raw["scene"], str):
        raise r.error("scene", f"expected a scene file path, got {raw['scene']!r}")
    scene = (base / Path(raw["scene"]).expanduser()).resolve()
    if not scene.is_file():
        raise r.error("scene", f"scene file does not exist: {scene}")

    film = r.mapping(raw.get("film", {}), "film", ("width", "height"))
    width = r.int(film["width"], "film.width", 1) if "width" in film else None
    height = r.int(film["height"], "film.height", 1) if "height" in film else None

    if ("spp" in raw) == ("seconds" in raw):
        raise r.error("spp", "give exactly one of 'spp' (sample budgets) or 'seconds' (time budgets)")
    kind = "spp" if "spp" in raw else "seconds"
    values = raw[kind] if isinstance(raw[kind], list) else [raw[kind]]
    if not values:
        raise r.error(kind, "expected a non-empty list of budgets")
    if kind == "spp":
        budgets = [Budget("spp", r.int(v, f"spp[{i}]", 1)) for i, v in enumerate(values)]
    else:
        budgets = [Budget("seconds", r.number(v, f"seconds[{i}]")) for i, v in enumerate(values)]
    if len({b.value for b in budgets}) != len(budgets):
        raise r.error(kind, "budgets must be distinct")
    budgets.sort(key=lambda b: b.value)

    repetitions = r.int(raw.get("repetitions", 3), "repetitions", 1)
    seed = r.int(raw.get("seed", 0), "seed", 0, MAX_SEED)
    eps = r.number(raw.get("eps", 1e-2), "eps")
    target = raw.get("target_relmse")
    target = None if target is None else r.number(target, "target_relmse")

    items = raw["strategies"]
    if not isinstance(items, list) or not items:
        raise r.error("strategies", "expected a non-empty list of strategies (mappings of integrator keys)")
    strategies = []
    for i, s in enumerate(items):
        s = dict(r.mapping(s, f"strategies[{i}]", ("name", *STRATEGY_KEYS)))
        label = s.pop("name", None)
        if label is not None and (not isinstance(label, str) or not _NAME.fullmatch(label)):
            raise r.error(f"strategies[{i}].name", f"expected letters, digits and . _ = + -, got {label!r}")
        strategies.append(Strategy(label or _label(s), s))
    pairs = _expand(strategies, sweeps)
    strategies_written, strategies = strategies, [s for _, s in pairs]
    names = [s.name for s in strategies]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise r.error(f"strategies[{i}].name", f"duplicate strategy name '{n}'")

    _check_strategies(r, scene, width, height, pairs)
    # A strategy named by reference.strategy or baseline that a sweep expanded stands
    # for its first expansion (all of them are unbiased estimates of the same image).
    first_of = {}
    for origin, s in pairs:
        first_of.setdefault(strategies_written[origin].name, s.name)

    baseline = raw.get("baseline", names[0])
    baseline = first_of.get(baseline, baseline) if baseline not in names else baseline
    if baseline not in names:
        raise r.error("baseline", f"expected one of the strategy names {', '.join(names)}, got {baseline!r}")

    techniques = raw.get("technique_images", [])
    if not isinstance(techniques, list) or not all(isinstance(t, str) for t in techniques):
        raise r.error("technique_images", f"expected a list of strategy names, got {techniques!r}")
    techniques = [first_of.get(t, t) if t not in names else t for t in techniques]
    by_name = {s.name: s.integrator for s in strategies}
    for i, t in enumerate(techniques):
        if t not in names:
            raise r.error(f"technique_images[{i}]", f"expected one of the strategy names {', '.join(names)}, got {t!r}")
        if by_name[t].get("mis") == "optimal" or "technique" in by_name[t]:
            raise r.error(f"technique_images[{i}]", f"'{t}' cannot be split by technique (mis: optimal, or a technique set)")
    if techniques and kind != "spp":
        raise r.error("technique_images", "needs spp budgets (the images are rendered at the largest)")

    ref = r.mapping(raw.get("reference", {"spp": 256}), "reference", ("spp", "seed", "strategy", "file"))
    if "file" in ref:
        if set(ref) != {"file"}:
            raise r.error("reference", "a reference is either {file: path.exr} or {spp, seed, strategy}")
        ref_file = (base / Path(str(ref["file"])).expanduser()).resolve()
        if not ref_file.is_file():
            raise r.error("reference.file", f"reference image does not exist: {ref_file}")
        reference = {"file": str(ref_file)}
    else:
        ref_strategy = ref.get("strategy", names[0])
        ref_strategy = first_of.get(ref_strategy, ref_strategy) if ref_strategy not in names else ref_strategy
        if ref_strategy not in names:
            raise r.error("reference.strategy", f"expected one of {', '.join(names)}, got {ref_strategy!r}")
        reference = {
            "spp": r.int(ref.get("spp", 256), "reference.spp", 1),
            "seed": r.int(ref.get("seed", 1000), "reference.seed", 0, MAX_SEED),
            "strategy": ref_strategy,
        }

    resolved = {
        "name": name,
        **({"description": raw["description"]} if "description" in raw else {}),
        "scene": str(scene),
        "film": {k: v for k, v in (("width", width), ("height", height)) if v is not None},
        kind: [int(b.value) if kind == "spp" else b.value for b in budgets],
        "repetitions": repetitions,
        "seed": seed,
        "reference": reference,
        "eps": eps,
        "strategies": [{"name": s.name, **s.integrator} for s in strategies],
        **({"target_relmse": target} if target is not None else {}),
        # Only when given: folders of runs from before the key existed still resume.
        **({"baseline": baseline} if "baseline" in raw else {}),
        **({"technique_images": techniques} if techniques else {}),
    }
    return ExperimentConfig(
        name=name, file=file, scene=scene, width=width, height=height, budgets=budgets,
        repetitions=repetitions, seed=seed, reference=reference, eps=eps, target_relmse=target,
        strategies=strategies, resolved=resolved, baseline=baseline, technique_images=tuple(techniques),
    )


def _check_strategies(r: _Reader, scene: Path, width, height, pairs) -> None:
    """Load the scene's description under every strategy (cheap: no BVH, no compile),
    re-locating the scene loader's ``integrator.KEY`` errors at ``strategies[i].KEY``."""
    from jaxrt.errors import SceneError
    from jaxrt.scene.load import load_description

    film = {f"film.{k}": v for k, v in (("width", width), ("height", height)) if v is not None}
    for origin, s in pairs:
        try:
            load_description(scene, overrides={**film, **s.overrides()})
        except SceneError as e:
            key = e.key or ""
            if key.startswith("integrator."):
                raise r.error(f"strategies[{origin}].{key.split('.', 1)[1]}", e.message) from None
            if key.startswith("film."):
                raise r.error(key, e.message) from None
            raise r.error("scene", str(e)) from None
