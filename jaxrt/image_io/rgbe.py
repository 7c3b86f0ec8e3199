"""Radiance ``.hdr`` (RGBE) files, parsed and written here: header, new-style RLE and
flat scanlines, every orientation of the resolution line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxrt.errors import JaxrtInputError
from jaxrt.image_io._files import PathLike, _as_rgb, _prepare_output, _read_bytes, _require_file
from jaxrt.limits import FLOAT32_MAX

_RGBE_MAX = float(np.ldexp(255.0 / 256.0, 127))  # mantissa 255, exponent byte 255
_RGBE_MIN_RUN = 4  # shorter repeats cost less as literals (Radiance's choice too)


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
            with np.errstate(over="ignore", invalid="ignore"):  # inf and NaN are refused below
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


def read_hdr(path: PathLike, *, bin_centre: bool = True) -> np.ndarray:
    """Read a Radiance RGBE (.hdr) image.

    The header needs the `#?` magic (`#?RADIANCE`, `#?RGBE`, ...) and
    `FORMAT=32-bit_rle_rgbe`; values are divided by `EXPOSURE` and `COLORCORR` so they
    are the original radiance; other lines are ignored. Scanlines may be new-style RLE
    or flat (old-style RLE repeat codes are not supported). Any orientation of the
    resolution line is transposed / flipped to row 0 = top, column 0 = left.

    Conversion, Radiance's own (centre of the quantisation bin):
    value = (m + 0.5) * 2**(e - 136) = (m + 0.5) / 256 * 2**(e - 128); 0 where e == 0.
    (stb_image, Walter's rgbe.c, Mitsuba 3 and pbrt-v4 use m * 2**(e - 136), without
    the + 0.5: pass ``bin_centre=False`` for that; it reads 0.2-0.4 % darker.)

    **Arguments:**

    - `path`: the .hdr file.
    - `bin_centre`: add Radiance's + 0.5 to the mantissa (default) or not.

    **Returns:** (H, W, 3) float32 linear values.
    """
    path = _require_file(path, "a Radiance HDR image")
    data = _read_bytes(path, "a Radiance HDR image")
    pos, divisor, (major, n_major, minor, n_minor) = _parse_hdr_header(data, path)
    rgbe = _decode_rgbe_scanlines(data, pos, int(n_major), int(n_minor), path)
    exponent = rgbe[..., 3].astype(np.int32)
    scale = np.where(exponent == 0, np.float32(0), np.ldexp(np.float32(1), exponent - 136))
    rgb = (rgbe[..., :3].astype(np.float32) + np.float32(0.5 if bin_centre else 0.0)) * scale[..., None]
    if np.any(divisor != 1):
        with np.errstate(over="ignore"):
            rgb = rgb / divisor
        if not np.all(rgb <= FLOAT32_MAX):
            message = f"HDR EXPOSURE / COLORCORR take pixel values to {np.max(rgb):g}, past float32's {FLOAT32_MAX:.4g}"
            raise JaxrtInputError(message, file=path)
        rgb = rgb.astype(np.float32)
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
