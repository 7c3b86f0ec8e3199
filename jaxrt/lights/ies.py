"""IESNA LM-63 photometric files: parsing, symmetry expansion, intensity lookup, flux.

An IES file tabulates a luminaire's luminous intensity (candela) over a grid of
measured directions.  This module reads it on the host (:func:`parse_ies`, numpy),
expands the horizontal symmetry the file declares to a full 0-360 degree table
(:meth:`IESProfile.expanded`), and looks intensities up on the device
(:func:`candela_local`, jittable) from a small pytree (:class:`IESTable`, built by
:func:`ies_table`) that a scene can carry.  :func:`ies_flux` integrates the table to
lumens and :func:`normalize_to_flux` gives the scale that makes a profile emit a
chosen flux.

Supported: versions LM-63-1986 (no version line, free-text header), 1991, 1995
(also the ``IESNA95`` spelling) and 2002; ``TILT=NONE`` only; photometric type C
(type 1) only.  Anything else raises :class:`jaxrt.errors.JaxrtInputError` naming the
file and the 1-based line number.

**Axis convention (type C, light's local frame).**  Local +z is the vertical angle
gamma = 0, the nadir: the direction the luminaire points (the renderer aligns +z
with a light's ``direction``).  For a unit direction w in the local frame

- gamma = acos(w.z) in [0, 180] degrees (computed as atan2(|w.xy|, w.z), which is
  accurate near the axis where acos is not);
- the horizontal angle C = atan2(w.y, w.x) mod 360 degrees: C = 0 points along
  local +x and C increases towards local +y (C = 90 is +y).

Intensity is bilinear in (C, gamma) in degrees between measured angles of the
expanded table, and zero for gamma outside [first, last] vertical angle (a file
measured over 0-90 emits nothing into the upper hemisphere; an uplight measured
over 90-180 nothing downwards).

**Units and scaling.**  Angles are degrees, as in the files.  ``IESProfile.candela``
is the file's values times the candela multiplier, in candela.  The ballast factor
is *not* applied (it is kept in ``ballast_factor``): it describes a particular
installation's ballast rather than the measured luminaire, and folding it in
silently would make the table disagree with the file; a caller that wants it
passes it as ``scale`` to :func:`ies_table`.  ``lumens_per_lamp == -1`` marks
absolute photometry (the candela values are the luminaire's own); otherwise the
values are relative to lamps of that rated flux.
"""

from __future__ import annotations

import dataclasses
import os
import re

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxrt.errors import JaxrtInputError
from jaxrt.limits import FLOAT32_MAX
from jaxrt.vecmath import atan2
from jaxrt.xla.upload import to_device

__all__ = [
    "IESProfile",
    "IESTable",
    "parse_ies",
    "ies_table",
    "candela_local",
    "ies_flux",
    "normalize_to_flux",
    "ies_frame",
    "c0_reference",
    "profile_candela",
    "azimuthal_mean",
    "SYMMETRIES",
]

SYMMETRIES = ("rotational", "quadrant", "bilateral", "full")

# Slack (degrees) on the vertical range test: float32 directions built at exactly
# gamma = 90 or 180 come back a few 1e-6 degrees off, and should still see the
# measured value at that angle rather than zero.
_GAMMA_SLACK_DEG = 1e-3

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_VERSION = re.compile(r"IES(?:NA)?\s*:?\s*(?:LM-63-)?(\d{2}|\d{4})\Z", re.IGNORECASE)
_KEYWORD = re.compile(r"\[([^\]]+)\]\s*(.*)\Z")
_TILT = re.compile(r"TILT\s*=\s*(.*?)\s*\Z", re.IGNORECASE)


@dataclasses.dataclass(frozen=True, eq=False)
class IESProfile:
    """One parsed IES file (host side, numpy float64, read-only arrays).

    **Fields:**

    - `file`: the path it was read from.
    - `version`: ``"LM-63-YYYY"`` (``"LM-63-1986"`` when the file has no version
      line; ``IESNA91`` / ``IESNA95`` become 1991 / 1995); an unrecognised
      ``IES...`` first line is kept verbatim.
    - `keywords`: ``{"MANUFAC": "...", ...}`` from ``[KEY] value`` lines; ``[MORE]``
      lines and repeated keys append to the previous value after a newline.
      Free-text header lines (1986 files) are not kept.
    - `lamps`: number of lamps; `lumens_per_lamp`: rated lumens per lamp, -1 for
      absolute photometry; `multiplier`: the candela multiplier (already applied).
    - `vertical`: (nV,) vertical angles gamma, degrees, increasing.
    - `horizontal`: (nH,) horizontal angles C, degrees, as in the file.
    - `candela`: (nH, nV) intensity in candela, file values x `multiplier` (not x
      `ballast_factor`); row k is horizontal angle k.
    - `watts`: input watts; `ballast_factor`: as in the file, not applied.
    - `units_type` (1 feet, 2 metres), `width`, `length`, `height`: the luminous
      opening, as in the file.
    - `symmetry`: one of :data:`SYMMETRIES`, from the horizontal angle range:
      one angle -> ``"rotational"``; 0-90 -> ``"quadrant"``; 0-180 (or the older
      90-270, symmetric about the 90-270 plane) -> ``"bilateral"``; 0 to more than
      180 -> ``"full"`` (periodic: if the last angle is below 360, C wraps from it to
      360 = 0).
    """

    file: str
    version: str
    keywords: dict
    lamps: int
    lumens_per_lamp: float
    multiplier: float
    vertical: np.ndarray
    horizontal: np.ndarray
    candela: np.ndarray
    watts: float
    symmetry: str
    ballast_factor: float = 1.0
    units_type: int = 2
    width: float = 0.0
    length: float = 0.0
    height: float = 0.0

    def expanded(self) -> tuple[np.ndarray, np.ndarray]:
        """The table over horizontal angles covering [0, 360] degrees.

        Returns ``(horizontal (m,), candela (m, nV))`` with ``horizontal[0] == 0``,
        ``horizontal[-1] == 360``, built by the declared symmetry: rotational -> the
        one row at 0 and 360; quadrant -> rows mirrored to 180 - C, 180 + C and
        360 - C; bilateral -> 360 - C (or 180 - C for a 90-270 file); full 0-360 ->
        as given; full ending below 360 -> the 0 row repeated at 360.

        The 360 row equals the 0 row except where a full file gives a different
        one: it is kept as is, so :func:`candela_local` is then discontinuous
        across the C = 0 seam (directions there, C = 0 exactly, get the 0 row).
        """
        h, cd = self.horizontal, self.candela
        if self.symmetry == "rotational":
            return np.array([0.0, 360.0]), np.stack([cd[0], cd[0]])
        if self.symmetry == "full" and h[-1] == 360.0:
            # As measured, 360 row included even where it differs from the 0 row
            # (some exporters repeat the last plane there): the file's values win.
            return h.copy(), cd.copy()
        if self.symmetry == "quadrant":
            images = [h, 180.0 - h, 180.0 + h, 360.0 - h]
        elif self.symmetry == "bilateral":
            images = [h, 180.0 - h] if h[0] == 90.0 else [h, 360.0 - h]
        else:
            images = [h]
        angles = np.mod(np.concatenate(images), 360.0)
        rows = np.concatenate([cd] * len(images))
        # Mirror images land on measured angles (e.g. 180 - 90 = 90): keep one of
        # each.  Rounding makes 180 - 67.5 and a stored 112.5 the same key.
        _, first = np.unique(np.round(angles, 9), return_index=True)
        order = first[np.argsort(angles[first])]
        angles, rows = angles[order], rows[order]
        if angles[0] != 0.0:
            # A 90-270 file without a C = 180 plane: C = 0 mirrors C = 180, which lies
            # between two measured planes, so its row is their linear blend.
            at_180 = np.array([np.interp(180.0, h, cd[:, k]) for k in range(cd.shape[1])])
            angles, rows = np.concatenate([[0.0], angles]), np.concatenate([at_180[None], rows])
        # Every supported range now has a row at C = 0; close the period at 360.
        return np.append(angles, 360.0), np.concatenate([rows, rows[:1]])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class IESTable:
    """Device form of a profile for :func:`candela_local` (float32 arrays).

    **Fields:**

    - `vertical`: (nV,) gamma, degrees, increasing (nV >= 2: a one-angle file is
      stored as a zero-width interval).
    - `horizontal`: (m,) C, degrees, increasing from 0 to 360.
    - `candela`: (m, nV) intensity in candela, times the `scale` it was built with.
    """

    vertical: Float[Array, " nv"]
    horizontal: Float[Array, " m"]
    candela: Float[Array, "m nv"]


class _Tokens:
    """Whitespace-separated tokens after the TILT line, each with its line number."""

    def __init__(self, file: str, lines: list[str], start: int):
        self.file = file
        self.items = [(tok, i + 1) for i in range(start, len(lines)) for tok in lines[i].split()]
        self.pos = 0
        # Where "the end of the file" is: the last line that has anything on it.
        self.last_line = max((i + 1 for i, s in enumerate(lines) if s.strip()), default=len(lines))

    def error(self, line: int, message: str) -> JaxrtInputError:
        return JaxrtInputError(message, file=self.file, key=f"line {line}")

    def number(self, what: str) -> tuple[float, int]:
        """The next token as a float, and its line; errors name `what` was expected."""
        if self.pos >= len(self.items):
            raise self.error(self.last_line, f"expected {what}, found the end of the file")
        tok, line = self.items[self.pos]
        if not _NUMBER.match(tok):
            raise self.error(line, f"expected {what} (a number), got {tok!r}")
        if not np.isfinite(float(tok)):  # 1e999: past float64's range
            raise self.error(line, f"expected {what} (a finite number), got {tok!r}")
        self.pos += 1
        return float(tok), line

    def integer(self, what: str, minimum: int) -> tuple[int, int]:
        value, line = self.number(what)
        if value != int(value) or value < minimum:
            raise self.error(line, f"expected {what} (an integer >= {minimum}), got {value:g}")
        return int(value), line

    def array(self, count: int, what: str) -> tuple[np.ndarray, list[int]]:
        """`count` numbers; a short file says how many of `what` it did find."""
        if self.pos + count > len(self.items):
            for tok, line in self.items[self.pos :]:  # a bad token is the clearer error
                if not _NUMBER.match(tok):
                    raise self.error(line, f"expected {what} (numbers), got {tok!r}")
            found = len(self.items) - self.pos
            raise self.error(self.last_line, f"expected {count} {what}, found {found} and then the end of the file")
        values, lines = [], []
        for _ in range(count):
            v, line = self.number(f"one of the {count} {what}")
            values.append(v)
            lines.append(line)
        return np.array(values, dtype=np.float64), lines


def _read_lines(path: str) -> list[str]:
    if not os.path.isfile(path):
        raise JaxrtInputError("file not found; expected an IES (LM-63) photometric file", file=path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise JaxrtInputError(f"cannot read ({e.strerror or e}); expected an IES photometric file", file=path) from e
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # manufacturer text in a legacy code page
    # Split on line ends only (CRLF, LF, lone CR); str.splitlines would also split
    # on form feeds and other separators and shift the line numbers.
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _symmetry(h: np.ndarray, lines: list[int], tokens: _Tokens) -> str:
    first, last = h[0], h[-1]
    if len(h) == 1:
        return "rotational"
    if first == 0.0 and last == 90.0:
        return "quadrant"
    if (first == 0.0 and last == 180.0) or (first == 90.0 and last == 270.0):
        return "bilateral"
    if first == 0.0 and 180.0 < last <= 360.0:
        return "full"
    raise tokens.error(
        lines[-1],
        f"unsupported horizontal angle range {first:g}..{last:g}; expected one angle, "
        "0..90 (quadrant), 0..180 or 90..270 (bilateral) or 0..360 (full)",
    )


def _check_increasing(values: np.ndarray, lines: list[int], what: str, lo: float, hi: float, tokens: _Tokens):
    for k, (v, line) in enumerate(zip(values, lines)):
        if not lo <= v <= hi:
            raise tokens.error(line, f"{what} {v:g} is outside [{lo:g}, {hi:g}] degrees")
        if k and v <= values[k - 1]:
            raise tokens.error(line, f"{what} must increase; got {v:g} after {values[k - 1]:g}")


def parse_ies(path) -> IESProfile:
    """Read an IES LM-63 file (1986, 1991, 1995, 2002) into an :class:`IESProfile`.

    Header lines (version, ``[KEY] value`` keywords, free text) run up to the
    ``TILT=`` line; after it every number is whitespace-separated, line breaks
    anywhere.  Tokens after the last candela value are an error (they usually mean
    nV or nH is wrong).

    **Raises:** :class:`~jaxrt.errors.JaxrtInputError` (``str`` is
    ``"<file>: line N: <what was expected>"``) for a missing file, no ``TILT=``
    line, TILT other than NONE, a non-numeric or missing value, photometric type
    other than 1 (C), nV or nH < 1, angles not increasing or outside their range,
    a negative candela value or a non-positive multiplier.
    """
    file = os.fspath(path)
    lines = _read_lines(file)

    version, keywords, last_key, tilt_index = "LM-63-1986", {}, None, None
    for i, raw in enumerate(lines):
        line = raw.strip()
        m = _VERSION.match(line) if i == 0 else None
        if m is not None:
            year = m.group(1)
            version = "LM-63-" + (year if len(year) == 4 else "19" + year)
            continue
        if i == 0 and line.upper().startswith("IESNA"):
            version = line  # an IESNA version we do not know: kept verbatim
            continue
        tilt = _TILT.match(line)
        if tilt:
            tilt_index = i
            if tilt.group(1).upper() != "NONE":
                raise JaxrtInputError(
                    f"TILT={tilt.group(1)} is not supported; expected TILT=NONE (lamp-tilt tables are not implemented)",
                    file=file,
                    key=f"line {i + 1}",
                )
            break
        kw = _KEYWORD.match(line)
        if kw:
            key, value = kw.group(1).strip().upper(), kw.group(2).strip()
            if key == "MORE" and last_key is not None:
                key, value = last_key, keywords[last_key] + "\n" + value
            elif key in keywords:
                value = keywords[key] + "\n" + value
            keywords[key] = value
            last_key = key
    if tilt_index is None:
        last = max((i + 1 for i, s in enumerate(lines) if s.strip()), default=1)
        raise JaxrtInputError(
            "expected a TILT= line after the header, found the end of the file", file=file, key=f"line {last}"
        )

    t = _Tokens(file, lines, tilt_index + 1)
    lamps, _ = t.integer("the number of lamps", 1)
    lumens, _ = t.number("lumens per lamp")
    multiplier, m_line = t.number("the candela multiplier")
    if multiplier <= 0:
        raise t.error(m_line, f"expected a positive candela multiplier, got {multiplier:g}")
    n_v, _ = t.integer("the number of vertical angles", 1)
    n_h, _ = t.integer("the number of horizontal angles", 1)
    ptype, p_line = t.integer("the photometric type", 1)
    if ptype != 1:
        name = {2: "type B", 3: "type A"}.get(ptype, "unknown")
        raise t.error(p_line, f"photometric type {ptype} ({name}) is not supported; expected 1 (type C)")
    units, _ = t.integer("the units type", 1)
    width, _ = t.number("the luminous width")
    length, _ = t.number("the luminous length")
    height, _ = t.number("the luminous height")
    ballast, _ = t.number("the ballast factor")
    t.number("the ballast-lamp photometric factor (future use)")
    watts, _ = t.number("input watts")

    vertical, v_lines = t.array(n_v, "vertical angles")
    _check_increasing(vertical, v_lines, "vertical angle", 0.0, 180.0, t)
    horizontal, h_lines = t.array(n_h, "horizontal angles")
    _check_increasing(horizontal, h_lines, "horizontal angle", 0.0, 360.0, t)
    symmetry = _symmetry(horizontal, h_lines, t)
    values, c_lines = t.array(n_h * n_v, f"candela values ({n_h} horizontal x {n_v} vertical angles)")
    negative = np.flatnonzero(values < 0)
    if negative.size:
        k = negative[0]
        raise t.error(c_lines[k], f"expected a candela value >= 0, got {values[k]:g}")
    if t.pos < len(t.items):
        tok, line = t.items[t.pos]
        raise t.error(line, f"unexpected {tok!r} after the {n_h * n_v} candela values (is nV or nH wrong?)")

    candela = values.reshape(n_h, n_v) * multiplier
    if not np.all(candela <= FLOAT32_MAX):
        # The profile is float32 on the device, where these candela would be infinite.
        raise t.error(m_line, f"the candela multiplier {multiplier:g} takes the profile's peak to "
                              f"{float(np.max(values)) * multiplier:g} cd, past float32's {FLOAT32_MAX:.4g}")
    for a in (vertical, horizontal, candela):
        a.setflags(write=False)
    return IESProfile(
        file=file,
        version=version,
        keywords=keywords,
        lamps=lamps,
        lumens_per_lamp=lumens,
        multiplier=multiplier,
        vertical=vertical,
        horizontal=horizontal,
        candela=candela,
        watts=watts,
        symmetry=symmetry,
        ballast_factor=ballast,
        units_type=units,
        width=width,
        length=length,
        height=height,
    )


def ies_table(profile: IESProfile, scale: float = 1.0) -> IESTable:
    """The device table for :func:`candela_local`: the expanded profile, candela
    times `scale` (e.g. a ballast factor or :func:`normalize_to_flux`), float32."""
    horizontal, candela = profile.expanded()
    vertical = profile.vertical
    if len(vertical) == 1:  # one measured angle: a zero-width interval, so nV >= 2
        vertical = np.repeat(vertical, 2)
        candela = np.repeat(candela, 2, axis=1)
    return IESTable(
        vertical=to_device(vertical, jnp.float32),
        horizontal=to_device(horizontal, jnp.float32),
        candela=to_device(candela * scale, jnp.float32),
    )


def _bracket(grid, x):
    """Index i and weight t in [0, 1] with x ~ grid[i] + t (grid[i+1] - grid[i])."""
    i = jnp.clip(jnp.searchsorted(grid, x, side="right") - 1, 0, grid.shape[0] - 2)
    lo, hi = grid[i], grid[i + 1]
    width = hi - lo
    t = jnp.where(width > 0, (x - lo) / jnp.where(width > 0, width, 1.0), 0.0)
    return i, jnp.clip(t, 0.0, 1.0)


def candela_local(table: IESTable, w) -> jax.Array:
    """Intensity (n,) in candela towards unit directions `w` (n, 3) given in the
    light's local frame (module docstring: +z is gamma = 0, C = 0 along +x and
    increasing towards +y).  Bilinear in (C, gamma); zero outside the measured
    vertical range.  Jittable; differentiable in `table.candela`."""
    w = jnp.asarray(w)
    gamma = jnp.degrees(atan2(jnp.hypot(w[:, 0], w[:, 1]), w[:, 2]))
    c = jnp.mod(jnp.degrees(atan2(w[:, 1], w[:, 0])), 360.0)
    j, tv = _bracket(table.vertical, gamma)
    i, th = _bracket(table.horizontal, c)
    cd = table.candela
    lower = (1.0 - tv) * cd[i, j] + tv * cd[i, j + 1]
    upper = (1.0 - tv) * cd[i + 1, j] + tv * cd[i + 1, j + 1]
    value = (1.0 - th) * lower + th * upper
    inside = (gamma >= table.vertical[0] - _GAMMA_SLACK_DEG) & (gamma <= table.vertical[-1] + _GAMMA_SLACK_DEG)
    return jnp.where(inside, value, 0.0)


def ies_flux(profile: IESProfile) -> float:
    """Total luminous flux in lumens: the exact integral of the bilinear intensity
    of :func:`candela_local` over the sphere, sum over cells of
    ``integral I(C, gamma) sin(gamma) dgamma dC`` (radians), in float64.

    Along C the integrand is linear within a cell, so each C interval contributes
    its width times the mean of its two rows.  Along gamma a row is piecewise
    linear, and on [a, b] (h = b - a)

        integral (b - g) / h sin g dg = cos a - (sin b - sin a) / h
        integral (g - a) / h sin g dg = (sin b - sin a) / h - cos b,

    with sin b - sin a = 2 cos((a + b) / 2) sin(h / 2) to avoid cancellation.
    """
    horizontal, candela = profile.expanded()
    a, b = np.radians(profile.vertical[:-1]), np.radians(profile.vertical[1:])
    if a.size == 0:
        return 0.0  # one vertical angle: a zero-measure set of directions
    h = b - a
    ds = 2.0 * np.cos(0.5 * (a + b)) * np.sin(0.5 * h)
    w_lo, w_hi = np.cos(a) - ds / h, ds / h - np.cos(b)
    rows = candela[:, :-1] @ w_lo + candela[:, 1:] @ w_hi  # (m,) integral over gamma
    dc = np.diff(np.radians(horizontal))
    return float(np.sum(dc * 0.5 * (rows[:-1] + rows[1:])))


def normalize_to_flux(profile: IESProfile, lumens: float) -> float:
    """The `scale` for :func:`ies_table` that makes the profile emit `lumens`."""
    flux = ies_flux(profile)
    if not flux > 0:
        raise JaxrtInputError("the profile emits no light; cannot normalise it to a flux", file=profile.file)
    return float(lumens) / flux


def c0_reference(nadir) -> np.ndarray:
    """The world axis (3,) that C = 0 is projected from: the one least aligned with
    the unit `nadir` (3,)."""
    return np.eye(3)[int(np.argmin(np.abs(np.asarray(nadir))))]


def ies_frame(nadir, rotation_deg, reference, xp=np):
    """Rows x, y, z (3, 3) of a profiled light's space in world coordinates: z the
    unit `nadir` (gamma = 0), x (C = 0) the `reference` axis projected perpendicular
    to z and turned by `rotation_deg` about z, y = z x x.  `xp` is numpy (the loader,
    float64) or jax.numpy (a spot's direction set by name, traced)."""
    z = nadir
    x = reference - xp.dot(reference, z) * z
    x = x / xp.linalg.norm(x)
    angle = xp.radians(rotation_deg)
    y = xp.cross(z, x)
    x, y = xp.cos(angle) * x + xp.sin(angle) * y, -xp.sin(angle) * x + xp.cos(angle) * y
    return xp.stack([x, y, z])


def profile_candela(tables: tuple[IESTable | None, ...], frames, light, w) -> jax.Array:
    """(n,) candela towards world directions `w` (n, 3) of each lane's `light` (n,),
    an index into one kind's `tables` (a table or None per light, None: 1) and
    `frames` (L, 3, 3) (rows of light space).  Only the profiles present are traced."""
    local = jnp.einsum("nij,nj->ni", frames[light], w)
    profile = jnp.ones(w.shape[0])
    for j, table in enumerate(tables):
        if table is not None:
            profile = jnp.where(light == j, candela_local(table, local), profile)
    return profile


def azimuthal_mean(table: IESTable, gamma_deg) -> np.ndarray:
    """Host side: the mean over C of :func:`candela_local` at vertical angles
    `gamma_deg` (k,), in candela, float64.  Exact: the bilinear lookup is linear in
    C within a cell, so a column's mean is the trapezoid sum over C, and linear in
    gamma between measured angles, so the mean is too (zero outside the measured
    range, as the lookup)."""
    vertical = np.asarray(table.vertical, np.float64)
    horizontal = np.asarray(table.horizontal, np.float64)
    candela = np.asarray(table.candela, np.float64)
    column = np.diff(horizontal) @ (0.5 * (candela[:-1] + candela[1:])) / 360.0  # (nV,)
    gamma = np.asarray(gamma_deg, np.float64)
    inside = (gamma >= vertical[0]) & (gamma <= vertical[-1])
    return np.where(inside, np.interp(gamma, vertical, column), 0.0)
