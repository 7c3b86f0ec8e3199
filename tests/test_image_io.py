"""Tests for jaxrt.image_io: EXR / HDR / PNG round trips, the bundled data files,
transfer curves and the errors raised for bad user files."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from jaxrt import image_io
from jaxrt.errors import JaxrtInputError

# The bundled light data (scenes/lights/LICENSE.md gives each file's origin and licence).
DATA = Path(__file__).resolve().parents[1] / "scenes" / "lights"
ENV = DATA / "env"
REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722], np.float32)


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, np.float32).view(np.uint32)


def _srgb_formula(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def _rgbe_file(path: Path, rgbe: np.ndarray, resolution: str, header: str = "") -> None:
    """A flat (uncompressed) RGBE file with the given resolution line, written by hand."""
    text = f"#?RADIANCE\n{header}FORMAT=32-bit_rle_rgbe\n\n{resolution}\n"
    path.write_bytes(text.encode() + np.ascontiguousarray(rgbe, np.uint8).tobytes())


def _random_rgbe(rng, shape) -> np.ndarray:
    rgbe = rng.integers(0, 256, (*shape, 4), dtype=np.uint8)
    rgbe[..., 3] = rng.integers(120, 140, shape)
    return rgbe


# --------------------------------------------------------------------------- EXR


def test_exr_round_trip_is_bit_exact_with_metadata_and_variance(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.standard_normal((7, 11, 3)).astype(np.float32) * 1e3
    rgb[0, 0] = [np.nan, np.inf, -np.inf]
    rgb[0, 1] = [1e-42, -0.0, np.float32(3.4e38)]  # subnormal, signed zero, near max
    variance = rng.random((7, 11, 3)).astype(np.float32)
    depth = rng.random((7, 11)).astype(np.float32)
    metadata = {
        "spp": 64, "seed": -123456, "render_time_s": 12.5, "scene": "cornell box.yaml", "gain": 0.1
    }
    path = tmp_path / "nested" / "dir" / "out.exr"

    image_io.write_exr(path, rgb, metadata, extra_channels={"variance": variance, "depth": depth})
    back, meta = image_io.read_exr(path)
    extras = image_io.read_exr_channels(path)

    assert back.dtype == np.float32 and back.shape == rgb.shape
    np.testing.assert_array_equal(_bits(back), _bits(rgb))
    # Float attributes are 32-bit in EXR via this binding: 0.1 comes back as float32(0.1).
    assert meta == {**metadata, "gain": float(np.float32(0.1))}
    assert type(meta["spp"]) is int and type(meta["scene"]) is str
    assert set(extras) == {"variance", "depth"}
    np.testing.assert_array_equal(_bits(extras["variance"]), _bits(variance))
    np.testing.assert_array_equal(_bits(extras["depth"]), _bits(depth))


def test_exr_writes_variance_as_dotted_float32_channels(tmp_path):
    path = tmp_path / "v.exr"
    image_io.write_exr(path, np.zeros((2, 3, 3)), extra_channels={"variance": np.ones((2, 3, 3))})
    channels = OpenEXR.File(str(path), separate_channels=True).channels()
    assert set(channels) == {"R", "G", "B", "variance.R", "variance.G", "variance.B"}
    assert all(c.pixels.dtype == np.float32 for c in channels.values())


def test_exr_read_returns_r_g_b_order_for_half_channels_stored_b_g_r(tmp_path):
    height, width = 5, 6
    values = (("B", 3.0), ("G", 2.0), ("R", 1.0))
    planes = {c: np.full((height, width), v, np.float16) for c, v in values}
    path = tmp_path / "bgr.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, planes).write(str(path))

    rgb, _ = image_io.read_exr(path)

    assert rgb.dtype == np.float32
    np.testing.assert_array_equal(rgb, np.broadcast_to([1.0, 2.0, 3.0], (height, width, 3)))


def test_bundled_half_bgr_exr_matches_openexr_per_channel_decode():
    path = ENV / "rprsdk_envLightImage.exr"
    rgb, _ = image_io.read_exr(path)
    reference = OpenEXR.File(str(path), separate_channels=True).channels()

    assert rgb.shape == (1000, 2000, 3) and rgb.dtype == np.float32
    assert [reference[c].pixels.dtype for c in "BGR"] == [np.float16] * 3
    for i, c in enumerate("RGB"):
        np.testing.assert_array_equal(rgb[..., i], reference[c].pixels.astype(np.float32))
    # The room is grey (R == G == B in the file), so the channel-order check itself is
    # the synthetic B,G,R test above; here: real content, the documented range.
    assert rgb.std() > 0.1
    assert 0.03 < rgb.min() < 0.04 and 2.7 < rgb.max() < 2.9


def test_exr_single_y_channel_reads_as_grey(tmp_path):
    y = np.arange(12, dtype=np.float32).reshape(3, 4)
    path = tmp_path / "y.exr"
    OpenEXR.File({}, {"Y": y}).write(str(path))

    rgb, _ = image_io.read_exr(path)

    np.testing.assert_array_equal(rgb, np.repeat(y[..., None], 3, axis=-1))


def test_exr_metadata_int_outside_int32_is_refused_not_wrapped(tmp_path):
    with pytest.raises(ValueError, match="32-bit"):
        image_io.write_exr(tmp_path / "x.exr", np.zeros((2, 2, 3)), {"seed": 2**31})


def test_exr_without_rgb_channels_raises_naming_what_was_expected(tmp_path):
    path = tmp_path / "depth_only.exr"
    OpenEXR.File({}, {"Z": np.zeros((2, 2), np.float32)}).write(str(path))

    with pytest.raises(JaxrtInputError, match="expected channels R, G, B") as info:
        image_io.read_exr(path)
    assert info.value.file == str(path)


# --------------------------------------------------------------------------- Radiance HDR


@pytest.mark.parametrize(
    "name, peak_luminance, mean_luminance",
    [("hilly_terrain_01_1k.hdr", 2.2e4, 0.50), ("studio_small_05_1k.hdr", 86.0, 0.42)],
)
def test_bundled_hdr_files_load_with_documented_stats(name, peak_luminance, mean_luminance):
    rgb = image_io.read_hdr(ENV / name)
    luminance = rgb @ REC709_LUMINANCE

    assert rgb.shape == (512, 1024, 3) and rgb.dtype == np.float32
    assert np.all(np.isfinite(rgb)) and rgb.min() >= 0
    assert luminance.max() == pytest.approx(peak_luminance, rel=0.2)
    assert luminance.mean() == pytest.approx(mean_luminance, rel=0.2)


def test_hdr_1k_file_loads_in_well_under_a_second():
    start = time.perf_counter()
    image_io.read_hdr(ENV / "hilly_terrain_01_1k.hdr")
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("rle", [True, False])
def test_hdr_round_trip_is_within_rgbe_quantisation(tmp_path, rle):
    rng = np.random.default_rng(1)
    peak = np.logspace(-3, 4, 64 * 40).reshape(64, 40)
    rgb = peak[..., None] * rng.uniform(0.05, 1.0, (64, 40, 3))
    rgb[..., 1] = peak  # one channel carries the peak exactly
    rgb = np.concatenate([rgb, np.full((8, 40, 3), 7.25)])  # a flat block, so RLE runs occur
    path = tmp_path / "rt.hdr"

    image_io.write_hdr(path, rgb, rle=rle)
    back = image_io.read_hdr(path)

    # The largest channel has an 8-bit mantissa in [128, 256) decoded at its centre,
    # so its relative error is at most 0.5 / 128 = 1/256; the other channels share its
    # exponent and so its absolute error.
    pixel_peak = rgb.max(axis=-1, keepdims=True)
    assert back.dtype == np.float32
    assert np.max(np.abs(back - rgb) / pixel_peak) <= 1 / 256 + 1e-7
    assert np.max(np.abs(back[:64, :, 1] - peak) / peak) < 1 / 128


def test_hdr_rle_and_flat_files_decode_identically(tmp_path):
    rgb = np.zeros((16, 64, 3))
    rgb[:, 10:50] = [0.5, 2.0, 300.0]
    rgb[3, 5] = [1e-3, 0, 0]
    image_io.write_hdr(tmp_path / "rle.hdr", rgb, rle=True)
    image_io.write_hdr(tmp_path / "flat.hdr", rgb, rle=False)

    assert (tmp_path / "rle.hdr").stat().st_size < (tmp_path / "flat.hdr").stat().st_size
    np.testing.assert_array_equal(
        image_io.read_hdr(tmp_path / "rle.hdr"), image_io.read_hdr(tmp_path / "flat.hdr")
    )


def test_hdr_rle_decoder_matches_hand_coded_scanline(tmp_path):
    # Width 8, one scanline; per channel: R one run, G one literal, B run + literal,
    # E one run of exponent 129, so value = (m + 0.5) * 2**(129 - 136) = (m + 0.5) / 128.
    scanline = bytes([2, 2, 0, 8])
    scanline += bytes([128 + 8, 200])
    scanline += bytes([8, 128, 129, 130, 131, 132, 133, 134, 135])
    scanline += bytes([128 + 4, 10, 4, 1, 2, 3, 4])
    scanline += bytes([128 + 8, 129])
    path = tmp_path / "hand.hdr"
    path.write_bytes(b"#?RGBE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 8\n" + scanline)

    rgb = image_io.read_hdr(path)

    mantissa = np.stack([[200] * 8, range(128, 136), [10, 10, 10, 10, 1, 2, 3, 4]], axis=-1)
    np.testing.assert_array_equal(rgb[0], (mantissa + 0.5) / 128)


def test_hdr_exposure_divides_and_unknown_header_lines_are_ignored(tmp_path):
    rgbe = _random_rgbe(np.random.default_rng(2), (3, 4))
    _rgbe_file(tmp_path / "plain.hdr", rgbe, "-Y 3 +X 4")
    header = "# Made with Adobe Photoshop\nGAMMA=1\nPRIMARIES=0 0 0 0 0 0 0 0\n"
    header += "EXPOSURE=2\nEXPOSURE=4\n"  # repeated exposures multiply
    _rgbe_file(tmp_path / "exposed.hdr", rgbe, "-Y 3 +X 4", header)

    plain = image_io.read_hdr(tmp_path / "plain.hdr")
    exposed = image_io.read_hdr(tmp_path / "exposed.hdr")

    np.testing.assert_array_equal(exposed, plain / 8)


@pytest.mark.parametrize(
    "resolution, to_file_order",
    [
        ("+Y 3 +X 5", lambda img: img[::-1]),
        ("-Y 3 -X 5", lambda img: img[:, ::-1]),
        ("+Y 3 -X 5", lambda img: img[::-1, ::-1]),
        ("+X 5 -Y 3", lambda img: img.transpose(1, 0, 2)),
        ("-X 5 +Y 3", lambda img: img[::-1, ::-1].transpose(1, 0, 2)),
    ],
)
def test_hdr_orientations_are_returned_top_left_first(tmp_path, resolution, to_file_order):
    rgbe = _random_rgbe(np.random.default_rng(3), (3, 5))
    _rgbe_file(tmp_path / "ref.hdr", rgbe, "-Y 3 +X 5")
    _rgbe_file(tmp_path / "oriented.hdr", to_file_order(rgbe), resolution)

    np.testing.assert_array_equal(
        image_io.read_hdr(tmp_path / "oriented.hdr"), image_io.read_hdr(tmp_path / "ref.hdr")
    )


def test_hdr_without_format_line_is_refused(tmp_path):
    path = tmp_path / "noformat.hdr"
    path.write_bytes(b"#?RADIANCE\n\n-Y 1 +X 1\n" + bytes([128, 128, 128, 128]))

    with pytest.raises(JaxrtInputError, match="FORMAT=32-bit_rle_rgbe"):
        image_io.read_hdr(path)


# --------------------------------------------------------------------------- transfer curves


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_srgb_encode_decode_round_trip_of_linear_ramp(dtype):
    ramp = np.linspace(0.0, 1.0, 4097, dtype=dtype)

    back = image_io.decode_srgb(image_io.encode_srgb(ramp))

    assert back.dtype == dtype
    assert np.max(np.abs(back - ramp)) < 1e-6


def test_srgb_encoding_matches_piecewise_formula():
    x = np.array([0.0, 1e-4, 0.0031308 / 2, 0.0031308, 0.0031308 * 2, 0.01, 0.18, 0.5, 1.0])

    np.testing.assert_allclose(image_io.encode_srgb(x), _srgb_formula(x), rtol=1e-12, atol=1e-15)
    assert image_io.encode_srgb(np.array(0.18)) == pytest.approx(0.46135612950044164)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_srgb_curves_match_colour_science(dtype):
    # colour-science is the reference implementation of IEC 61966-2-1 (jaxrt writes
    # the curve out to keep colour's 1-2 s import out of every PNG write).
    import colour.models as colour_models  # a dev dependency: imported here, not at collection
    x = np.concatenate([-np.geomspace(1e-8, 2.0, 200), [0.0], np.geomspace(1e-8, 64.0, 800)]).astype(dtype)
    tol = {"rtol": 1e-6, "atol": 1e-9} if dtype == np.float32 else {"rtol": 1e-13, "atol": 1e-16}

    encoded = image_io.encode_srgb(x)
    decoded = image_io.decode_srgb(encoded)

    assert encoded.dtype == dtype and decoded.dtype == dtype
    np.testing.assert_allclose(encoded, colour_models.eotf_inverse_sRGB(x.astype(np.float64)), **tol)
    np.testing.assert_allclose(decoded, colour_models.eotf_sRGB(encoded.astype(np.float64)), **tol)


def test_exposure_plus_one_doubles_before_encoding():
    x = np.linspace(0.0, 0.6, 101, dtype=np.float32)

    np.testing.assert_array_equal(image_io.to_display(x, exposure=1.0), image_io.to_display(2 * x))
    expected = np.clip(_srgb_formula(2.0 * x.astype(np.float64)), 0, 1)
    np.testing.assert_allclose(image_io.to_display(x, exposure=1.0), expected, atol=1e-6)


def test_gamma_transfer_round_trips_and_is_a_pure_power():
    x = np.linspace(0.0, 4.0, 1001)

    back = image_io.decode_gamma(image_io.encode_gamma(x, 2.2), 2.2)
    display = image_io.to_display(x[:250], transfer="gamma", gamma=2.2)

    np.testing.assert_allclose(back, x, atol=1e-12)
    np.testing.assert_allclose(display, x[:250] ** (1 / 2.2), atol=1e-6)


def test_to_display_clamps_to_unit_range_and_maps_nan_to_zero():
    x = np.array([np.nan, -1.0, -np.inf, np.inf, 2.0, 0.25])

    out = image_io.to_display(x)

    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [0, 0, 0, 1, 1, _srgb_formula(0.25)], atol=1e-6)
    np.testing.assert_array_equal(image_io.to_display(x, transfer="linear"), [0, 0, 0, 1, 1, 0.25])


# --------------------------------------------------------------------------- PNG / JPEG


@pytest.mark.parametrize(
    "transfer, decode",
    [
        ("srgb", image_io.decode_srgb),
        ("gamma", lambda v: image_io.decode_gamma(v, 2.2)),
        ("linear", lambda v: v),
    ],
)
def test_png_round_trip_of_ramp_is_within_8bit_quantisation(tmp_path, transfer, decode):
    ramp = np.linspace(0.0, 1.0, 1024)
    rgb = np.stack([ramp, ramp[::-1], np.full_like(ramp, 0.18)], axis=-1)[None].repeat(2, axis=0)
    path = tmp_path / "ramp.png"

    image_io.write_png(path, rgb, transfer=transfer, gamma=2.2)
    back = image_io.read_ldr(path, transfer=transfer, gamma=2.2)

    # Rounding to 8 bits moves the encoded value v by at most 0.5/255, so the linear
    # value may land anywhere in [decode(v - 0.5/255), decode(v + 0.5/255)].
    v = image_io.to_display(rgb, transfer=transfer, gamma=2.2).astype(np.float64)
    upper = decode(np.minimum(v + 0.5 / 255, 1.0)) - rgb
    lower = rgb - decode(np.maximum(v - 0.5 / 255, 0.0))
    assert back.dtype == np.float32 and back.shape == rgb.shape
    assert np.all(np.abs(back - rgb) <= np.maximum(upper, lower) + 1e-6)
    assert np.max(np.abs(back - rgb)) > 0  # the bound is not vacuous: 8 bits did quantise


def test_read_ldr_decodes_bundled_jpeg_to_linear():
    path = DATA / "cubemap" / "posx.jpg"
    linear = image_io.read_ldr(path)
    encoded = image_io.read_ldr(path, transfer="linear")

    assert linear.shape == (512, 512, 3) and linear.dtype == np.float32
    assert 0.0 <= linear.min() and linear.max() <= 1.0 and linear.std() > 0.01
    np.testing.assert_allclose(linear, image_io.decode_srgb(encoded), atol=1e-6)


# --------------------------------------------------------------------------- dispatch


def test_read_image_and_write_image_dispatch_on_extension(tmp_path):
    rgb = np.random.default_rng(4).uniform(0.0, 1.0, (6, 9, 3)).astype(np.float32)
    metadata = {"spp": 16, "scene": "box"}

    image_io.write_image(tmp_path / "a.EXR", rgb, metadata)
    image_io.write_image(tmp_path / "a.hdr", rgb)
    image_io.write_image(tmp_path / "a.png", rgb, metadata, exposure=-1.0)

    np.testing.assert_array_equal(image_io.read_image(tmp_path / "a.EXR"), rgb)
    assert image_io.read_exr(tmp_path / "a.EXR")[1] == metadata
    np.testing.assert_allclose(image_io.read_image(tmp_path / "a.hdr"), rgb, atol=1 / 256)
    np.testing.assert_allclose(image_io.read_image(tmp_path / "a.png"), rgb / 2, atol=0.01)
    with Image.open(tmp_path / "a.png") as png:
        assert png.text == {"spp": "16", "scene": "box"}


def _truncated_hdr(tmp_path: Path) -> Path:
    path = tmp_path / "full.hdr"
    image_io.write_hdr(path, np.random.default_rng(5).random((32, 32, 3)))
    cut = tmp_path / "truncated.hdr"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    return cut


def _truncated_exr(tmp_path: Path) -> Path:
    path = tmp_path / "full.exr"
    image_io.write_exr(path, np.random.default_rng(6).random((64, 64, 3)))
    cut = tmp_path / "truncated.exr"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size - 200])
    return cut


def _garbage(tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    path.write_bytes(b"this is not an image\n" * 20)
    return path


@pytest.mark.parametrize(
    "make_path, message",
    [
        (lambda tmp: tmp / "missing.exr", "file not found"),
        (lambda tmp: tmp / "missing.hdr", "file not found"),
        (lambda tmp: tmp / "missing.png", "file not found"),
        (lambda tmp: _garbage(tmp, "garbage.exr"), "not an OpenEXR file"),
        (_truncated_exr, "corrupt or truncated"),
        (lambda tmp: _garbage(tmp, "garbage.hdr"), "not a Radiance HDR file"),
        (_truncated_hdr, "truncated HDR file"),
        (lambda tmp: _garbage(tmp, "garbage.png"), "expected a PNG or JPEG"),
        (lambda tmp: _garbage(tmp, "image.bmp"), "unsupported image extension '.bmp'"),
        (lambda tmp: tmp, "not a regular file"),
    ],
)
def test_bad_input_files_raise_jaxrt_input_error_naming_the_file(tmp_path, make_path, message):
    path = make_path(tmp_path)
    if path == tmp_path:
        path = tmp_path / "folder.exr"
        path.mkdir()

    with pytest.raises(JaxrtInputError, match=message) as info:
        image_io.read_image(path)
    assert info.value.file == str(path)
    assert str(path) in str(info.value)


def test_write_image_with_unsupported_extension_names_path_and_supported_ones(tmp_path):
    path = tmp_path / "out.bmp"

    with pytest.raises(JaxrtInputError, match=r"\.exr, \.hdr, \.png") as info:
        image_io.write_image(path, np.zeros((2, 2, 3)))
    assert str(path) in str(info.value)
    assert not path.exists()
