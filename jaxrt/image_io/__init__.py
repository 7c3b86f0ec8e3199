"""Reading and writing images on the host, in numpy: EXR, Radiance HDR, PNG/JPEG.

Every image crosses this module as a linear float32 array of shape (H, W, 3), row 0 at
the top, column 0 at the left, in the renderer's RGB (no primaries conversion). Values
are linear in whatever units the caller uses (radiance, usually); only
:func:`to_display` and the LDR functions apply a transfer curve.

- :mod:`~jaxrt.image_io.exr`: OpenEXR through the OpenEXR 3.5 ``OpenEXR.File`` API
  (float32 channels, ZIP).
- :mod:`~jaxrt.image_io.rgbe`: Radiance ``.hdr`` (RGBE), parsed and written here:
  header, new-style RLE and flat scanlines, every orientation of the resolution line.
- :mod:`~jaxrt.image_io.ldr`: PNG / JPEG through pillow.
- :mod:`~jaxrt.image_io.transfer`: the transfer curves: sRGB (IEC 61966-2-1, tested
  against colour-science), and gamma, a pure power.

This package re-exports their public functions and dispatches on the file extension
(:func:`read_image`, :func:`write_image`).

Every problem with a user file (missing, unreadable, corrupt, truncated, wrong channels,
unsupported extension) raises :class:`jaxrt.errors.JaxrtInputError` naming the file.
Bad arguments from code (a wrong array shape, an unknown transfer) raise ValueError or
TypeError.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from jaxrt.errors import JaxrtInputError
from jaxrt.image_io._files import MetadataValue, PathLike, _extension
from jaxrt.image_io.exr import read_exr, read_exr_channels, write_exr
from jaxrt.image_io.ldr import read_ldr, write_png
from jaxrt.image_io.rgbe import read_hdr, write_hdr
from jaxrt.image_io.transfer import (
    TRANSFERS,
    decode_gamma,
    decode_srgb,
    encode_gamma,
    encode_srgb,
    to_display,
)

__all__ = [
    "PathLike",
    "MetadataValue",
    "READ_EXTENSIONS",
    "WRITE_EXTENSIONS",
    "TRANSFERS",
    "write_exr",
    "read_exr",
    "read_exr_channels",
    "read_hdr",
    "write_hdr",
    "encode_srgb",
    "decode_srgb",
    "encode_gamma",
    "decode_gamma",
    "to_display",
    "write_png",
    "read_ldr",
    "read_image",
    "write_image",
]

READ_EXTENSIONS = (".exr", ".hdr", ".png", ".jpg", ".jpeg")
WRITE_EXTENSIONS = (".exr", ".hdr", ".png")


def _unsupported(path: PathLike, supported: tuple[str, ...]) -> JaxrtInputError:
    ext = _extension(path) or "(none)"
    message = f"unsupported image extension {ext!r}; expected one of {', '.join(supported)}"
    return JaxrtInputError(message, file=os.fspath(path))


def read_image(path: PathLike, *, transfer: str = "srgb", gamma: float = 2.2) -> np.ndarray:
    """Read a supported image as linear float32 (H, W, 3), by file extension.

    .exr -> :func:`read_exr` (metadata dropped), .hdr -> :func:`read_hdr`,
    .png / .jpg / .jpeg -> :func:`read_ldr` with `transfer` and `gamma`.
    """
    ext = _extension(path)
    if ext == ".exr":
        return read_exr(path)[0]
    if ext == ".hdr":
        return read_hdr(path)
    if ext in (".png", ".jpg", ".jpeg"):
        return read_ldr(path, transfer=transfer, gamma=gamma)
    raise _unsupported(path, READ_EXTENSIONS)


def write_image(
    path: PathLike,
    rgb,
    metadata: Mapping[str, MetadataValue] | None = None,
    *,
    extra_channels: Mapping[str, np.ndarray] | None = None,
    exposure: float = 0.0,
    transfer: str = "srgb",
    gamma: float = 2.2,
) -> None:
    """Write a linear (H, W, 3) image, format by file extension.

    .exr -> :func:`write_exr` with `metadata` and `extra_channels`; .hdr ->
    :func:`write_hdr` (no metadata or extra channels); .png -> :func:`write_png` with
    `exposure`, `transfer`, `gamma` and `metadata` as text. The display settings do not
    touch the linear formats. Any other extension raises JaxrtInputError.
    """
    ext = _extension(path)
    if ext == ".exr":
        write_exr(path, rgb, metadata, extra_channels=extra_channels)
    elif ext == ".hdr":
        write_hdr(path, rgb)
    elif ext == ".png":
        write_png(path, rgb, exposure, transfer, gamma, metadata=metadata)
    else:
        raise _unsupported(path, WRITE_EXTENSIONS)
