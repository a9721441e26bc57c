"""Typed rig description: dataclasses in SI units, loaded from TOML and validated once.

A rig file has three sections:

``[shaker]``
    the linear oscillator: ``mass`` (kg), ``stiffness`` (N/m), ``damping`` (N s/m),
    ``force`` (N, amplitude of the harmonic force).
``[attachment]``
    the hardening attachment, in one of two forms (``form = "wrapped"``, the
    default, or ``form = "direct"``):

    * wrapped wire (paper, Section 4): ``container_diameter`` D, ``tube_diameter``
      d_m, ``line_diameter`` d_w, ``line_modulus`` E, ``stretch`` Δ, optional
      ``wire_length`` l_w (default (2 + π/4) D), ``mass`` m, ``pairs`` n, ``damping`` c_1.
      Then l = (D - d_m)/2, ε = Δ/l_w, l0 = l/(1+ε), k = E π d_w²/(4 l0)  (Eq. 5).
    * direct: ``line_stiffness`` k (N/m, per line segment), ``length`` l,
      ``free_length`` l0, ``mass``, ``pairs``, ``damping``, optional ``tube_diameter``.
``[geometry]`` (optional; what only the Drake model needs)
    ``tube_length`` l_m, ``com_offset`` l_G (axial offset of the centre of mass from
    the intersection point of the lines; positive away from the shaker),
    ``plane_spacing`` (axial distance between the two planes of lines when n ≥ 4),
    ``shaker_axis`` ("horizontal" or "vertical"), ``gravity`` (m/s²).

Everything downstream trusts a :class:`Rig`: it is validated here, at the boundary. Besides
types, signs and required keys, a rig must be physically plausible, each limit named in its
error message: every non-zero SI input of magnitude 1e-15 … 1e15 (:data:`SI_MAGNITUDE`);
a wrapped line thinner than the gap it spans (d_w < l = (D - d_m)/2) and strained below
:data:`MAX_STRAIN` (ε = Δ/l_w < 10 %); at most :data:`MAX_PAIRS` pairs; two planes of
lines (n ≥ 4) a positive distance apart; gravity at most :data:`MAX_GRAVITY`; a name that
is a non-empty printable string; and (μ, Ω0, γ, ζ_s, ζ) within the ranges the analysis
handles (:data:`design.physics.params.DIMENSIONLESS_RANGES`).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from .errors import InputError, check_table, finite_number, positive_int, read_toml
from .formulas import (RIG_ORIGIN, check_ranges, default_wire_length, dimensionless_arrays,
                       k1_k3, wrapped_lines)



def _models_dir() -> Path:
    """The folder of the Drake model files and the paper's rigs.

    The repository keeps them once, in its top-level ``models/``; pyproject.toml maps that
    folder to the package ``design.models``, so a wheel (``pip install .``) carries them as
    ``design/models/`` inside the installed package. A source tree or an editable install
    (``pip install -e .``) has no ``design/models/`` and finds the repository's ``models/``
    beside the package. Found from this file's location, so the copy of ``design`` that
    runs always uses its own model files.
    """
    here = Path(__file__).resolve().parent
    for folder in (here / "models", here.parent / "models"):
        if (folder / "package.xml").is_file():
            return folder
    return here / "models"


MODELS_DIR = _models_dir()
PAPER_RIGS = {"table3": "table3.toml", "table1": "table1.toml"}


@dataclass(frozen=True)
class Shaker:
    """The linear oscillator (the shaker's moving head on its suspension)."""

    mass: float  # m_s, kg
    stiffness: float  # k_s, N/m
    damping: float  # c_s, N s/m
    force: float  # F, N, amplitude of F cos(ωt)


@dataclass(frozen=True)
class Attachment:
    """The nonlinear attachment, resolved to per-line stiffness and lengths.

    For the wrapped form the construction inputs are kept alongside (otherwise None).
    """

    form: str  # "wrapped" or "direct"
    mass: float  # m, kg (tube + accelerometer)
    pairs: int  # n: n pairs = 2n line segments
    damping: float  # c_1, N s/m
    line_stiffness: float  # k, N/m, per line segment
    length: float  # l, m, assembled length of a segment
    free_length: float  # l0, m, unstretched length of a segment
    tube_diameter: float | None = None  # d_m, m
    container_diameter: float | None = None  # D, m
    line_diameter: float | None = None  # d_w, m
    line_modulus: float | None = None  # E, Pa
    stretch: float | None = None  # Δ, m
    wire_length: float | None = None  # l_w, m


@dataclass(frozen=True)
class Geometry:
    """Geometry that only the multibody model needs (defaults where the paper is silent)."""

    tube_length: float = 0.02  # l_m, m
    com_offset: float = 0.0  # l_G, m
    plane_spacing: float | None = None  # m; None: half the tube length
    shaker_axis: str = "horizontal"
    gravity: float = 9.81  # m/s²

    def spacing(self) -> float:
        return self.plane_spacing if self.plane_spacing is not None else 0.5 * self.tube_length


@dataclass(frozen=True)
class Materials:
    """What the parts are made of, by name (optional ``[materials]``: ``line``, ``container``,
    ``tube``): the room's drift of the pre-tension reads them (docs/environment.md). A name
    is looked up in the catalogue's or the shipped materials where it is used; one not given
    is the catalogue's default (nylon 6 line, PET jar, acrylic tube)."""

    line: str | None = None
    container: str | None = None
    tube: str | None = None

    def given(self) -> dict[str, str]:
        return {k: v for k, v in asdict(self).items() if v is not None}


MATERIAL_ROLES = tuple(f.name for f in fields(Materials))  # line, container, tube


@dataclass(frozen=True)
class Rig:
    shaker: Shaker
    attachment: Attachment
    geometry: Geometry = field(default_factory=Geometry)
    name: str = "rig"
    materials: Materials = field(default_factory=Materials)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def wrapped_attachment(*, container_diameter: float, tube_diameter: float, line_diameter: float,
                       line_modulus: float, stretch: float, mass: float, pairs: int,
                       damping: float, wire_length: float | None = None,
                       source: str | None = None) -> Attachment:
    """Resolve the wrapped-wire construction into (k, l, l0) by Eq. (5)."""
    if not container_diameter > tube_diameter:
        raise InputError("attachment.container_diameter", container_diameter,
                         f"must exceed tube_diameter = {tube_diameter!r} m (D > d_m)", source)
    length, _, free_length, k = wrapped_lines(container_diameter, tube_diameter, line_diameter,
                                              line_modulus, stretch, wire_length)
    return Attachment(form="wrapped", mass=mass, pairs=pairs, damping=damping,
                      line_stiffness=k, length=length, free_length=free_length,
                      tube_diameter=tube_diameter, container_diameter=container_diameter,
                      line_diameter=line_diameter, line_modulus=line_modulus,
                      stretch=stretch, wire_length=wire_length)


# The numbers of a rig file: section -> field -> SI unit (the one table; the studies' input
# names, ``section.field``, and their display units are read from it).
SHAKER_FIELDS = {"mass": "kg", "stiffness": "N/m", "damping": "N s/m", "force": "N"}
WRAPPED_FIELDS = {"container_diameter": "m", "tube_diameter": "m", "line_diameter": "m",
                  "line_modulus": "Pa", "stretch": "m", "wire_length": "m", "mass": "kg",
                  "damping": "N s/m"}
DIRECT_FIELDS = {"line_stiffness": "N/m", "length": "m", "free_length": "m", "mass": "kg",
                 "damping": "N s/m", "tube_diameter": "m"}
GEOMETRY_FIELDS = {"tube_length": "m", "com_offset": "m", "plane_spacing": "m",
                   "shaker_axis": "", "gravity": "m/s²"}
# how an SI unit is shown to people: (display unit, scale), shown = SI * scale
DISPLAY_UNITS = {"kg": ("g", 1e3), "m": ("mm", 1e3), "Pa": ("GPa", 1e-9)}


def display_unit(si: str) -> tuple[str, float]:
    """(display unit, scale) of an SI unit: mm for m, g for kg, GPa for Pa, else itself."""
    return DISPLAY_UNITS.get(si, (si, 1.0))


_SHAKER_KEYS = SHAKER_FIELDS
# required numbers of each attachment form (the optional ones are checked on their own)
_WRAPPED_KEYS = {k: u for k, u in WRAPPED_FIELDS.items() if k != "wire_length"}
_DIRECT_KEYS = {k: u for k, u in DIRECT_FIELDS.items() if k != "tube_diameter"}
_GEOMETRY_KEYS = set(GEOMETRY_FIELDS)
_ZERO_OK = {"damping", "stretch"}


def _check_keys(section: str, table: Any, allowed: set[str], required: set[str],
                source: str | None) -> dict:
    return check_table(section, table, allowed, required, source,
                       prefix="" if section == "rig" else None)


# Plausibility limits, checked once at load (each named in its error message).
SI_MAGNITUDE = (1e-15, 1e15)  # |x| of every non-zero SI input: beyond, no physical rig
MAX_STRAIN = 0.10  # ε = Δ/l_w of a wrapped line: about the yield strain of nylon monofilament
MAX_PAIRS = 100  # n: the paper's rigs have 2 and 4
MAX_GRAVITY = 100.0  # m/s², about 10 g


def si_number(field: str, value: Any, source: str | None, unit: str, *, positive: bool = False,
              nonnegative: bool = False) -> float:
    """A finite number (:func:`finite_number`) of physical magnitude (:data:`SI_MAGNITUDE`):
    every number of a rig file, and of a shaker file (:mod:`design.study.catalogue`)."""
    v = finite_number(field, value, source=source, unit=unit, positive=positive,
                      nonnegative=nonnegative)
    lo, hi = SI_MAGNITUDE
    if v != 0 and not lo <= abs(v) <= hi:
        raise InputError(field, value, f"is no physical value ({unit}): the magnitude of a rig's "
                         f"SI inputs lies between {lo:g} and {hi:g}", source)
    return v


def _numbers(section: str, table: dict, units: dict[str, str], source: str | None) -> dict:
    out = {}
    for key, unit in units.items():
        if key in table:
            out[key] = si_number(f"{section}.{key}", table[key], source, unit,
                                 positive=key not in _ZERO_OK, nonnegative=True)
    return out


def _check_name(value: Any, source: str | None) -> str:
    if not isinstance(value, str) or not value.strip() or not value.isprintable():
        raise InputError("name", value, "must be a non-empty string of printable characters",
                         source)
    return value


def _check_wrapped(at: dict, nums: dict, wire_length: float | None, source: str | None) -> None:
    """The wrapped construction is buildable: the line fits its gap, the strain is elastic."""
    D, dm = nums["container_diameter"], nums["tube_diameter"]
    if not D > dm:
        raise InputError("attachment.container_diameter", at["container_diameter"],
                         f"must exceed tube_diameter = {dm!r} m (D > d_m)", source)
    gap = 0.5 * (D - dm)
    if not nums["line_diameter"] < gap:
        raise InputError("attachment.line_diameter", at["line_diameter"],
                         f"must be less than the gap the line spans, l = (D - d_m)/2 = {gap:.6g} m",
                         source)
    lw = default_wire_length(D) if wire_length is None else wire_length
    strain = nums["stretch"] / lw
    if not strain < MAX_STRAIN:
        raise InputError("attachment.stretch", at["stretch"],
                         f"gives the line a strain Δ/l_w = {strain:.3g} (l_w = {lw:.6g} m); it must "
                         f"stay below {MAX_STRAIN:g} ({MAX_STRAIN:.0%}, about the yield strain of "
                         "a nylon line)", source)


def _check_dimensionless(rig: "Rig", source: str | None) -> None:
    """The rig's (μ, Ω0, γ, ζ_s, ζ) within the ranges the analysis handles."""
    s, a = rig.shaker, rig.attachment
    k1, k3 = k1_k3(a.line_stiffness, a.length, a.free_length, a.pairs)
    d = dimensionless_arrays(s.mass, s.stiffness, s.damping, s.force, a.mass, k1, k3, a.damping)
    check_ranges(d, origin=RIG_ORIGIN, source=source)


def rig_from_dict(data: dict, *, name: str = "rig", source: str | None = None) -> Rig:
    """Build and validate a :class:`Rig` from a parsed TOML mapping (SI units)."""
    _check_keys("rig", data, {"shaker", "attachment", "geometry", "name", "materials"},
                {"shaker", "attachment"}, source)
    name = _check_name(data["name"], source) if "name" in data else name
    sh = _check_keys("shaker", data["shaker"], set(_SHAKER_KEYS), set(_SHAKER_KEYS), source)
    shaker = Shaker(**_numbers("shaker", sh, _SHAKER_KEYS, source))

    attachment = _attachment(data["attachment"], source)
    geometry = _geometry(data.get("geometry"), attachment, source)
    rig = Rig(shaker=shaker, attachment=attachment, geometry=geometry, name=name,
              materials=_materials(data.get("materials"), source))
    _check_dimensionless(rig, source)
    return rig


def _materials(table: Any, source: str | None) -> Materials:
    """The optional [materials] table: a material name per role."""
    if table is None:
        return Materials()
    t = _check_keys("materials", table, set(MATERIAL_ROLES), set(), source)
    for role, v in t.items():
        if not (isinstance(v, str) and v.strip() and v == v.strip()):
            raise InputError(f"materials.{role}", v, "must be a material's name, e.g. "
                             '"nylon6", "pvdf", "PET" (docs/environment.md)', source)
    return Materials(**t)


def _attachment(at: Any, source: str | None) -> Attachment:
    """The [attachment] table in either form, resolved (Eq. 5 for the wrapped wire)."""
    if not isinstance(at, dict):
        raise InputError("attachment", at, "must be a TOML table", source)
    form = at.get("form", "wrapped")
    if form not in ("wrapped", "direct"):
        raise InputError("attachment.form", form, 'must be "wrapped" or "direct"', source)
    if form == "wrapped":
        allowed = set(_WRAPPED_KEYS) | {"form", "pairs", "wire_length"}
        _check_keys("attachment", at, allowed, set(_WRAPPED_KEYS) | {"pairs"}, source)
        nums = _numbers("attachment", at, _WRAPPED_KEYS, source)
        wl = None
        if "wire_length" in at:
            wl = si_number("attachment.wire_length", at["wire_length"], source, "m", positive=True)
        pairs = _pairs(at["pairs"], source)
        if not nums["line_modulus"] > 0:
            raise InputError("attachment.line_modulus", at["line_modulus"], "must be positive (Pa)", source)
        _check_wrapped(at, nums, wl, source)
        attachment = wrapped_attachment(**nums, pairs=pairs, wire_length=wl, source=source)
        if not attachment.free_length < attachment.length:
            raise InputError("attachment.stretch", at["stretch"],
                             "must be positive: a slack line (l0 >= l) gives no hardening attachment",
                             source)
    else:
        allowed = set(_DIRECT_KEYS) | {"form", "pairs", "tube_diameter"}
        _check_keys("attachment", at, allowed, set(_DIRECT_KEYS) | {"pairs"}, source)
        nums = _numbers("attachment", at, _DIRECT_KEYS, source)
        pairs = _pairs(at["pairs"], source)
        if not nums["free_length"] < nums["length"]:
            raise InputError("attachment.free_length", at["free_length"],
                             f"must be less than length = {nums['length']!r} m (l0 < l: a slack "
                             "line gives no hardening attachment)", source)
        dm = None
        if "tube_diameter" in at:
            dm = si_number("attachment.tube_diameter", at["tube_diameter"], source, "m",
                           positive=True)
        attachment = Attachment(form="direct", pairs=pairs, tube_diameter=dm, **nums)

    return attachment


def _geometry(g: Any, attachment: Attachment, source: str | None) -> Geometry:
    """The optional [geometry] table (what only the Drake model needs)."""
    if g is None:
        return Geometry()
    g = _check_keys("geometry", g, _GEOMETRY_KEYS, set(), source)
    kw: dict[str, Any] = {}
    if "tube_length" in g:
        kw["tube_length"] = si_number("geometry.tube_length", g["tube_length"], source, "m",
                                      positive=True)
    if "com_offset" in g:
        kw["com_offset"] = si_number("geometry.com_offset", g["com_offset"], source, "m")
    if "plane_spacing" in g:
        kw["plane_spacing"] = si_number("geometry.plane_spacing", g["plane_spacing"], source,
                                        "m", nonnegative=True)
        if attachment.pairs >= 4 and not kw["plane_spacing"] > 0:
            raise InputError("geometry.plane_spacing", g["plane_spacing"],
                             f"must be positive for pairs = {attachment.pairs} (two planes of "
                             "lines; at zero spacing they give no tilt stiffness)", source)
    if "gravity" in g:
        kw["gravity"] = si_number("geometry.gravity", g["gravity"], source, "m/s²",
                                  nonnegative=True)
        if kw["gravity"] > MAX_GRAVITY:
            raise InputError("geometry.gravity", g["gravity"],
                             f"must be at most {MAX_GRAVITY:g} m/s² (about 10 g; Earth: 9.81)",
                             source)
    if "shaker_axis" in g:
        if g["shaker_axis"] not in ("horizontal", "vertical"):
            raise InputError("geometry.shaker_axis", g["shaker_axis"],
                             'must be "horizontal" or "vertical"', source)
        kw["shaker_axis"] = g["shaker_axis"]
    geometry = Geometry(**kw)
    if abs(geometry.com_offset) > geometry.tube_length:
        raise InputError("geometry.com_offset", geometry.com_offset,
                         f"must lie within the tube (|l_G| <= tube_length = {geometry.tube_length!r} m)",
                         source)
    return geometry


def _pairs(value: Any, source: str | None) -> int:
    n = positive_int("attachment.pairs", value, source=source)
    if n > MAX_PAIRS:
        raise InputError("attachment.pairs", value, f"must be at most {MAX_PAIRS} (the paper's rigs "
                         "have 2 and 4 pairs of lines)", source)
    return n


def load_rig(path: str | Path) -> Rig:
    """Load and validate a rig file (TOML, SI units)."""
    data, src = read_toml(path, "RIG", f"no such rig file (the paper's rigs are in {MODELS_DIR})")
    return rig_from_dict(data, name=Path(path).stem, source=src)


def toml_number(v: float) -> str:
    """A float as a person would have typed it, safe to read back.

    Values computed from parts (0.004 + 0.0005 = 0.0045000000000000005) are written with the
    fewest significant digits that come back within 1e-12 (relative) of the value
    (``0.0045``; 1/600 as ``0.001666666666667``); a value typed with at most 12 digits
    comes back exactly. Large round numbers get an exponent (``3e9``, not
    ``3000000000.0``); every string is a TOML float.
    """
    v = float(v)
    if v != v or abs(v) == float("inf"):  # nan, inf: TOML's own words
        return repr(v)
    w = v
    if float(f"{v:.12g}") != v:  # not as typed: the fewest digits within 1e-12
        for digits in range(1, 18):  # 17 digits always round-trip exactly
            w = float(f"{v:.{digits}g}")
            if abs(w - v) <= 1e-12 * abs(v):
                break
    s = repr(w)
    if "e" not in s and abs(w) >= 1e5 and s.endswith(".0"):
        digits = len(s[:-2].lstrip("-").rstrip("0"))  # 3000000000.0 -> 1 digit
        sci = f"{w:.{max(digits - 1, 0)}e}"
        s = sci if len(sci) < len(s) else s
    if "e" in s:
        mant, exp = s.split("e")
        s = f"{mant}e{int(exp)}"  # 5e-05 -> 5e-5, 3e+09 -> 3e9
    return s


def rig_to_toml(rig: Rig, *, exact: bool = False) -> str:
    """Write a rig back as TOML (the inverse of :func:`load_rig`), numbers by
    :func:`toml_number`, or, if the file read back would not be a valid rig (a free length
    within 1e-12 of the length written as the length: a slack line), every number exactly
    (``exact``: Python's shortest round-trip repr)."""
    a = rig.attachment
    _n = _exact_number if exact else toml_number
    # ensure_ascii=False: a name beyond the BMP (an emoji) as itself, not as the surrogate
    # pair escapes that JSON writes and TOML refuses
    lines = [f"name = {json.dumps(rig.name, ensure_ascii=False)}", "", "[shaker]"]
    s = rig.shaker
    lines += [f"mass = {_n(s.mass)}  # kg", f"stiffness = {_n(s.stiffness)}  # N/m",
              f"damping = {_n(s.damping)}  # N s/m", f"force = {_n(s.force)}  # N", "", "[attachment]"]
    if a.form == "wrapped":
        lines += ['form = "wrapped"', f"container_diameter = {_n(a.container_diameter)}  # m",
                  f"tube_diameter = {_n(a.tube_diameter)}  # m",
                  f"line_diameter = {_n(a.line_diameter)}  # m",
                  f"line_modulus = {_n(a.line_modulus)}  # Pa", f"stretch = {_n(a.stretch)}  # m"]
        if a.wire_length is not None:
            lines.append(f"wire_length = {_n(a.wire_length)}  # m")
    else:
        lines += ['form = "direct"', f"line_stiffness = {_n(a.line_stiffness)}  # N/m",
                  f"length = {_n(a.length)}  # m", f"free_length = {_n(a.free_length)}  # m"]
        if a.tube_diameter is not None:
            lines.append(f"tube_diameter = {_n(a.tube_diameter)}  # m")
    lines += [f"mass = {_n(a.mass)}  # kg", f"pairs = {a.pairs}", f"damping = {_n(a.damping)}  # N s/m",
              "", "[geometry]"]
    g = rig.geometry
    lines += [f"tube_length = {_n(g.tube_length)}  # m", f"com_offset = {_n(g.com_offset)}  # m"]
    if g.plane_spacing is not None:
        lines.append(f"plane_spacing = {_n(g.plane_spacing)}  # m")
    lines += [f'shaker_axis = "{g.shaker_axis}"', f"gravity = {_n(g.gravity)}  # m/s²", ""]
    if rig.materials.given():
        lines += ["[materials]  # what the parts are made of: the room's drift (docs/environment.md)"]
        lines += [f"{k} = {json.dumps(v, ensure_ascii=False)}" for k, v in rig.materials.given().items()]
        lines += [""]
    text = "\n".join(lines)
    if not exact:
        import tomllib

        try:
            rig_from_dict(tomllib.loads(text), name=rig.name)
        except InputError:  # rounding made it invalid; the exact numbers are the rig's own
            return rig_to_toml(rig, exact=True)
    return text


def _exact_number(v: float) -> str:
    """A float exactly as stored (the shortest repr that reads back to the same double)."""
    s = repr(float(v))
    return s if any(ch in s for ch in ".en") else s + ".0"  # inf, nan; 1e-05 is TOML too


def with_changes(rig: Rig, **changes: Any) -> Rig:
    """A copy of ``rig`` with named inputs changed, re-resolved through Eq. (5).

    Keys are ``shaker.<field>``, ``attachment.<field>`` or ``geometry.<field>``, or a bare
    field name that is unique across the sections (e.g. ``stretch``).
    """
    data = {"shaker": asdict(rig.shaker), "geometry": asdict(rig.geometry)}
    a = rig.attachment
    if a.form == "wrapped":
        data["attachment"] = {k: getattr(a, k) for k in
                              ("container_diameter", "tube_diameter", "line_diameter",
                               "line_modulus", "stretch", "mass", "pairs", "damping")}
        if a.wire_length is not None:
            data["attachment"]["wire_length"] = a.wire_length
    else:
        data["attachment"] = {"form": "direct", "line_stiffness": a.line_stiffness,
                              "length": a.length, "free_length": a.free_length, "mass": a.mass,
                              "pairs": a.pairs, "damping": a.damping}
        if a.tube_diameter is not None:
            data["attachment"]["tube_diameter"] = a.tube_diameter
    if data["geometry"]["plane_spacing"] is None:
        del data["geometry"]["plane_spacing"]
    for key, value in changes.items():
        if "." in key:
            sec, fld = key.split(".", 1)
        else:
            secs = [s for s in ("shaker", "attachment", "geometry") if key in data[s]]
            if len(secs) != 1:
                raise InputError("param", key, "must name one rig input, e.g. stretch, "
                                 "attachment.mass or shaker.force")
            sec, fld = secs[0], key
        if sec not in data or (fld not in data[sec] and not (sec == "attachment" and fld == "wire_length")):
            raise InputError("param", key, "is not an input of this rig")
        data[sec][fld] = value
    if rig.materials.given():
        data["materials"] = rig.materials.given()
    return rig_from_dict(data, name=rig.name)


def paper_rig_path(which: str = "table3") -> Path:
    """The file of one of the paper's rigs shipped with the package: "table3" or "table1"."""
    if which not in PAPER_RIGS:
        raise InputError("rig", which, f"must be one of {', '.join(PAPER_RIGS)}")
    return MODELS_DIR / PAPER_RIGS[which]


def paper_rig(which: str = "table3") -> Rig:
    """The paper's rigs shipped in ``models/``: "table3" or "table1"."""
    return load_rig(paper_rig_path(which))


__all__ = ["Shaker", "Attachment", "Geometry", "Rig", "load_rig", "rig_from_dict", "rig_to_toml",
           "wrapped_attachment", "wrapped_lines", "default_wire_length", "with_changes",
           "paper_rig", "paper_rig_path", "MODELS_DIR", "replace", "SHAKER_FIELDS",
           "WRAPPED_FIELDS", "DIRECT_FIELDS", "GEOMETRY_FIELDS", "display_unit", "si_number",
           "SI_MAGNITUDE"]
