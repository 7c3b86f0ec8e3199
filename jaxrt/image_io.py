"""Reading and writing images on the host, in numpy: EXR, Radiance HDR, PNG/JPEG.

Every image crosses this module as a linear float32 array of shape (H, W, 3), row 0 at
the top, column 0 at the left, in the renderer's RGB (no primaries conversion). Values
are linear in whatever units the caller uses (radiance, usually); only
:func:`to_display` and the LDR functions apply a transfer curve.

- OpenEXR goes through the OpenEXR 3.5 ``OpenEXR.File`` API (float32 channels, ZIP).
- Radiance ``.hdr`` (RGBE) is parsed and written here: header, new-style RLE and flat
  scanlines, every orientation of the resolution line.
- PNG / JPEG go through pillow; sRGB comes from colour-science, gamma is a pure power.

Every problem with a user file (missing, unreadable, corrupt, truncated, wrong channels,
unsupported extension) raises :class:`jaxrt.errors.JaxrtInputError` naming the file.
Bad arguments from code (a wrong array shape, an unknown transfer) raise ValueError or
TypeError.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Union

import numpy as np
import OpenEXR

from jaxrt.errors import JaxrtInputError

PathLike = Union[str, os.PathLike]
MetadataValue = Union[str, int, float]

READ_EXTENSIONS = (".exr", ".hdr", ".png", ".jpg", ".jpeg")
WRITE_EXTENSIONS = (".exr", ".hdr", ".png")
TRANSFERS = ("srgb", "gamma", "linear")

_EXR_MAGIC = b"\x76\x2f\x31\x01"
# Attributes that describe the file rather than the render: read_exr leaves them out of
# the metadata, so that metadata round-trips exactly, and write_exr refuses them as keys.
_EXR_STANDARD_ATTRIBUTES = frozenset(
    "channels compression dataWindow displayWindow lineOrder pixelAspectRatio "
    "screenWindowCenter screenWindowWidth type tiles name version chunkCount".split()
)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1

_RGBE_MAX = float(np.ldexp(255.0 / 256.0, 127))  # mantissa 255, exponent byte 255
_RGBE_MIN_RUN = 4  # shorter repeats cost less as literals (Radiance's choice too)


# --------------------------------------------------------------------------- helpers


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


# --------------------------------------------------------------------------- OpenEXR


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


# --------------------------------------------------------------------------- Radiance HDR


def _parse_hdr_header(data: bytes, path: str) -> tuple[int, np.ndarray, list[str]]:
    """Parse the text header and the resolution line of an RGBE file.

    **Returns:** (offset of the first scanline byte; per-channel divisor (3,) from
    EXPOSURE and COLORCORR; the resolution tokens, e.g. ["-Y", "512", "+X", "1024"]).
    """
    if not data.startswith(b"#?"):
        raise JaxrtInputError(
            "not a Radiance HDR file; expected it to start with '#?RADIANCE'", file=path
        )
    divisor = np.ones(3)
    has_format = False
    pos = data.find(b"\n") + 1  # past the magic line
    while True:
        end = data.find(b"\n", pos)
        if pos == 0 or end < 0:
            raise JaxrtInputError(
                "truncated HDR header; expected a blank line, then the resolution", file=path
            )
        line, pos = data[pos:end].strip().decode("latin-1"), end + 1
        if not line:
            break
        key, _, value = line.partition("=")
        if key == "FORMAT":
            if value.strip() != "32-bit_rle_rgbe":
                message = f"unsupported HDR format {value.strip()!r}; expected 32-bit_rle_rgbe"
                raise JaxrtInputError(message, file=path)
            has_format = True
        try:
            if key == "EXPOSURE":  # stored = original * exposure; repeated lines multiply
                divisor *= float(value)
            elif key == "COLORCORR":
                divisor *= np.array(value.split(), np.float64).reshape(3)
        except ValueError as e:
            raise JaxrtInputError(f"malformed HDR header line {line!r}", file=path) from e
        # Other lines (comments, GAMMA=, PRIMARIES=, SOFTWARE=, VIEW=) do not change the
        # stored values, so they are ignored.
    if not has_format:
        raise JaxrtInputError(
            "HDR header has no FORMAT line; expected FORMAT=32-bit_rle_rgbe", file=path
        )
    if not np.all(np.isfinite(divisor) & (divisor > 0)):
        raise JaxrtInputError("HDR EXPOSURE / COLORCORR values must be positive", file=path)
    end = data.find(b"\n", pos)
    tokens = data[pos : max(end, pos)].decode("latin-1").split()
    axes = [t for t in tokens[::2] if t in ("-Y", "+Y", "-X", "+X")]
    counts = [t for t in tokens[1::2] if t.isascii() and t.isdigit() and int(t) > 0]
    well_formed = len(tokens) == 4 and len(axes) == 2 and len(counts) == 2
    if end < 0 or not well_formed or axes[0][1] == axes[1][1]:
        message = f"bad HDR resolution line {' '.join(tokens)!r}; expected e.g. '-Y 512 +X 1024'"
        raise JaxrtInputError(message, file=path)
    return end + 1, divisor, tokens


def _truncated_hdr(path: str, line: int) -> JaxrtInputError:
    return JaxrtInputError(f"truncated HDR file: the data ends in scanline {line}", file=path)


def _decode_rgbe_scanlines(data: bytes, pos: int, n_lines: int, width: int, path: str):
    """Decode `n_lines` scanlines of `width` RGBE pixels, starting at byte `pos`.

    Python walks only the run headers: each run or literal becomes one segment (source
    offset, length, stride 0 or 1), and one numpy gather expands them all. Segments
    come out in (line, channel, x) order, so a flat scanline is four stride-4 segments.

    **Returns:** (n_lines, width, 4) uint8 RGBE.
    """
    n = len(data)
    src: list[int] = []
    length: list[int] = []
    stride: list[int] = []
    rle_width = 8 <= width <= 0x7FFF  # new-style RLE is defined only for these widths
    for line in range(n_lines):
        # An RLE scanline starts 2, 2, width >> 8 (< 128), width & 255. A flat pixel
        # cannot: the largest mantissa of a pixel is >= 128.
        if rle_width and pos + 4 <= n and data[pos] == 2 == data[pos + 1] and data[pos + 2] < 128:
            if (data[pos + 2] << 8) | data[pos + 3] != width:
                raise JaxrtInputError(f"corrupt HDR scanline {line}: wrong RLE width", file=path)
            pos += 4
            for _ in range(4):
                left = width
                while left > 0:
                    if pos >= n:
                        raise _truncated_hdr(path, line)
                    code = data[pos]
                    count = code - 128 if code > 128 else code  # > 128: a run of one byte
                    if count > left:
                        raise JaxrtInputError(
                            f"corrupt HDR scanline {line}: run too long", file=path
                        )
                    src.append(pos + 1)
                    length.append(count)
                    stride.append(0 if code > 128 else 1)
                    pos += 2 if code > 128 else 1 + count
                    left -= count
            if pos > n:
                raise _truncated_hdr(path, line)
        else:
            if pos + 4 * width > n:
                raise _truncated_hdr(path, line)
            src.extend(range(pos, pos + 4))
            length.extend([width] * 4)
            stride.extend([4] * 4)
            pos += 4 * width
    length_a = np.asarray(length, np.int64)
    segment_start = np.repeat(np.cumsum(length_a) - length_a, length_a)
    offset = np.arange(n_lines * width * 4) - segment_start  # position inside the segment
    index = np.repeat(np.asarray(src), length_a) + np.repeat(np.asarray(stride), length_a) * offset
    planes = np.frombuffer(data, np.uint8)[index]
    return planes.reshape(n_lines, 4, width).transpose(0, 2, 1)


def read_hdr(path: PathLike) -> np.ndarray:
    """Read a Radiance RGBE (.hdr) image.

    The header needs the `#?` magic (`#?RADIANCE`, `#?RGBE`, ...) and
    `FORMAT=32-bit_rle_rgbe`; values are divided by `EXPOSURE` and `COLORCORR` so they
    are the original radiance; other lines are ignored. Scanlines may be new-style RLE
    or flat (old-style RLE repeat codes are not supported). Any orientation of the
    resolution line is transposed / flipped to row 0 = top, column 0 = left.

    Conversion, Radiance's own (centre of the quantisation bin):
    value = (m + 0.5) * 2**(e - 136) = (m + 0.5) / 256 * 2**(e - 128); 0 where e == 0.
    (stb_image and Walter's rgbe.c use m * 2**(e - 136), without the + 0.5.)

    **Arguments:**

    - `path`: the .hdr file.

    **Returns:** (H, W, 3) float32 linear values.
    """
    path = _require_file(path, "a Radiance HDR image")
    data = _read_bytes(path, "a Radiance HDR image")
    pos, divisor, (major, n_major, minor, n_minor) = _parse_hdr_header(data, path)
    rgbe = _decode_rgbe_scanlines(data, pos, int(n_major), int(n_minor), path)
    exponent = rgbe[..., 3].astype(np.int32)
    scale = np.where(exponent == 0, np.float32(0), np.ldexp(np.float32(1), exponent - 136))
    rgb = (rgbe[..., :3].astype(np.float32) + np.float32(0.5)) * scale[..., None]
    if np.any(divisor != 1):
        rgb = (rgb / divisor).astype(np.float32)
    y_sign, x_sign = (major[0], minor[0]) if major[1] == "Y" else (minor[0], major[0])
    if major[1] == "X":  # scanlines are columns
        rgb = rgb.transpose(1, 0, 2)
    if y_sign == "+":  # the first row in the file is the bottom one
        rgb = rgb[::-1]
    if x_sign == "-":  # the first column in the file is the right one
        rgb = rgb[:, ::-1]
    return np.ascontiguousarray(rgb)


def _encode_rgbe(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear -> (H, W, 4) uint8 RGBE, as Radiance's setcolr rounds.

    Negative values and NaN become 0; values above the RGBE range are clamped to it.
    """
    x = np.nan_to_num(np.asarray(rgb, np.float64), nan=0.0, posinf=_RGBE_MAX, neginf=0.0)
    x = np.clip(x, 0.0, _RGBE_MAX)
    peak = x.max(axis=-1)
    _, exponent = np.frexp(peak)  # peak = f * 2**exponent, f in [0.5, 1)
    valid = (peak > 0) & (exponent >= -127)
    mantissa = np.floor(x * np.ldexp(1.0, 8 - exponent)[..., None])
    rgbe = np.zeros(x.shape[:2] + (4,), np.uint8)
    rgbe[..., :3] = np.where(valid[..., None], np.clip(mantissa, 0, 255), 0)
    rgbe[..., 3] = np.where(valid, exponent + 128, 0)
    return rgbe


def _rle_encode_plane(values: np.ndarray, out: bytearray) -> None:
    """Append one channel (W,) uint8 of one scanline to `out`, new-style RLE coded."""
    width = values.shape[0]
    change = np.flatnonzero(values[1:] != values[:-1]) + 1
    starts, ends = np.concatenate([[0], change]), np.concatenate([change, [width]])
    is_run = ends - starts >= _RGBE_MIN_RUN

    def literal(lo: int, hi: int) -> None:
        for i in range(lo, hi, 128):
            chunk = values[i : min(i + 128, hi)]
            out.append(len(chunk))
            out.extend(chunk.tobytes())

    literal_start = 0
    for lo, hi in zip(starts[is_run].tolist(), ends[is_run].tolist()):
        literal(literal_start, lo)
        for i in range(lo, hi, 127):
            out.extend((128 + min(127, hi - i), int(values[lo])))
        literal_start = hi
    literal(literal_start, width)


def write_hdr(path: PathLike, rgb, *, rle: bool = True) -> None:
    """Write a linear image as a Radiance RGBE (.hdr) file, orientation `-Y H +X W`.

    RGBE shares one exponent per pixel over 8-bit mantissas: the largest channel reads
    back within 1/256 relative error, the others within the same absolute error.
    Negative values and NaN are written as 0.

    **Arguments:**

    - `path`: the output file; missing parent folders are created.
    - `rgb`: (H, W, 3) linear values.
    - `rle`: new-style run-length coding (only for widths 8..32767, as the format
      allows); False writes flat scanlines.
    """
    rgbe = _encode_rgbe(_as_rgb(rgb))
    height, width = rgbe.shape[:2]
    out = bytearray(b"#?RADIANCE\n# written by jaxrt\nFORMAT=32-bit_rle_rgbe\n\n")
    out += f"-Y {height} +X {width}\n".encode()
    if rle and 8 <= width <= 0x7FFF:
        for row in rgbe:
            out.extend((2, 2, width >> 8, width & 255))
            for c in range(4):
                _rle_encode_plane(row[:, c], out)
    else:
        out += rgbe.tobytes()
    path = _prepare_output(path)
    try:
        Path(path).write_bytes(out)
    except OSError as e:
        raise JaxrtInputError(f"cannot write HDR file ({e.strerror or e})", file=path) from e


# --------------------------------------------------------------------------- transfer curves


def _colour_models():
    # colour-science takes ~2 s to import; pay for it only when a curve is used.
    import colour.models

    return colour.models


def _float_array(x) -> np.ndarray:
    x = np.asarray(x)
    return x if np.issubdtype(x.dtype, np.floating) else x.astype(np.float32)


def encode_srgb(linear) -> np.ndarray:
    """Linear -> sRGB-encoded (IEC 61966-2-1 inverse EOTF), same float dtype, any shape.

    12.92 x up to 0.0031308, 1.055 x**(1/2.4) - 0.055 above; no clamping.
    """
    x = _float_array(linear)
    return np.asarray(_colour_models().eotf_inverse_sRGB(x), dtype=x.dtype)


def decode_srgb(encoded) -> np.ndarray:
    """sRGB-encoded -> linear (IEC 61966-2-1 EOTF), same float dtype, any shape."""
    x = _float_array(encoded)
    return np.asarray(_colour_models().eotf_sRGB(x), dtype=x.dtype)


def encode_gamma(linear, gamma: float) -> np.ndarray:
    """Linear -> x**(1/gamma), mirrored for x < 0 so that it stays invertible."""
    x = _float_array(linear)
    return (np.sign(x) * np.abs(x) ** (1.0 / gamma)).astype(x.dtype)


def decode_gamma(encoded, gamma: float) -> np.ndarray:
    """Encoded -> x**gamma, mirrored for x < 0: the inverse of :func:`encode_gamma`."""
    x = _float_array(encoded)
    return (np.sign(x) * np.abs(x) ** gamma).astype(x.dtype)


def _check_transfer(transfer: str) -> None:
    if transfer not in TRANSFERS:
        raise ValueError(f"transfer must be one of {TRANSFERS}, got {transfer!r}")


def to_display(linear, exposure: float = 0.0, transfer: str = "srgb", gamma: float = 2.2):
    """Map linear values to display values in [0, 1].

    **Arguments:**

    - `linear`: linear values, any shape.
    - `exposure`: in stops; values are multiplied by 2**exposure first.
    - `transfer`: "srgb", "gamma" (x**(1/gamma)) or "linear" (none).
    - `gamma`: the exponent for transfer="gamma".

    **Returns:** float32 array of the same shape, in [0, 1]; NaN maps to 0.
    """
    _check_transfer(transfer)
    x = np.asarray(linear, np.float32) * np.float32(2.0**exposure)
    # Clamp below before the curve so negatives cannot pass through a mirrored power;
    # +inf becomes float32 max and saturates to 1 after it.
    x = np.clip(np.nan_to_num(x, nan=0.0), 0.0, np.finfo(np.float32).max)
    if transfer == "srgb":
        x = encode_srgb(x)
    elif transfer == "gamma":
        x = encode_gamma(x, gamma)
    return np.clip(x, 0.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- PNG / JPEG


def write_png(
    path: PathLike,
    rgb,
    exposure: float = 0.0,
    transfer: str = "srgb",
    gamma: float = 2.2,
    *,
    metadata: Mapping[str, MetadataValue] | None = None,
) -> None:
    """Write an 8-bit RGB PNG of a linear image: round(255 * to_display(rgb)).

    **Arguments:**

    - `path`: the output file; missing parent folders are created.
    - `rgb`: (H, W, 3) linear values.
    - `exposure`, `transfer`, `gamma`: as for :func:`to_display`.
    - `metadata`: optional; stored as PNG text chunks, values as str.
    """
    from PIL import Image, PngImagePlugin

    display = to_display(_as_rgb(rgb), exposure=exposure, transfer=transfer, gamma=gamma)
    pixels = np.rint(display * 255.0).astype(np.uint8)
    info = PngImagePlugin.PngInfo()
    for name, value in (metadata or {}).items():
        info.add_text(str(name), str(value))
    path = _prepare_output(path)
    try:
        Image.fromarray(pixels, mode="RGB").save(path, format="PNG", pnginfo=info)
    except (OSError, ValueError) as e:
        raise JaxrtInputError(f"cannot write PNG file ({e})", file=path) from e


def read_ldr(path: PathLike, transfer: str = "srgb", gamma: float = 2.2) -> np.ndarray:
    """Read a PNG / JPEG as a linear image.

    **Arguments:**

    - `path`: the image; grey, palette and RGBA images are converted to RGB (alpha
      dropped); 16-bit grey keeps its precision.
    - `transfer`: how the stored values are encoded: "srgb" (default), "gamma"
      (x**(1/gamma)) or "linear" (already linear).
    - `gamma`: the exponent for transfer="gamma".

    **Returns:** (H, W, 3) float32 linear values in [0, 1].
    """
    from PIL import Image

    _check_transfer(transfer)
    path = _require_file(path, "a PNG or JPEG image")
    try:
        with Image.open(path) as image:
            image.load()  # decode now, so a truncated file fails inside this try
            if image.mode.startswith("I;16"):
                grey = np.asarray(image, np.float32) / 65535.0
                encoded = np.repeat(grey[..., None], 3, axis=-1)
            else:
                encoded = np.asarray(image.convert("RGB"), np.float32) / 255.0
    except (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError) as e:
        raise JaxrtInputError(
            f"cannot decode ({e}); expected a PNG or JPEG image", file=path
        ) from e
    if transfer == "srgb":
        return decode_srgb(encoded)
    if transfer == "gamma":
        return decode_gamma(encoded, gamma)
    return encoded


# --------------------------------------------------------------------------- dispatch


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
