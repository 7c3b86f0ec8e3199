"""Typed values of a config file (experiments, fits), each error naming the file and
the key path."""

from __future__ import annotations

import copy
import difflib
import math
import numbers
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from jaxrt.errors import JaxrtInputError
from jaxrt.limits import MAX_INT32

__all__ = ["ConfigReader", "read_config_source"]


def read_config_source(source: str | Path | Mapping, what: str) -> tuple[str | None, Path, Any]:
    """``(file, base folder, raw value)`` of a config given as a YAML file (relative
    paths in it resolve against its folder) or as a mapping (a deep copy; paths resolve
    against the current directory).  `what` names the config in errors."""
    if isinstance(source, Mapping):
        return None, Path.cwd(), copy.deepcopy(dict(source))
    path = Path(source)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise JaxrtInputError(f"cannot read the {what}: {e.strerror or e}", file=file) from None
    try:
        return file, path.resolve().parent, yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise JaxrtInputError(f"YAML syntax error: {' '.join(str(e).split())}", file=file) from None


class ConfigReader:
    """Reads the values of one config file, raising errors located in it."""

    def __init__(self, file: str | None, label: str = "<config>"):
        self.file = file
        self.label = label  # stands for the file when the config is a mapping

    def error(self, key: str, message: str) -> JaxrtInputError:
        return JaxrtInputError(message, file=self.file or self.label, key=key or None)

    def int(self, v: Any, key: str, lo: int, hi: int = MAX_INT32) -> int:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise self.error(key, f"expected an integer >= {lo}, got {v!r}")
        if v < lo:
            raise self.error(key, f"expected an integer >= {lo}, got {v}")
        if v > hi:
            raise self.error(key, f"expected an integer <= {hi}, got {v}")
        return int(v)

    def number(self, v: Any, key: str, *, positive: bool = True) -> float:
        if isinstance(v, str):
            try:
                v = float(v)  # PyYAML reads 1e-2 (no dot) as a string
            except ValueError:
                pass
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise self.error(key, f"expected a finite number, got {v!r}")
        if positive and not v > 0:
            raise self.error(key, f"expected a number > 0, got {v:g}")
        return float(v)

    def mapping(self, v: Any, key: str, allowed: Iterable[str]) -> Mapping:
        allowed = tuple(allowed)
        if not isinstance(v, Mapping):
            raise self.error(key, f"expected a mapping with keys from {', '.join(allowed)}, got {v!r}")
        for k in v:
            if k not in allowed:
                close = difflib.get_close_matches(str(k), allowed, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                where = f"{key}.{k}" if key else str(k)
                raise self.error(where, f"unknown key '{k}'{hint}; allowed keys: {', '.join(allowed)}")
        return v

    def choice(self, v: Any, key: str, choices: tuple[str, ...]) -> str:
        if v not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {v!r}")
        return v
