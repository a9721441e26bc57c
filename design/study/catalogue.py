"""What a lab has: the shaker, a parts catalogue, build tolerances and test limits (TOML).

Two files describe the problem the optimiser solves (SI units throughout; defaults are
shipped in ``design/data/``):

shaker file (``design/data/shaker.toml``)
    ``name``; ``[shaker]`` ``mass`` m_s (kg), ``stiffness`` k_s (N/m), ``damping`` c_s
    (N s/m), ``force`` F (N, the test's force amplitude), exactly as in a rig file;
    ``[rating]`` (optional) ``force`` (N, rated sine force) and ``stroke`` (m,
    displacement amplitude limit, half the peak-to-peak travel).

catalogue file (``design/data/catalogue.toml``)
    ``name``;
    ``[attachment]`` ``pairs`` n, ``damping`` c_1 (N s/m, nominal), ``stretch_per_thickness``
    (Δ per metre of patch stack, 1 for the paper's use of patches), ``shaker_axis``,
    ``gravity`` (m/s²);
    ``[tolerances]`` half-widths of the build tolerances: ``stretch`` (m),
    ``line_diameter`` (m), ``line_modulus_fraction`` (-), ``damping_fraction`` (-),
    ``mass`` (kg);
    ``[limits]`` ``safety_factor`` (line tension ≤ breaking load / factor),
    ``displacement_fraction`` (max |z| ≤ fraction × l), ``band`` ([lo, hi] Hz, the test
    band), ``wobble_factor`` (lowest tilt/lateral mode ≥ factor × band hi),
    ``min_isola_band`` (Hz), ``min_gap`` (main / isola acceleration ratio at the start
    frequency of the test);
    parts, each an array of tables: ``[[container]]`` (``name``, ``inner_diameter`` D m,
    optional ``mass`` kg which joins m_s), ``[[line]]`` (``name``, ``diameter`` d_w m,
    ``modulus`` E Pa, ``breaking_load`` N), ``[[patch]]`` (``name``, ``thickness`` m,
    ``count`` how many can be stacked), ``[[tube]]`` (``name``, ``outer_diameter`` d_m m,
    ``length`` m, ``mass`` kg), ``[[accelerometer]]`` (``name``, ``mass`` kg),
    ``[[extra_mass]]`` (``name``, ``mass`` kg, ``count``);
    ``[ranges]`` (optional): a decision variable may be continuous instead of a list of
    parts: ``container_diameter = [lo, hi]`` (with ``container_mass``), ``line_diameter``
    (with ``line_modulus`` Pa and ``line_strength`` Pa, breaking load = strength × area),
    ``stretch`` (instead of patches), ``mass`` (instead of tube + accelerometer + extra
    masses; with ``tube_diameter`` and ``tube_length``), and ``grid`` (points per range in
    the global search, refined afterwards by the optimiser);
    ``[environment]`` (optional; :class:`~design.study.environment.EnvironmentBox`): the room's
    drift from its state at assembly, ``temperature`` (± K), ``humidity`` (± %RH),
    ``assembly_humidity`` (%RH), ``duration`` of the test (h), ``settle`` (h from assembly to
    the test's start), ``reference`` (h, t0 of the lines' relaxation law) and the default
    ``line_material``, ``container_material``, ``tube_material``;
    ``[materials.NAME]`` (optional): material data (``expansion`` 1/K, ``modulus_temperature``
    1/K, ``modulus_humidity`` 1/%RH, ``swelling`` 1/%RH, ``relaxation_per_decade``, ``source``)
    overriding or extending ``design/data/materials.toml``; containers, lines and tubes may
    name theirs with a ``material`` key (docs/environment.md).

Missing ``[attachment]``, ``[tolerances]`` and ``[limits]`` keys take the defaults below;
unknown keys are rejected. Every error is one :class:`~design.errors.InputError` line
naming the field, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ..errors import InputError, check_table, finite_number, positive_int, read_toml
from ..rig import MAX_GRAVITY, MAX_PAIRS, SHAKER_FIELDS, Shaker, si_number
from .environment import (EnvironmentBox, environment_from_dict, load_materials,
                          materials_from_dict)

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
DEFAULT_SHAKER = DATA_DIR / "shaker.toml"
DEFAULT_CATALOGUE = DATA_DIR / "catalogue.toml"


# ----------------------------------------------------------------------------------------
# Data
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ShakerSpec:
    """The lab's shaker: its linear model (Table 3's m_s, k_s, c_s, F) and its rating."""

    shaker: Shaker
    rated_force: float | None = None  # N, rated sine force
    stroke: float | None = None  # m, displacement amplitude limit
    name: str = "shaker"


@dataclass(frozen=True)
class Container:
    name: str
    inner_diameter: float  # D, m
    mass: float | None = None  # kg; joins m_s when given
    material: str | None = None  # a [materials] name (None: environment.container_material)


@dataclass(frozen=True)
class Line:
    name: str
    diameter: float  # d_w, m
    modulus: float  # E, Pa
    breaking_load: float  # N
    material: str | None = None  # a [materials] name (None: environment.line_material)

    @property
    def area(self) -> float:
        return math.pi * self.diameter**2 / 4.0


@dataclass(frozen=True)
class Patch:
    name: str
    thickness: float  # m
    count: int = 1  # how many of them can be stacked


@dataclass(frozen=True)
class Tube:
    name: str
    outer_diameter: float  # d_m, m
    length: float  # l_m, m
    mass: float  # kg
    material: str | None = None  # a [materials] name (None: environment.tube_material)


@dataclass(frozen=True)
class Accelerometer:
    name: str
    mass: float  # kg


@dataclass(frozen=True)
class ExtraMass:
    name: str
    mass: float  # kg
    count: int = 1


@dataclass(frozen=True)
class AttachmentDefaults:
    pairs: int = 4  # two planes of four lines (Section 3, Fig. 7)
    damping: float = 0.01  # c_1, N s/m (Table 3, the paper's estimate)
    stretch_per_thickness: float = 1.0  # Δ per metre of patch stack
    shaker_axis: str = "horizontal"
    gravity: float = 9.81  # m/s²


@dataclass(frozen=True)
class Tolerances:
    """Half-widths of the build tolerances (the worst case is taken over this box)."""

    stretch: float = 0.02e-3  # m
    line_diameter: float = 0.01e-3  # m
    line_modulus_fraction: float = 0.10
    damping_fraction: float = 0.5
    mass: float = 0.2e-3  # kg


@dataclass(frozen=True)
class Limits:
    safety_factor: float = 3.0
    displacement_fraction: float = 0.25
    band: tuple[float, float] = (10.0, 50.0)  # Hz
    wobble_factor: float = 2.0
    min_isola_band: float = 1.0  # Hz
    min_gap: float = 2.0  # -


@dataclass(frozen=True)
class Ranges:
    """Continuous decision variables (None: chosen from the parts lists instead)."""

    container_diameter: tuple[float, float] | None = None  # m
    container_mass: float | None = None  # kg
    line_diameter: tuple[float, float] | None = None  # m
    line_modulus: float | None = None  # Pa
    line_strength: float | None = None  # Pa
    stretch: tuple[float, float] | None = None  # m
    mass: tuple[float, float] | None = None  # kg
    tube_diameter: float | None = None  # m
    tube_length: float | None = None  # m
    grid: int = 9

    @property
    def continuous(self) -> tuple[str, ...]:
        return tuple(k for k in ("container_diameter", "line_diameter", "stretch", "mass")
                     if getattr(self, k) is not None)


@dataclass(frozen=True)
class Catalogue:
    name: str = "catalogue"
    attachment: AttachmentDefaults = field(default_factory=AttachmentDefaults)
    tolerances: Tolerances = field(default_factory=Tolerances)
    limits: Limits = field(default_factory=Limits)
    containers: tuple[Container, ...] = ()
    lines: tuple[Line, ...] = ()
    patches: tuple[Patch, ...] = ()
    tubes: tuple[Tube, ...] = ()
    accelerometers: tuple[Accelerometer, ...] = ()
    extra_masses: tuple[ExtraMass, ...] = ()
    ranges: Ranges = field(default_factory=Ranges)
    # the lab's environment (design.study.environment): the box and the material data
    # (the shipped design/data/materials.toml overridden by [materials.NAME] tables)
    environment: EnvironmentBox = field(default_factory=EnvironmentBox)
    materials: dict = field(default_factory=dict, compare=False, repr=False)

    def with_limits(self, **kw) -> "Catalogue":
        return replace(self, limits=replace(self.limits, **kw))

    def with_tolerances(self, **kw) -> "Catalogue":
        return replace(self, tolerances=replace(self.tolerances, **kw))


# ----------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------

def _table(section: str, value: Any, allowed: set[str], required: set[str],
           source: str | None) -> dict:
    return check_table(section, value, allowed, required, source)


def _num(section: str, table: dict, key: str, unit: str, source: str | None, *,
         positive: bool = True, nonnegative: bool = True) -> float:
    return finite_number(f"{section}.{key}", table[key], source=source, unit=unit,
                         positive=positive, nonnegative=nonnegative)


def _name(section: str, table: dict, source: str | None) -> str:
    v = table["name"]
    if not isinstance(v, str) or not v.strip():
        raise InputError(f"{section}.name", v, "must be a non-empty string", source)
    return v


# a part stacked at most this many times: the search enumerates every count of every part
# (a count of 10^6 ran a 24 GB machine out of memory)
MAX_COUNT = 50


def _count(section: str, table: dict, source: str | None) -> int:
    if "count" not in table:
        return 1
    n = positive_int(f"{section}.count", table["count"], source=source)
    if n > MAX_COUNT:
        raise InputError(f"{section}.count", table["count"], f"must be at most {MAX_COUNT} (how "
                         "many of this part can be stacked)", source)
    return n


def _pair(section: str, value: Any, unit: str, source: str | None) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2):
        raise InputError(section, value, f"must be [lo, hi] ({unit})", source)
    lo = finite_number(section, value[0], source=source, positive=True, unit=unit)
    hi = finite_number(section, value[1], source=source, positive=True, unit=unit)
    if not lo < hi:
        raise InputError(section, value, f"must satisfy lo < hi ({unit})", source)
    return lo, hi


def _items(data: dict, key: str, source: str | None) -> list[dict]:
    items = data.get(key, [])
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise InputError(key, items, f"must be an array of tables ([[{key}]])", source)
    return items


def _unique(kind: str, names: list[str], source: str | None) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise InputError(f"{kind}.name", n, "must be unique within its list", source)
        seen.add(n)


def _material(section: str, table: dict, materials: dict, source: str | None) -> str | None:
    """A part's optional ``material`` key: a name among the catalogue's materials."""
    if "material" not in table:
        return None
    v = table["material"]
    if not isinstance(v, str) or v not in materials:
        raise InputError(f"{section}.material", v,
                         f"must name a material ({', '.join(sorted(materials))}; add others "
                         "as [materials.NAME] tables)", source)
    return v


def _environment(data: dict, source: str | None):
    """The catalogue's materials (shipped data + [materials.NAME]) and [environment] box."""
    mats = load_materials()
    if "materials" in data:
        mats = materials_from_dict(data["materials"], base=mats, source=source)
    env = EnvironmentBox()
    if "environment" in data:
        env = environment_from_dict(data["environment"], materials=mats, source=source)
    return mats, env


def shaker_from_dict(data: dict, *, name: str = "shaker", source: str | None = None) -> ShakerSpec:
    """Validate a parsed shaker file (SI)."""
    _table("shaker file", data, {"name", "shaker", "rating"}, {"shaker"}, source)
    keys = SHAKER_FIELDS
    sh = _table("shaker", data["shaker"], set(keys), set(keys), source)
    # the numbers of a rig file's [shaker], checked as there (SI magnitude 1e-15 ... 1e15: a
    # force of 1e-300 N reached the search as gamma = 0 and took its log)
    vals = {k: si_number(f"shaker.{k}", sh[k], source, u, positive=(k != "damping"),
                         nonnegative=True) for k, u in keys.items()}
    rated = stroke = None
    if "rating" in data:
        r = _table("rating", data["rating"], {"force", "stroke"}, set(), source)
        if "force" in r:
            rated = si_number("rating.force", r["force"], source, "N", positive=True)
        if "stroke" in r:
            stroke = si_number("rating.stroke", r["stroke"], source, "m", positive=True)
    if rated is not None and vals["force"] > rated:
        raise InputError("shaker.force", vals["force"],
                         f"must not exceed the rated force rating.force = {rated!r} N", source)
    nm = data.get("name", name)
    if not isinstance(nm, str):
        raise InputError("name", nm, "must be a string", source)
    return ShakerSpec(shaker=Shaker(**vals), rated_force=rated, stroke=stroke, name=nm)


_TOL_UNITS = {"stretch": "m", "line_diameter": "m", "line_modulus_fraction": "-",
              "damping_fraction": "-", "mass": "kg"}
_LIMIT_UNITS = {"safety_factor": "-", "displacement_fraction": "-", "band": "Hz",
                "wobble_factor": "-", "min_isola_band": "Hz", "min_gap": "-"}
_RANGE_KEYS = {"container_diameter", "container_mass", "line_diameter", "line_modulus",
               "line_strength", "stretch", "mass", "tube_diameter", "tube_length", "grid"}
_PART_KEYS = ("container", "line", "patch", "tube", "accelerometer", "extra_mass")


def _attachment_defaults(data: dict, source: str | None) -> AttachmentDefaults:
    if "attachment" not in data:
        return AttachmentDefaults()
    a = _table("attachment", data["attachment"], {f.name for f in fields(AttachmentDefaults)},
               set(), source)
    kw: dict[str, Any] = {}
    if "pairs" in a:
        kw["pairs"] = positive_int("attachment.pairs", a["pairs"], source=source)
        if kw["pairs"] > MAX_PAIRS:
            raise InputError("attachment.pairs", a["pairs"], f"must be at most {MAX_PAIRS}, as "
                             "in a rig file (the paper's rigs have 2 and 4)", source)
        if kw["pairs"] % 2:
            raise InputError("attachment.pairs", a["pairs"],
                             "must be even: the lines come in planes of four (n = 2 per "
                             "plane, Section 3)", source)
    if "damping" in a:
        kw["damping"] = _num("attachment", a, "damping", "N s/m", source, positive=False)
    if "stretch_per_thickness" in a:
        kw["stretch_per_thickness"] = _num("attachment", a, "stretch_per_thickness", "-", source)
    if "gravity" in a:
        kw["gravity"] = _num("attachment", a, "gravity", "m/s²", source, positive=False)
        if not 0 <= kw["gravity"] <= MAX_GRAVITY:
            raise InputError("attachment.gravity", a["gravity"], f"must be from 0 to "
                             f"{MAX_GRAVITY:g} m/s², as in a rig file (Earth: 9.81)", source)
    if "shaker_axis" in a:
        if a["shaker_axis"] not in ("horizontal", "vertical"):
            raise InputError("attachment.shaker_axis", a["shaker_axis"],
                             'must be "horizontal" or "vertical"', source)
        kw["shaker_axis"] = a["shaker_axis"]
    return AttachmentDefaults(**kw)


def _tolerances(data: dict, source: str | None) -> Tolerances:
    if "tolerances" not in data:
        return Tolerances()
    t = _table("tolerances", data["tolerances"], set(_TOL_UNITS), set(), source)
    tol = Tolerances(**{k: _num("tolerances", t, k, _TOL_UNITS[k], source, positive=False)
                        for k in t})
    for k in ("line_modulus_fraction", "damping_fraction"):
        if getattr(tol, k) >= 1.0:
            raise InputError(f"tolerances.{k}", getattr(tol, k),
                             "must be below 1 (a fraction of the nominal value)", source)
    return tol


def _limits(data: dict, source: str | None) -> Limits:
    if "limits" not in data:
        return Limits()
    li = _table("limits", data["limits"], set(_LIMIT_UNITS), set(), source)
    kw = {k: (_pair("limits.band", li[k], "Hz", source) if k == "band"
              else _num("limits", li, k, _LIMIT_UNITS[k], source)) for k in li}
    lim = Limits(**kw)
    if lim.safety_factor < 1:
        raise InputError("limits.safety_factor", lim.safety_factor, "must be at least 1", source)
    if lim.displacement_fraction >= 1:
        raise InputError("limits.displacement_fraction", lim.displacement_fraction,
                         "must be below 1 (a fraction of the line length l)", source)
    return lim


def _parts(data: dict, mats: dict, source: str | None) -> dict[str, list]:
    """Every part list ([[container]], [[line]], ...), validated, names unique per list."""
    def each(key):
        return [(f"{key}[{i}]", c) for i, c in enumerate(_items(data, key, source))]

    out: dict[str, list] = {k: [] for k in _PART_KEYS}
    for sec, c in each("container"):
        _table(sec, c, {"name", "inner_diameter", "mass", "material"}, {"name", "inner_diameter"},
               source)
        out["container"].append(Container(
            _name(sec, c, source), _num(sec, c, "inner_diameter", "m", source),
            _num(sec, c, "mass", "kg", source, positive=False) if "mass" in c else None,
            _material(sec, c, mats, source)))
    for sec, c in each("line"):
        keys = {"name", "diameter", "modulus", "breaking_load"}
        _table(sec, c, keys | {"material"}, keys, source)
        out["line"].append(Line(_name(sec, c, source), _num(sec, c, "diameter", "m", source),
                                _num(sec, c, "modulus", "Pa", source),
                                _num(sec, c, "breaking_load", "N", source),
                                _material(sec, c, mats, source)))
    for sec, c in each("patch"):
        _table(sec, c, {"name", "thickness", "count"}, {"name", "thickness"}, source)
        out["patch"].append(Patch(_name(sec, c, source), _num(sec, c, "thickness", "m", source),
                                  _count(sec, c, source)))
    for sec, c in each("tube"):
        keys = {"name", "outer_diameter", "length", "mass"}
        _table(sec, c, keys | {"material"}, keys, source)
        out["tube"].append(Tube(_name(sec, c, source), _num(sec, c, "outer_diameter", "m", source),
                                _num(sec, c, "length", "m", source),
                                _num(sec, c, "mass", "kg", source), _material(sec, c, mats, source)))
    for sec, c in each("accelerometer"):
        _table(sec, c, {"name", "mass"}, {"name", "mass"}, source)
        out["accelerometer"].append(Accelerometer(_name(sec, c, source),
                                                  _num(sec, c, "mass", "kg", source)))
    for sec, c in each("extra_mass"):
        _table(sec, c, {"name", "mass", "count"}, {"name", "mass"}, source)
        out["extra_mass"].append(ExtraMass(_name(sec, c, source), _num(sec, c, "mass", "kg", source),
                                           _count(sec, c, source)))
    for kind, items in out.items():
        _unique(kind, [x.name for x in items], source)
    return out


def _ranges(data: dict, source: str | None) -> Ranges:
    if "ranges" not in data:
        return Ranges()
    r = _table("ranges", data["ranges"], _RANGE_KEYS, set(), source)
    kw = {}
    for k in ("container_diameter", "line_diameter", "stretch", "mass"):
        if k in r:
            kw[k] = _pair(f"ranges.{k}", r[k], "kg" if k == "mass" else "m", source)
    units = {"container_mass": "kg", "line_modulus": "Pa", "line_strength": "Pa",
             "tube_diameter": "m", "tube_length": "m"}
    for k, u in units.items():
        if k in r:
            kw[k] = _num("ranges", r, k, u, source, positive=(k != "container_mass"))
    if "grid" in r:
        kw["grid"] = positive_int("ranges.grid", r["grid"], source=source)
        if kw["grid"] < 2:
            raise InputError("ranges.grid", r["grid"], "must be at least 2", source)
    rng = Ranges(**kw)
    needs = {"line_diameter": ("line_modulus", "line_strength"),
             "mass": ("tube_diameter", "tube_length")}
    for var, req in needs.items():
        for k in req:
            if getattr(rng, var) is not None and getattr(rng, k) is None:
                raise InputError(f"ranges.{k}", None, f"missing; required with ranges.{var}",
                                 source)
    return rng


def _check_choices(parts: dict[str, list], rng: Ranges, source: str | None) -> None:
    """Each decision variable comes from exactly one place: parts or a range."""
    for var, part in (("container_diameter", "container"), ("line_diameter", "line"),
                      ("stretch", "patch"), ("mass", "tube")):
        if getattr(rng, var) is not None and parts[part]:
            raise InputError(f"ranges.{var}", list(getattr(rng, var)),
                             f"give either [[{part}]] parts or ranges.{var}, not both", source)
        if getattr(rng, var) is None and not parts[part]:
            raise InputError(part, None, f"missing; give at least one [[{part}]] or "
                             f"ranges.{var} = [lo, hi]", source)
    if rng.mass is None and not parts["accelerometer"]:
        raise InputError("accelerometer", None,
                         "missing; give at least one [[accelerometer]] (its mass is part of m)",
                         source)
    if rng.mass is not None and (parts["accelerometer"] or parts["extra_mass"]):
        raise InputError("ranges.mass", list(rng.mass),
                         "sets m directly; remove the [[accelerometer]] and [[extra_mass]] parts",
                         source)


# combinations a search enumerates at most (containers × lines × stretches × suspended
# masses, before equal stretches and masses are merged): the shipped catalogue has 24 192;
# 160 000 (ranges.grid = 20) take 1.5 min, 810 000 some 2.5 GB; ranges.grid = 300 asked for
# 60 GiB (a MemoryError), six patch lists of count 50 enumerated 10^10 stacks for days
MAX_DESIGNS = 1_000_000


def _check_combinations(parts: dict[str, list], rng: Ranges, source: str | None) -> None:
    """The number of designs the search would enumerate is at most :data:`MAX_DESIGNS`."""
    def product(items):
        return math.prod(x.count + 1 for x in items)

    factors = {  # how many of each choice (a patch list: every stack of its counts)
        "container": rng.grid if rng.container_diameter else len(parts["container"]),
        "line": rng.grid if rng.line_diameter else len(parts["line"]),
        "patch": rng.grid if rng.stretch else product(parts["patch"]) - 1,
        "mass": rng.grid if rng.mass else (len(parts["tube"]) * len(parts["accelerometer"])
                                           * product(parts["extra_mass"]))}
    total = math.prod(factors.values())
    if total <= MAX_DESIGNS:
        return
    ranged = any(getattr(rng, k) is not None
                 for k in ("container_diameter", "line_diameter", "stretch", "mass"))
    words = {"container": "containers", "line": "lines", "patch": "stretches",
             "mass": "suspended masses"}
    how = " x ".join(f"{v} {words[k]}" for k, v in factors.items())
    raise InputError("ranges.grid" if ranged else "catalogue", rng.grid if ranged else total,
                     ("gives " if ranged else "") + f"{total} combinations ({how}); at most "
                     f"{MAX_DESIGNS} are searched: "
                     "give fewer parts, lower counts or a coarser ranges.grid", source)


def catalogue_from_dict(data: dict, *, name: str = "catalogue",
                        source: str | None = None) -> Catalogue:
    """Validate a parsed catalogue file (SI)."""
    top = {"name", "attachment", "tolerances", "limits", "ranges", "environment", "materials",
           *_PART_KEYS}
    _table("catalogue", data, top, set(), source)
    nm = data.get("name", name)
    if not isinstance(nm, str):
        raise InputError("name", nm, "must be a string", source)
    mats, env = _environment(data, source)
    parts = _parts(data, mats, source)
    rng = _ranges(data, source)
    _check_choices(parts, rng, source)
    _check_combinations(parts, rng, source)
    return Catalogue(name=nm, attachment=_attachment_defaults(data, source),
                     tolerances=_tolerances(data, source), limits=_limits(data, source),
                     containers=tuple(parts["container"]), lines=tuple(parts["line"]),
                     patches=tuple(parts["patch"]), tubes=tuple(parts["tube"]),
                     accelerometers=tuple(parts["accelerometer"]),
                     extra_masses=tuple(parts["extra_mass"]), ranges=rng, environment=env,
                     materials=mats)


def load_shaker(path: str | Path | None = None) -> ShakerSpec:
    """Load and validate a shaker file; None loads the built-in default (the paper's)."""
    data, src = read_toml(DEFAULT_SHAKER if path is None else path, "--shaker")
    return shaker_from_dict(data, name=Path(src).stem, source=src)


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Load and validate a catalogue file; None loads the built-in default."""
    data, src = read_toml(DEFAULT_CATALOGUE if path is None else path, "--catalogue")
    return catalogue_from_dict(data, name=Path(src).stem, source=src)


__all__ = ["ShakerSpec", "Container", "Line", "Patch", "Tube", "Accelerometer", "ExtraMass",
           "AttachmentDefaults", "Tolerances", "Limits", "Ranges", "Catalogue",
           "shaker_from_dict", "catalogue_from_dict", "load_shaker", "load_catalogue",
           "DEFAULT_SHAKER", "DEFAULT_CATALOGUE", "DATA_DIR"]
