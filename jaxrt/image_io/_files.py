"""What every image format here shares: the path and array checks, and the types.

A user file that is missing or unreadable raises :class:`jaxrt.errors.JaxrtInputError`
naming it; an array from code that is not (H, W, 3) raises ValueError / TypeError.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import numpy as np

from jaxrt.errors import JaxrtInputError

PathLike = Union[str, os.PathLike]
MetadataValue = Union[str, int, float]


def _as_rgb(rgb) -> np.ndarray:
    """Check that an image from code is (H, W, 3), H, W >= 1, real-valued."""
    array = np.asarray(rgb)
    if array.ndim != 3 or array.shape[2] != 3 or 0 in array.shape:
        raise ValueError(f"rgb must have shape (H, W, 3) with H, W >= 1, got {array.shape}")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise TypeError(f"rgb must be a real-valued array, got dtype {array.dtype}")
    return array


def _require_file(path: PathLike, what: str) -> str:
    """`path` as a str, or JaxrtInputError if it is not an existing regular file."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise JaxrtInputError(f"file not found; expected {what}", file=path)
    if not os.path.isfile(path):
        raise JaxrtInputError(f"not a regular file; expected {what}", file=path)
    return path


def _read_bytes(path: str, what: str, size: int = -1) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read(size)
    except OSError as e:
        raise JaxrtInputError(f"cannot read ({e.strerror or e}); expected {what}", file=path) from e


def _prepare_output(path: PathLike) -> str:
    """Create the parent folders of an output path; return the path as a str."""
    path = os.fspath(path)
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise JaxrtInputError(
            f"cannot create the output folder ({e.strerror or e})", file=path
        ) from e
    return path


def _extension(path: PathLike) -> str:
    return Path(os.fspath(path)).suffix.lower()
