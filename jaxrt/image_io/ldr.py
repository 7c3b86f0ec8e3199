"""8-bit PNG / JPEG files through pillow, linear on the jaxrt side: values are encoded
with a transfer curve (:mod:`jaxrt.image_io.transfer`) on writing and decoded on reading.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from jaxrt.errors import JaxrtInputError
from jaxrt.image_io._files import MetadataValue, PathLike, _as_rgb, _prepare_output, _require_file
from jaxrt.image_io.transfer import _check_transfer, decode_gamma, decode_srgb, to_display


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
