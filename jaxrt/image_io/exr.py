"""OpenEXR files through the OpenEXR 3.5 ``OpenEXR.File`` API: float32 channels, ZIP.

The colour image is channels R, G, B (or a single Y on reading); other channels and
layers (`variance.R`, `depth`, ...) travel alongside as extra channels, and plain
str / int / float header attributes as metadata.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Mapping

import numpy as np
import OpenEXR

from jaxrt.errors import JaxrtInputError
from jaxrt.image_io._files import (
    MetadataValue,
    PathLike,
    _as_rgb,
    _prepare_output,
    _read_bytes,
    _require_file,
)

_EXR_MAGIC = b"\x76\x2f\x31\x01"
# Attributes that describe the file rather than the render: read_exr leaves them out of
# the metadata, so that metadata round-trips exactly, and write_exr refuses them as keys.
_EXR_STANDARD_ATTRIBUTES = frozenset(
    "channels compression dataWindow displayWindow lineOrder pixelAspectRatio "
    "screenWindowCenter screenWindowWidth type tiles name version chunkCount".split()
)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


def _exr_attribute(name: str, value) -> MetadataValue:
    """Check one metadata entry; return the value the OpenEXR binding should store."""
    if not isinstance(name, str) or not name:
        raise TypeError(f"metadata keys must be non-empty str, got {name!r}")
    if name in _EXR_STANDARD_ATTRIBUTES:
        raise ValueError(f"metadata key {name!r} is a standard EXR header attribute")
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return int(value)  # EXR has no bool attribute; it reads back as 0 / 1
    if isinstance(value, int):
        # The binding stores ints as 32-bit and silently wraps larger ones (2**31 reads
        # back as -2**31): refuse them rather than corrupt a seed.
        if not _INT32_MIN <= value <= _INT32_MAX:
            raise ValueError(
                f"metadata {name!r} = {value} does not fit a 32-bit EXR int; use a str"
            )
        return value
    if isinstance(value, (str, float)):
        return value  # a float becomes a 32-bit attribute: the binding cannot write doubles
    raise TypeError(f"metadata {name!r} must be str, int or float, got {type(value).__name__}")


def _extra_planes(extra_channels: Mapping[str, np.ndarray], shape: tuple[int, int]) -> dict:
    """Flatten extra channels into EXR channel name -> C-contiguous (H, W) float32."""
    planes: dict[str, np.ndarray] = {}
    for name, array in extra_channels.items():
        if not isinstance(name, str) or name in ("", "R", "G", "B"):
            raise ValueError(f"extra channel names must be str other than '', R, G, B: {name!r}")
        array = np.asarray(array)
        if array.shape == shape:
            named = {name: array}
        elif array.shape == (*shape, 3):
            named = {f"{name}.{c}": array[..., i] for i, c in enumerate("RGB")}
        else:
            raise ValueError(
                f"extra channel {name!r} must be {shape} or {(*shape, 3)}, got {array.shape}"
            )
        for channel, plane in named.items():
            if channel in planes:
                raise ValueError(f"extra channel {channel!r} is given twice")
            planes[channel] = np.ascontiguousarray(plane, dtype=np.float32)
    return planes


def write_exr(
    path: PathLike,
    rgb,
    metadata: Mapping[str, MetadataValue] | None = None,
    *,
    extra_channels: Mapping[str, np.ndarray] | None = None,
) -> None:
    """Write a linear image as a scanline, ZIP-compressed OpenEXR file.

    **Arguments:**

    - `path`: the output file; missing parent folders are created.
    - `rgb`: (H, W, 3) linear values of any real dtype, stored as float32 channels
      R, G, B (float32 input bit-exactly, NaN and inf included).
    - `metadata`: header attributes, name -> str | int | float, each under its own name.
      str -> string attribute; int -> 32-bit int (ValueError outside int32); float ->
      32-bit float (the binding cannot write doubles); bool -> int.
    - `extra_channels`: name -> (H, W) array, stored as channel `name`, or (H, W, 3)
      array, stored as `name.R`, `name.G`, `name.B`; all float32.

    **Returns:** nothing; a file that cannot be written raises JaxrtInputError.
    """
    rgb = _as_rgb(rgb)
    header: dict = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update({k: _exr_attribute(k, v) for k, v in (metadata or {}).items()})
    # Planes must be C-contiguous: the binding ignores strides, so a view such as
    # rgb[..., 0] would be written from whatever memory follows its first element.
    channels = {c: np.ascontiguousarray(rgb[..., i], np.float32) for i, c in enumerate("RGB")}
    channels.update(_extra_planes(extra_channels or {}, rgb.shape[:2]))
    path = _prepare_output(path)
    try:
        OpenEXR.File(header, channels).write(path)
    except (RuntimeError, ValueError, OSError) as e:
        raise JaxrtInputError(f"cannot write EXR file ({e})", file=path) from e


def _open_exr(path: PathLike) -> tuple[str, dict, dict[str, np.ndarray]]:
    """Read an EXR's first part: (path, header, channel name -> (H, W) float32)."""
    path = _require_file(path, "an OpenEXR image")
    if _read_bytes(path, "an OpenEXR image", size=4) != _EXR_MAGIC:
        raise JaxrtInputError(
            "not an OpenEXR file (bad magic number); expected an EXR image", file=path
        )
    try:
        # Pixel data that fails to decode leaves the file with zero parts, and the
        # binding only prints a warning to sys.stdout: capture it for the error message.
        with contextlib.redirect_stdout(io.StringIO()) as warning:
            exr = OpenEXR.File(path, separate_channels=True)
        if not exr.parts:
            raise ValueError(warning.getvalue().strip() or "no part could be decoded")
        header, raw = exr.header(), exr.channels()
    except (RuntimeError, ValueError, OSError) as e:
        raise JaxrtInputError(f"corrupt or truncated OpenEXR file ({e})", file=path) from e
    if header.get("type") not in (OpenEXR.scanlineimage, OpenEXR.tiledimage):
        raise JaxrtInputError(
            f"unsupported EXR type {header.get('type')}; expected a flat image", file=path
        )
    lo, hi = header["dataWindow"]
    shape = (int(hi[1] - lo[1] + 1), int(hi[0] - lo[0] + 1))
    channels = {}
    for name, channel in raw.items():
        if channel.pixels.shape != shape:
            message = f"channel {name!r} is {channel.pixels.shape}, expected {shape} (subsampled?)"
            raise JaxrtInputError(message, file=path)
        channels[name] = channel.pixels.astype(np.float32)  # HALF and UINT widen to float32
    return path, header, channels


def _exr_colour_channels(path: str, names) -> tuple[str, ...]:
    """The channels that make the colour image: ("R", "G", "B") or ("Y",)."""
    names = set(names)
    if {"R", "G", "B"} <= names:
        return ("R", "G", "B")
    if "Y" in names and not names & {"R", "G", "B", "RY", "BY"}:  # not luminance/chroma
        return ("Y",)
    found = ", ".join(sorted(names)) or "none"
    raise JaxrtInputError(f"expected channels R, G, B (or a single Y), found {found}", file=path)


def read_exr(path: PathLike) -> tuple[np.ndarray, dict[str, MetadataValue]]:
    """Read the colour image and metadata of an OpenEXR file.

    **Arguments:**

    - `path`: an EXR with channels R, G, B (stored in any order, as HALF, FLOAT or
      UINT) or a single luminance channel Y (returned as grey).

    **Returns:** `(rgb, metadata)`: rgb (H, W, 3) float32, linear; metadata the header
    attributes whose values are plain str / int / float, without the standard
    structural ones (compression, windows, ...). Floats come back at float32 precision.
    """
    path, header, channels = _open_exr(path)
    names = _exr_colour_channels(path, channels)
    rgb = np.stack([channels[names[i % len(names)]] for i in range(3)], axis=-1)
    metadata = {
        k: v
        for k, v in header.items()
        if k not in _EXR_STANDARD_ATTRIBUTES and type(v) in (str, int, float)
    }
    return rgb, metadata


def read_exr_channels(path: PathLike) -> dict[str, np.ndarray]:
    """Read the channels of an OpenEXR file other than the colour image.

    The inverse of `write_exr`'s `extra_channels`: a layer with channels `name.R`,
    `name.G`, `name.B` comes back as `name` -> (H, W, 3); every other channel (`A`,
    `depth`, other components of a layer) under its full name -> (H, W). All float32.

    **Arguments:**

    - `path`: an EXR file that :func:`read_exr` accepts.

    **Returns:** dict of name -> array; empty if the file holds only the colour image.
    """
    path, _, channels = _open_exr(path)
    colour = _exr_colour_channels(path, channels)
    rest = {name: a for name, a in channels.items() if name not in colour}
    extras: dict[str, np.ndarray] = {}
    for layer in sorted({name.rsplit(".", 1)[0] for name in rest if "." in name}):
        parts = [f"{layer}.{c}" for c in "RGB"]
        if all(p in rest for p in parts) and layer not in rest:
            extras[layer] = np.stack([rest.pop(p) for p in parts], axis=-1)
    extras.update(rest)
    return extras
