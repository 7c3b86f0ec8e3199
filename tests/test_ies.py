"""IES LM-63 photometry (jaxrt.lights.ies): every sample file parses with the right
shape and symmetry, the device lookup reproduces the measured values (and their
mirror images), interpolates linearly, is zero outside the measured vertical range,
and the flux integral matches the lumens the files state where they state them
consistently.  Malformed files raise JaxrtInputError naming the file and line."""

from __future__ import annotations

import math
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.errors import JaxrtInputError
from jaxrt.lights.ies import azimuthal_mean, candela_local, ies_flux, ies_table, normalize_to_flux, parse_ies

DATA = Path(__file__).resolve().parents[1] / "scenes" / "lights" / "ies"

# From the data collection's description of these files (scenes/lights/LICENSE.md gives their origins): nV, nH, symmetry, version.
EXPECTED = {
    "radiance_examp1_ledalite.ies": (73, 5, "quadrant", "LM-63-1995"),
    "luxcore_ASA_15M_R2.ies": (37, 73, "bilateral", "LM-63-2002"),
    "arnoldusd_bega_50804K3.ies": (73, 37, "bilateral", "LM-63-1991"),
    "arnoldusd_erco_stella_lm63-1986.ies": (19, 1, "rotational", "LM-63-1986"),
    "arnoldusd_bega_6339_lm63-1995.ies": (73, 1, "rotational", "LM-63-1995"),
    "mdl_example_modules.ies": (16, 1, "rotational", "LM-63-1991"),
    "rprsdk_ies_light_1.ies": (269, 2, "full", "LM-63-1991"),
    "iesviewer360_opple_LDP0109501.ies": (91, 73, "full", "LM-63-2002"),
    "iesviewer360_opple_LTD0110301.ies": (181, 25, "full", "LM-63-2002"),
    "iesviewer360_test_uniform.ies": (181, 2, "quadrant", "LM-63-2002"),
}

# One jit per function: tables of different shapes retrace, but nothing else does.
_candela = jax.jit(candela_local)


def _profile(name):
    return parse_ies(DATA / name)


def _dirs(c_deg, gamma_deg):
    """Unit local directions (n, 3) float32 for angles in degrees (float64 maths)."""
    c, g = np.radians(np.asarray(c_deg, np.float64)), np.radians(np.asarray(gamma_deg, np.float64))
    w = np.stack([np.sin(g) * np.cos(c), np.sin(g) * np.sin(c), np.cos(g)], axis=-1)
    return jnp.asarray(w.reshape(-1, 3), jnp.float32)


def _lookup(profile, c_deg, gamma_deg, scale=1.0):
    c, g = np.broadcast_arrays(np.asarray(c_deg, np.float64), np.asarray(gamma_deg, np.float64))
    return np.asarray(_candela(ies_table(profile, scale), _dirs(c.ravel(), g.ravel()))).reshape(c.shape)


def _tol(profile):
    # float32 directions carry ~1e-5 degree of angle error, and the C = 360 row is
    # looked up 1e-3 degree short of the seam; times the steepest slopes of the
    # table (cd per degree) that bounds the lookup error at a node.
    h, cd = profile.expanded()
    v_slope = np.max(np.abs(np.diff(cd, axis=1)) / np.diff(profile.vertical), initial=0.0)
    h_slope = np.max(np.abs(np.diff(cd, axis=0)) / np.diff(h)[:, None])
    return 1e-4 * v_slope + 2e-3 * h_slope + 1e-5 * np.max(cd)


def test_every_file_is_in_the_table():
    assert sorted(p.name for p in DATA.glob("*.ies")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_files_load_with_shape_and_symmetry(name):
    n_v, n_h, symmetry, version = EXPECTED[name]
    p = _profile(name)
    assert (len(p.vertical), len(p.horizontal), p.candela.shape) == (n_v, n_h, (n_h, n_v))
    assert p.symmetry == symmetry
    assert p.version == version
    assert p.candela.dtype == np.float64 and np.all(p.candela >= 0)
    h, cd = p.expanded()
    assert h[0] == 0.0 and h[-1] == 360.0 and np.all(np.diff(h) > 0)
    if p.horizontal[-1] == 360.0:
        # A full file's own 360 plane is kept as measured: the two Opple files
        # (DIAL export) repeat their last measured plane there (355 or 345), not 0.
        np.testing.assert_array_equal(cd, p.candela)
    else:
        np.testing.assert_array_equal(cd[0], cd[-1])


def test_header_values():
    erco = _profile("arnoldusd_erco_stella_lm63-1986.ies")
    assert (erco.lamps, erco.lumens_per_lamp, erco.multiplier, erco.watts) == (1, 4800.0, 4.8, 116.0)
    # The last value, .01425 with no leading zero, times the multiplier.
    assert erco.candela[0, -1] == pytest.approx(0.01425 * 4.8, rel=1e-12)
    bega = _profile("arnoldusd_bega_6339_lm63-1995.ies")
    assert bega.multiplier == 0.89 and bega.width == -0.1
    assert bega.candela[0, 0] == pytest.approx(178.4 * 0.89, rel=1e-12)
    lux = _profile("luxcore_ASA_15M_R2.ies")  # CRLF line endings
    assert lux.keywords["_LAMPLUMENS"] == "13000" and lux.keywords["LAMP"].endswith("\nPOS.")
    assert _profile("arnoldusd_bega_50804K3.ies").lumens_per_lamp == -1.0
    mdl = _profile("mdl_example_modules.ies")  # one number per line, no final newline
    assert mdl.candela[0, 7] == 10.0 and mdl.watts == 0.0


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_measured_angles_give_the_file_values(name):
    p = _profile(name)
    # C = 360 is the direction of C = 0; its row is reached just short of the seam.
    c, g = np.meshgrid(np.minimum(p.horizontal, 359.999), p.vertical, indexing="ij")
    got = _lookup(p, c, g)
    np.testing.assert_allclose(got, p.candela, rtol=1e-5, atol=_tol(p))
    # Mirror images of the measured planes carry the same values.
    images = {
        "rotational": [c + 37.0, c + 123.4, c + 301.0],
        "quadrant": [180.0 - c, 180.0 + c, 360.0 - c],
        "bilateral": [360.0 - c],
        "full": [],
    }[p.symmetry]
    for image in images:
        np.testing.assert_allclose(_lookup(p, image, g), p.candela, rtol=1e-5, atol=_tol(p))


def test_uniform_file_is_isotropic():
    p = _profile("iesviewer360_test_uniform.ies")
    w = jax.random.normal(jax.random.PRNGKey(3), (4096, 3))
    w = w / jnp.linalg.norm(w, axis=1, keepdims=True)
    np.testing.assert_allclose(np.asarray(_candela(ies_table(p), w)), 1.0, rtol=1e-6)
    # Including the poles and the seams of the expansion.
    axes = jnp.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], jnp.float32)
    np.testing.assert_allclose(np.asarray(_candela(ies_table(p), axes)), 1.0, rtol=1e-6)


def test_zero_beyond_the_last_vertical_angle():
    p = _profile("iesviewer360_opple_LDP0109501.ies")  # 0-90, mostly nonzero at 90
    assert p.vertical[-1] == 90.0 and np.count_nonzero(p.candela[:, -1]) > 60
    c = np.repeat(p.horizontal[:, None], 4, axis=1)
    got = _lookup(p, c, np.array([90.5, 91.0, 135.0, 179.9]))
    assert np.all(got == 0.0)
    at_90 = _lookup(p, p.horizontal, 90.0)
    np.testing.assert_allclose(at_90, p.candela[:, -1], rtol=1e-4, atol=1e-5)


def test_uplight_zero_below_its_first_vertical_angle(tmp_path):
    path = tmp_path / "uplight.ies"
    path.write_text("IESNA:LM-63-2002\nTILT=NONE\n1 -1 2 3 1 1 2 0 0 0\n1 1 5\n90 135 180\n0\n4 6 8\n")
    p = parse_ies(path)
    assert p.symmetry == "rotational"
    got = _lookup(p, 20.0, np.array([0.0, 45.0, 89.5, 90.0, 112.5, 135.0, 180.0]))
    np.testing.assert_allclose(got, [0, 0, 0, 8, 10, 12, 16], rtol=1e-5, atol=1e-5)


def test_older_horizontal_ranges(tmp_path):
    # 90-270: bilateral about the 90-270 plane, mirrored by C -> 180 - C.
    path = tmp_path / "b90.ies"
    path.write_text("IESNA91\nTILT=NONE\n1 -1 1 2 3 1 2 0 0 0\n1 1 0\n0 90\n90 180 270\n5 1 5 2 5 3\n")
    p = parse_ies(path)
    assert p.symmetry == "bilateral"
    np.testing.assert_allclose(_lookup(p, [90, 180, 270, 0, 360 - 45, 45], 90), [1, 2, 3, 2, 2.5, 1.5], rtol=1e-5)
    # Full, ending below 360: C wraps from the last plane to 360 = 0.
    path = tmp_path / "f345.ies"
    path.write_text("IESNA91\nTILT=NONE\n1 -1 1 2 3 1 2 0 0 0\n1 1 0\n0 90\n0 120 240\n5 1 5 2 5 3\n")
    p = parse_ies(path)
    assert p.symmetry == "full"
    np.testing.assert_allclose(_lookup(p, [0, 60, 240, 300], 90), [1, 1.5, 3, 2], rtol=1e-5)


def test_interpolation_halfway_is_the_mean():
    p = _profile("radiance_examp1_ledalite.ies")  # quadrant, C = 0 22.5 45 67.5 90
    cd = p.candela
    # Between measured nodes in both angles: the mean of the four corners.
    got = _lookup(p, [11.25, 56.25], [3.75, 91.25])
    want = [cd[0:2, 1:3].mean(), cd[2:4, 36:38].mean()]
    np.testing.assert_allclose(got, want, rtol=1e-4)
    # Across the mirror at C = 90: halfway to 112.5 (the image of 67.5).
    np.testing.assert_allclose(_lookup(p, 101.25, p.vertical), 0.5 * (cd[4] + cd[3]), rtol=1e-4, atol=1e-3)
    # Irregular vertical spacing (0, 30, 40, ...): midpoints of unequal intervals.
    mdl = _profile("mdl_example_modules.ies")
    mid = 0.5 * (mdl.vertical[:-1] + mdl.vertical[1:])
    want = 0.5 * (mdl.candela[0, :-1] + mdl.candela[0, 1:])
    np.testing.assert_allclose(_lookup(mdl, 0.0, mid), want, rtol=1e-4, atol=1e-6)


# Lumens of relative-photometry files are the lamps' rated flux; the luminaire emits
# only the fraction its optics pass (light output ratio), so the integral is lower.
# These are the ratios measured here, all physically plausible (< 1); they are NOT
# expected to be 1, and a change in them means the parser or integral changed.
LIGHT_OUTPUT_RATIO = {
    "radiance_examp1_ledalite.ies": 0.9132,  # pendant, 2 x 2900 lm FO32T8
    "luxcore_ASA_15M_R2.ies": 0.7354,  # full-cutoff roadway, 13000 lm lamp
    "arnoldusd_erco_stella_lm63-1986.ies": 0.6379,  # spotlight, 4800 lm HST
    "arnoldusd_bega_6339_lm63-1995.ies": 0.2604,  # wall luminaire, 890 lm A-19
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_flux_against_stated_lumens(name):
    p = _profile(name)
    flux = ies_flux(p)
    if name == "iesviewer360_test_uniform.ies":
        assert flux == pytest.approx(4.0 * math.pi, rel=5e-3)
    elif p.lumens_per_lamp > 0:
        # Relative photometry: no file here has flux within 2% of lamps x lumens.
        ratio = flux / (p.lamps * p.lumens_per_lamp)
        assert 0.0 < ratio < 0.98
        assert ratio == pytest.approx(LIGHT_OUTPUT_RATIO[name], abs=1e-3)
    else:
        # Absolute photometry (lumens = -1): the header states no flux, but the
        # three real luminaires give it in their [LAMP] keyword ("4777 lm",
        # "1900lm", "150lm"), and the integral matches that to well within 2%.
        m = re.search(r"(\d+(?:\.\d+)?)\s*lm\b", p.keywords.get("LAMP", ""))
        if name in ("mdl_example_modules.ies", "rprsdk_ies_light_1.ies"):
            assert m is None  # synthetic profiles: no flux stated anywhere
            assert flux > 0
        else:
            assert flux == pytest.approx(float(m.group(1)), rel=2e-2)


@pytest.mark.parametrize(
    "name",
    ["radiance_examp1_ledalite.ies", "luxcore_ASA_15M_R2.ies", "rprsdk_ies_light_1.ies", "iesviewer360_opple_LTD0110301.ies"],
)
def test_flux_matches_quadrature_of_the_lookup(name):
    # Independent check of the closed form: midpoint rule over (C, gamma) of the
    # device lookup, 0.25 x 0.125 degree cells (gamma cell edges land on 90).
    p = _profile(name)
    n_c, n_g = 1440, 1440
    c = (np.arange(n_c) + 0.5) * 360.0 / n_c
    g = (np.arange(n_g) + 0.5) * 180.0 / n_g
    cc, gg = np.meshgrid(c, g, indexing="ij")
    values = _lookup(p, cc, gg).astype(np.float64)
    quad = np.sum(values * np.sin(np.radians(gg))) * math.radians(360.0 / n_c) * math.radians(180.0 / n_g)
    assert quad == pytest.approx(ies_flux(p), rel=5e-3)


@pytest.mark.parametrize("name", ["luxcore_ASA_15M_R2.ies", "rprsdk_ies_light_1.ies"])
def test_azimuthal_mean_is_the_lookups_mean_over_c_and_integrates_to_the_flux(name):
    # A spot's power integrates this mean times its falloff (jaxrt.lights.spot).
    p = _profile(name)
    table = ies_table(p)
    gamma = np.linspace(0.0, 180.0, 7201)
    mean = azimuthal_mean(table, gamma)
    flux = 2 * math.pi * np.trapezoid(mean * np.sin(np.radians(gamma)), np.radians(gamma))
    assert flux == pytest.approx(ies_flux(p), rel=1e-4)
    c = (np.arange(2880) + 0.5) * 360.0 / 2880
    g = np.array([3.3, 41.0, 89.9])
    cc, gg = np.meshgrid(c, g, indexing="ij")
    np.testing.assert_allclose(_lookup(p, cc, gg).mean(axis=0), azimuthal_mean(table, g), rtol=1e-4, atol=1e-3)


def test_normalize_to_flux():
    p = _profile("luxcore_ASA_15M_R2.ies")
    scale = normalize_to_flux(p, 1000.0)
    assert scale * ies_flux(p) == pytest.approx(1000.0, rel=1e-12)
    table = ies_table(p, scale)
    np.testing.assert_allclose(np.asarray(table.candela)[0], p.candela[0] * scale, rtol=1e-6)


# A small valid file; the malformed variants below change one thing in it.
GOOD = [
    "IESNA:LM-63-2002",  # 1
    "[TEST] synthetic",  # 2
    "[MANUFAC] jaxrt tests",  # 3
    "TILT=NONE",  # 4
    "1 1000 1 3 2 1 2 0 0 0",  # 5
    "1 1 10",  # 6
    "0 45 90",  # 7
    "0 90",  # 8
    "100 50 10",  # 9
    "100 40 0",  # 10
]


def _write(tmp_path, lines, name="bad.ies", newline="\n"):
    path = tmp_path / name
    path.write_bytes(newline.join(lines).encode())
    return path


def test_good_synthetic_file(tmp_path):
    p = parse_ies(_write(tmp_path, GOOD, "good.ies", newline="\r\n"))
    assert p.symmetry == "quadrant" and p.candela.tolist() == [[100, 50, 10], [100, 40, 0]]


@pytest.mark.parametrize(
    "lines, line, words",
    [
        (GOOD[:9] + ["100 40"], 10, "candela"),  # truncated candela list
        (GOOD[:8] + ["100 50 10", ""], 9, "candela"),  # truncated, trailing blank line
        (GOOD[:6] + ["0 45", "", "oops 90"], 9, "'oops'"),  # non-numeric token
        (GOOD[:3] + ["TILT=INCLUDE"] + GOOD[4:], 4, "TILT=INCLUDE"),
        (GOOD[:3] + ["TILT=lamp.tlt"] + GOOD[4:], 4, "TILT=NONE"),
        (GOOD[:3] + GOOD[4:], 9, "TILT"),  # no TILT line at all
        (GOOD[:4] + ["1 1000 1 3 2 2 2 0 0 0"] + GOOD[5:], 5, "photometric type 2"),
        (GOOD[:4] + ["1 1000 1 0 2 1 2 0 0 0"] + GOOD[5:], 5, "vertical angles"),
        (GOOD[:4] + ["1 1000 1 3 0 1 2 0 0 0"] + GOOD[5:], 5, "horizontal angles"),
        (GOOD[:6] + ["0 45", "30"] + GOOD[7:], 8, "increase"),  # angles not increasing
        (GOOD[:9] + ["100 -40 0"], 10, "-40"),  # negative candela
        (GOOD + ["7"], 11, "'7'"),  # a value left over: nV x nH is wrong
        (GOOD[:4] + ["1 1000 1e300 3 2 1 2 0 0 0"] + GOOD[5:], 5, "past float32"),  # 1e300 x 100 cd
    ],
)
def test_malformed_files_name_file_and_line(tmp_path, lines, line, words):
    path = _write(tmp_path, lines)
    with pytest.raises(JaxrtInputError) as info:
        parse_ies(path)
    message = str(info.value)
    assert str(path) in message and f"line {line}:" in message and words in message, message


def test_missing_file(tmp_path):
    path = tmp_path / "nope.ies"
    with pytest.raises(JaxrtInputError, match="not found") as info:
        parse_ies(path)
    assert str(path) in str(info.value)
