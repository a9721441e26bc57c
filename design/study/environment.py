"""The lab's environment in the margin: temperature, humidity and relaxation of the lines.

The pre-tension of the wrapped-wire attachment is a displacement: Δ (a fraction of a mm)
stretched into l_w (a quarter of a metre) of nylon. The room moves that by as much:

* the container (and the tube) expand with temperature and swell with humidity, which
  lengthens the wire's path;
* the line's own free length changes with temperature (along its axis: drawn monofilament
  contracts on heating, see ``design/data/materials.toml``) and swells with humidity;
* its modulus E falls with temperature and humidity;
* held at fixed stretch, the line relaxes: σ(t)/σ(t0) = 1 − r log10(t/t0).

Model (derived in docs/environment.md)
--------------------------------------
Hygrothermal strains from assembly (ΔT in K, ΔRH in %RH, linear in each)::

    e_c = α_c ΔT + s_c ΔRH      container         e_t = α_t ΔT + s_t ΔRH    tube
    e_l = α_l ΔT + s_l ΔRH      line, axial (free strain)

Wrapped form (paper, Section 4). A wire of path length L = l_w runs 4 spans l = (D − d_m)/2
from the container wall to the tube and L − 4l on the container. Each span grows by
(e_c D − e_t d_m)/2 and the rest with the container, so the path becomes
L' = L (1 + e_c) + 2 d_m (e_c − e_t); the free length L − Δ becomes (L − Δ)(1 + e_l).
The elastic stretch is therefore, exactly within linear strains,

    Δ_h = Δ + e_c L + 2 d_m (e_c − e_t) − e_l (L − Δ)
        ≈ Δ + (e_c − e_l) l_w + 2 d_m (e_c − e_t)          (first order: drops e_l Δ)

Relaxation at fixed strain removes the fraction R(t) = r log10(t/t0) (t ≥ t0; 0 before) of
the pre-tension. It is modelled as a creep of the free length (l0 grows) at unchanged
incremental modulus: Δ_eff = Δ_h (1 − R). This is the physically right split for the
attachment: k1 = 2nk(1 − l0/l) = 2n T0/l is the pre-tension's geometric stiffness and falls
with R, while k3 = nk l0/l³ ∝ EA is the line's axial stiffness, which a vibration at 10-50 Hz
sees at its short-time (storage) value, not the relaxed one. E(T, RH) = E0 (1 + e_T ΔT +
e_RH ΔRH) is that incremental modulus, referred to the nominal cross-section (the line's
radial swelling is folded into it). The effective rig is the rig file's construction with
D' = D(1 + e_c), d_m' = d_m(1 + e_t), l_w' = L', Δ' = Δ_eff, E' (Eq. 5 again).

Direct form (k, l, l0 given): the span l scales with the container, l0 with the line, and
the pre-stretch l − l0 relaxes; k ∝ E/l0.

Slack. With the lines of Eq. (3) (all 2n lines perpendicular to the motion) the tension
T(z) = k(sqrt(z² + l²) − l0) is never below its value T0 = k(l − l0) at z = 0, so the motion
cannot slacken a line whose T0 > 0. Gravity can: with the shaker axis horizontal, gravity
lies in the planes of the lines and the tube sags by δ = mg / (n (k + T0/l)); a line that
happens to be vertical below the tube loses kδ ≈ mg/n. The lowest tension in the box is
therefore T0 − k mg/(n(k + T0/l)) (the worst orientation of the four lines in a plane);
a design is slack where that is ≤ 0, or where Δ_eff ≤ 0.

Worst case over the box. Δ_eff is affine in ΔT and in ΔRH and decreasing in t, so its
extremes are at the corners of the box. The isola margin is not monotonic in Δ (it peaks
inside the existence interval), so the margin's worst case is taken over a grid of the box
(corners included, ``points`` per axis) and the report says whether it fell on a corner.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import InputError, check_table, finite_number, read_toml
from ..rig import Rig, default_wire_length, with_changes

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
DEFAULT_MATERIALS = DATA_DIR / "materials.toml"

# ----------------------------------------------------------------------------------------
# Materials
# ----------------------------------------------------------------------------------------

# key -> (unit, lowest plausible, highest plausible, hint for a value out of range)
MATERIAL_KEYS: dict[str, tuple[str, float, float, str]] = {
    "expansion": ("1/K", -5e-4, 5e-4,
                  "a linear expansion coefficient in 1/K lies within ±5e-4 (e.g. 9e-5 for "
                  "bulk nylon, 9e-6 for glass); give it in 1/K, not in ppm/K or %/K"),
    "modulus_temperature": ("1/K", -0.05, 0.05,
                            "(dE/dT)/E in 1/K lies within ±0.05 (about -0.006 for nylon)"),
    "modulus_humidity": ("1/%RH", -0.05, 0.05,
                         "(dE/dRH)/E in 1/%RH lies within ±0.05 (about -0.004 for nylon)"),
    "swelling": ("1/%RH", 0.0, 1e-3,
                 "the axial hygroscopic strain per %RH lies within 0..1e-3 (about 2e-4 for "
                 "nylon 6); give it per %RH, not per % of water"),
    "relaxation_per_decade": ("-", 0.0, 0.3,
                              "the relaxation rate r per decade of time lies within 0..0.3 "
                              "(a fraction, about 0.04 for nylon, not a percentage)"),
}


@dataclass(frozen=True)
class Material:
    """Environmental properties of one material (SI, per K and per %RH; see MATERIAL_KEYS)."""

    name: str
    expansion: float = 0.0  # α, 1/K (axial for a line)
    modulus_temperature: float = 0.0  # e_T, 1/K
    modulus_humidity: float = 0.0  # e_RH, 1/%RH
    swelling: float = 0.0  # s, 1/%RH (axial, equilibrium)
    relaxation_per_decade: float = 0.0  # r, -
    source: str = ""
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict, compare=False)

    def strain(self, dT: float, dRH: float) -> float:
        """The free hygrothermal strain α ΔT + s ΔRH (-)."""
        return self.expansion * dT + self.swelling * dRH

    def modulus_factor(self, dT: float, dRH: float) -> float:
        """E(T, RH)/E0 = 1 + e_T ΔT + e_RH ΔRH."""
        return 1.0 + self.modulus_temperature * dT + self.modulus_humidity * dRH

    def to_json(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in ("name", *MATERIAL_KEYS, "source")}
        out["ranges"] = {k: list(v) for k, v in self.ranges.items()}
        return out


def _material_value(section: str, key: str, value: Any, source: str | None,
                    name: str | None = None) -> float:
    """One material number, checked against MATERIAL_KEYS[key] (``name``: the field shown)."""
    unit, lo, hi, hint = MATERIAL_KEYS[key]
    fld = f"{section}.{name or key}"
    if isinstance(value, str):
        raise InputError(fld, value, f"must be a number in {unit} (units are implied by the "
                         "key, not written in the value)", source)
    v = finite_number(fld, value, source=source, unit=unit)
    if not lo <= v <= hi:
        raise InputError(fld, value, f"is not plausible: {hint}", source)
    return v


def material_from_dict(name: str, table: Any, *, base: Material | None = None,
                       source: str | None = None) -> Material:
    """Validate one ``[materials.NAME]`` table; keys not given keep ``base``'s values.

    A new material (no ``base``) must give ``expansion``.
    """
    section = f"materials.{name}"
    allowed = {*MATERIAL_KEYS, *(f"{k}_range" for k in MATERIAL_KEYS), "source"}
    check_table(section, table, allowed, set() if base else {"expansion"}, source)
    kw: dict[str, Any] = {} if base is None else {f.name: getattr(base, f.name)
                                                   for f in fields(Material)}
    kw["name"] = name
    ranges = dict(kw.get("ranges", {}))
    for key in MATERIAL_KEYS:
        if key in table:
            kw[key] = _material_value(section, key, table[key], source)
            ranges.pop(key, None)  # an inherited range need not hold the new value
        rk = f"{key}_range"
        if rk in table:
            r = table[rk]
            if not (isinstance(r, list) and len(r) == 2):
                raise InputError(f"{section}.{rk}", r, f"must be [lo, hi] ({MATERIAL_KEYS[key][0]})",
                                 source)
            lo, hi = (_material_value(section, key, v, source, rk) for v in r)
            if not lo <= hi:
                raise InputError(f"{section}.{rk}", r, "must satisfy lo <= hi", source)
            ranges[key] = (lo, hi)
    for key, (lo, hi) in ranges.items():
        v = kw.get(key, 0.0)
        if not lo <= v <= hi:
            raise InputError(f"{section}.{key}", v, f"lies outside its {key}_range = "
                             f"[{lo!r}, {hi!r}]", source)
    if "source" in table:
        if not isinstance(table["source"], str):
            raise InputError(f"{section}.source", table["source"], "must be a string", source)
        kw["source"] = table["source"]
    elif base is not None and any(k in table for k in MATERIAL_KEYS):
        kw["source"] = f"catalogue override of: {base.source}" if base.source else "catalogue"
    kw["ranges"] = ranges
    return Material(**kw)


def materials_from_dict(data: Any, *, base: Mapping[str, Material] | None = None,
                        source: str | None = None) -> dict[str, Material]:
    """Validate a ``[materials]`` table of tables, overriding/extending ``base``."""
    if not isinstance(data, dict):
        raise InputError("materials", data, "must be a table of [materials.NAME] tables", source)
    out = dict(base or {})
    for name, table in data.items():
        out[name] = material_from_dict(name, table, base=out.get(name), source=source)
    return out


_MATERIALS_CACHE: dict[str, Material] | None = None


def load_materials(path: str | Path | None = None) -> dict[str, Material]:
    """The shipped material data (``design/data/materials.toml``), or a file of the same form."""
    global _MATERIALS_CACHE
    if path is None and _MATERIALS_CACHE is not None:
        return dict(_MATERIALS_CACHE)
    p = Path(DEFAULT_MATERIALS if path is None else path)
    data, _ = read_toml(p, "materials")
    mats = materials_from_dict(data, source=str(p))
    if path is None:
        _MATERIALS_CACHE = mats
    return dict(mats)


# ----------------------------------------------------------------------------------------
# The environment box
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EnvironmentBox:
    """How far the room may drift from its state at assembly, and for how long.

    Defaults: ISO 291 class 2 (the standard atmosphere 23 °C / 50 %RH for conditioning and
    testing plastics, held to ±2 K and ±10 %RH), a 3 h test (the paper's three stepped-sine
    runs of Fig. 9 at 0.1 Hz steps) started 1 h after assembly. Times are hours since
    assembly; ``reference`` is t0 of the relaxation law, the moment the rig's Δ and E
    describe the line (the end of the assembly).
    """

    temperature: float = 2.0  # ± K about the temperature at assembly
    humidity: float = 10.0  # ± %RH about the humidity at assembly
    assembly_humidity: float = 50.0  # %RH at assembly
    duration: float = 3.0  # h, the test
    settle: float = 1.0  # h after assembly before the test starts
    reference: float = 0.1  # h, t0 of the relaxation law
    line_material: str = "nylon6"  # for rigs not built from catalogue parts
    container_material: str = "PET"
    tube_material: str = "PMMA"

    @property
    def hours(self) -> tuple[float, float]:
        """The test's time range (h since assembly)."""
        return self.settle, self.settle + self.duration

    def to_json(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


_ENV_UNITS = {"temperature": "K", "humidity": "%RH", "assembly_humidity": "%RH",
              "duration": "h", "settle": "h", "reference": "h"}
_ENV_MATERIALS = ("line_material", "container_material", "tube_material")


# Times of the box (h since assembly) end at MAX_HOURS, six weeks: the horizon over which the
# tools use the lines' relaxation law (drift's earliest start and the hours scan end there);
# the law is linear in log t from short-time data, and years of it are not data.
MAX_HOURS = 1000.0
MAX_TEMPERATURE = 30.0  # K, the half-width of the box: the material data hold near room temperature


def box_value(field: str, key: str, value: Any, source: str | None = None) -> float:
    """One number of the environment box, an ``[environment]`` key or the flag that overrides
    it (named ``field``), checked: finite, zero or positive (``reference`` positive),
    ``temperature`` at most :data:`MAX_TEMPERATURE`, ``assembly_humidity`` within 0-100 %RH,
    the hours at most :data:`MAX_HOURS`."""
    unit = _ENV_UNITS[key]
    v = finite_number(field, value, source=source, unit=unit, nonnegative=True,
                      positive=(key == "reference"))
    if key == "temperature" and v > MAX_TEMPERATURE:
        raise InputError(field, value, f"must be at most {MAX_TEMPERATURE:g} K (a half-width about "
                         "the temperature at assembly; the material data hold near room "
                         "temperature)", source)
    if key == "assembly_humidity" and v > 100:
        raise InputError(field, value, "must be a relative humidity within 0-100 %RH", source)
    if unit == "h" and v > MAX_HOURS:
        raise InputError(field, value, f"must be at most {MAX_HOURS:g} h (six weeks: the horizon "
                         "of the lines' relaxation law here)", source)
    return v


def environment_from_dict(table: Any, *, materials: Mapping[str, Material] | None = None,
                          source: str | None = None) -> EnvironmentBox:
    """Validate an ``[environment]`` table (missing keys take the defaults)."""
    check_table("environment", table, {*_ENV_UNITS, *_ENV_MATERIALS}, set(), source)
    kw: dict[str, Any] = {}
    for key in _ENV_UNITS:
        if key in table:
            kw[key] = box_value(f"environment.{key}", key, table[key], source)
    for key in _ENV_MATERIALS:
        if key in table:
            v = table[key]
            if not isinstance(v, str) or (materials is not None and v not in materials):
                known = ", ".join(sorted(materials)) if materials else "a material name"
                raise InputError(f"environment.{key}", v, f"must name a material ({known})", source)
            kw[key] = v
    box = EnvironmentBox(**kw)
    if box.hours[1] > MAX_HOURS:
        raise InputError("environment.duration", box.duration,
                         f"ends the test at settle + duration = {box.hours[1]:g} h after assembly; "
                         f"it must end by {MAX_HOURS:g} h (the horizon of the relaxation law here)",
                         source)
    lo, hi = box.assembly_humidity - box.humidity, box.assembly_humidity + box.humidity
    if lo < 0 or hi > 100:
        raise InputError("environment.humidity", box.humidity,
                         f"takes the relative humidity to {lo:g}..{hi:g} %RH about "
                         f"assembly_humidity = {box.assembly_humidity:g}: it must stay within "
                         "0-100 %RH", source)
    return box


# ----------------------------------------------------------------------------------------
# The effective rig
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EnvState:
    """The room relative to assembly: ΔT (K), ΔRH (%RH), hours since assembly (None: t0)."""

    dT: float = 0.0
    dRH: float = 0.0
    hours: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {"dT": self.dT, "dRH": self.dRH, "hours": self.hours}


@dataclass(frozen=True)
class DriftMaterials:
    """The materials of the line, the container and the tube (None: like the container)."""

    line: Material
    container: Material
    tube: Material | None = None

    def to_json(self) -> dict[str, Any]:
        return {"line": self.line.name, "container": self.container.name,
                "tube": None if self.tube is None else self.tube.name}


def drift_materials(catalogue=None, *, line: str | None = None, container: str | None = None,
                    tube: str | None = None, rig=None) -> DriftMaterials:
    """Look up materials by name in a catalogue (its ``materials``, else the shipped data).

    ``line``, ``container``, ``tube`` are material names or catalogue parts (their
    ``material``); missing ones are those the ``rig`` file names (its ``[materials]``), else
    the catalogue's ``[environment]`` ``line_material`` etc. (nylon 6 line, PET jar,
    acrylic tube without a catalogue).
    """
    box = getattr(catalogue, "environment", None) or EnvironmentBox()
    mats = getattr(catalogue, "materials", None) or load_materials()
    named = {} if rig is None else rig.materials.given()
    line, container, tube = (getattr(x, "material", x) for x in (line, container, tube))
    line, container, tube = (line or named.get("line"), container or named.get("container"),
                             tube or named.get("tube"))
    names = {"line": line or box.line_material, "container": container or box.container_material,
             "tube": tube or box.tube_material}
    for role, nm in names.items():
        if nm not in mats:
            raise InputError(f"{role} material", nm, f"must be one of {', '.join(sorted(mats))}")
    return DriftMaterials(line=mats[names["line"]], container=mats[names["container"]],
                          tube=mats[names["tube"]])


def relaxed_fraction(material: Material, hours: float | None, reference: float) -> float:
    """R(t) = r log10(t/t0) for t ≥ t0 (0 before t0 or when ``hours`` is None), below 1."""
    if hours is None or hours <= reference:
        return 0.0
    return min(material.relaxation_per_decade * math.log10(hours / reference), 1.0)


@dataclass(frozen=True)
class EffectiveRig:
    """The rig as the room has made it (SI). ``rig`` is None when the lines are slack.

    ``stretch`` is Δ_eff (wrapped) or the pre-stretch l − l0 (direct), after relaxation;
    ``stretch_elastic`` before it. ``tension`` T0 per segment (N), ``min_tension`` the lowest
    line tension at rest with the tube's weight (N); both 0 for slack lines.
    """

    rig: Rig | None
    state: EnvState
    stretch: float
    stretch_elastic: float
    stretch_nominal: float
    modulus_factor: float
    relaxed: float
    tension: float
    min_tension: float
    slack: bool

    @property
    def delta_change(self) -> float:
        """Δ_eff − Δ (m)."""
        return self.stretch - self.stretch_nominal

    def to_json(self) -> dict[str, Any]:
        return {"state": self.state.to_json(), "stretch": self.stretch,
                "stretch_elastic": self.stretch_elastic, "stretch_nominal": self.stretch_nominal,
                "delta_change": self.delta_change, "modulus_factor": self.modulus_factor,
                "relaxed": self.relaxed, "tension": self.tension,
                "min_tension": self.min_tension, "slack": self.slack}


def hygrothermal_stretch(*, stretch: float, wire_length: float, tube_diameter: float,
                         e_container: float, e_tube: float, e_line: float) -> float:
    """Δ_h = Δ + e_c L + 2 d_m (e_c − e_t) − e_l (L − Δ): the wrapped wire's elastic stretch (m)."""
    return (stretch + e_container * wire_length + 2.0 * tube_diameter * (e_container - e_tube)
            - e_line * (wire_length - stretch))


def gravity_share(rig: Rig, k: float, tension: float, length: float) -> float:
    """Tension (N) the tube's weight takes from the lowest line (0 with a vertical shaker axis).

    Sag δ = mg / (n (k + T0/l)); a line vertical below the tube loses kδ.
    """
    g = rig.geometry
    if g.shaker_axis != "horizontal" or g.gravity == 0:
        return 0.0
    a = rig.attachment
    return k * a.mass * g.gravity / (a.pairs * (k + tension / length))


def effective_rig(rig: Rig, state: EnvState, materials: DriftMaterials, *,
                  reference: float = EnvironmentBox.reference) -> EffectiveRig:
    """The rig at room state ``state`` (ΔT, ΔRH, hours from assembly); module docstring."""
    a = rig.attachment
    dT, dRH = float(state.dT), float(state.dRH)
    line, cont = materials.line, materials.container
    tube = materials.tube or cont
    e_c, e_t, e_l = cont.strain(dT, dRH), tube.strain(dT, dRH), line.strain(dT, dRH)
    fE = line.modulus_factor(dT, dRH)
    R = relaxed_fraction(line, state.hours, reference)
    if a.form == "wrapped":
        L = a.wire_length if a.wire_length is not None else default_wire_length(a.container_diameter)
        dm = a.tube_diameter
        d_h = hygrothermal_stretch(stretch=a.stretch, wire_length=L, tube_diameter=dm,
                                   e_container=e_c, e_tube=e_t, e_line=e_l)
        d_eff = d_h * (1.0 - R) if d_h > 0 else d_h
        nominal = a.stretch
        changes = {"attachment.container_diameter": a.container_diameter * (1 + e_c),
                   "attachment.tube_diameter": dm * (1 + e_t),
                   "attachment.wire_length": L * (1 + e_c) + 2 * dm * (e_c - e_t),
                   "attachment.line_modulus": a.line_modulus * fE, "attachment.stretch": d_eff}
    else:
        l1, l01 = a.length * (1 + e_c), a.free_length * (1 + e_l)
        d_h = l1 - l01
        d_eff = d_h * (1.0 - R) if d_h > 0 else d_h
        nominal = a.length - a.free_length
        l0_eff = l1 - d_eff
        changes = {"attachment.length": l1, "attachment.free_length": l0_eff,
                   "attachment.line_stiffness": a.line_stiffness * fE * a.free_length / l0_eff}
    eff = None
    if d_eff > 0 and fE > 0:
        try:
            eff = with_changes(rig, **changes)
        except InputError:
            eff = None
    if eff is None:
        return EffectiveRig(rig=None, state=state, stretch=d_eff, stretch_elastic=d_h,
                            stretch_nominal=nominal, modulus_factor=fE, relaxed=R, tension=0.0,
                            min_tension=0.0, slack=True)
    ea = eff.attachment
    t0 = ea.line_stiffness * (ea.length - ea.free_length)
    t_min = t0 - gravity_share(eff, ea.line_stiffness, t0, ea.length)
    return EffectiveRig(rig=eff, state=state, stretch=d_eff, stretch_elastic=d_h,
                        stretch_nominal=nominal, modulus_factor=fE, relaxed=R, tension=t0,
                        min_tension=t_min, slack=t_min <= 0)


# ----------------------------------------------------------------------------------------
# Over the box
# ----------------------------------------------------------------------------------------

def _box_of(catalogue_or_box) -> EnvironmentBox:
    if isinstance(catalogue_or_box, EnvironmentBox):
        return catalogue_or_box
    if catalogue_or_box is None:
        return EnvironmentBox()
    return getattr(catalogue_or_box, "environment", None) or EnvironmentBox()


def environment_corners(catalogue_or_box=None) -> list[EnvState]:
    """The 8 corners of the box: ΔT = ±T, ΔRH = ±RH, t = settle and settle + duration."""
    box = _box_of(catalogue_or_box)
    return [EnvState(dT, dRH, t) for dT, dRH, t in itertools.product(
        (-box.temperature, box.temperature), (-box.humidity, box.humidity), box.hours)]


def environment_grid(catalogue_or_box=None, points: int = 3) -> list[EnvState]:
    """``points`` values per axis of the box (corners included; time spaced in log t)."""
    box = _box_of(catalogue_or_box)
    if not isinstance(points, int) or points < 2:
        raise InputError("points", points, "must be an integer of at least 2")
    t_lo, t_hi = box.hours
    ts = (np.geomspace(max(t_lo, 1e-9), t_hi, points) if t_hi > t_lo else np.array([t_lo]))
    return [EnvState(float(dT), float(dRH), float(t)) for dT, dRH, t in itertools.product(
        np.linspace(-box.temperature, box.temperature, points),
        np.linspace(-box.humidity, box.humidity, points), ts)]


def isola_margin(rig: Rig) -> float:
    """The isola margin of a rig: ``margin(rig_params(rig).dimensionless)``."""
    from ..physics.isola import margin
    from ..physics.params import rig_params

    return float(margin(rig_params(rig).dimensionless))


@dataclass
class EnvironmentWorst:
    """The worst case of a rig over the environment box."""

    margin: float  # worst margin over the sampled box (-inf where slack or no isola)
    state: EnvState  # where it is
    at_corner: bool  # whether that is a corner of the box
    margin_nominal: float  # at ΔT = ΔRH = 0, t = settle (the test's start)
    delta_drift: float  # m: the largest |Δ_eff − Δ| over the box (corners)
    delta_range: tuple[float, float]  # m: min and max Δ_eff over the box
    slack: bool  # whether a line can go slack anywhere in the box
    slack_state: EnvState | None
    min_tension: float  # N, lowest line tension over the box corners
    evaluations: int
    delta_nominal: float  # m: Δ of the rig file (direct form: l − l0)

    @property
    def delta_drift_fraction(self) -> float:
        """delta_drift / Δ (-)."""
        return self.delta_drift / self.delta_nominal if self.delta_nominal else math.inf

    def to_json(self) -> dict[str, Any]:
        fin = (lambda v: v if math.isfinite(v) else None)
        return {"margin_environment": fin(self.margin), "state": self.state.to_json(),
                "at_corner": self.at_corner, "margin_nominal": fin(self.margin_nominal),
                "delta_drift": self.delta_drift, "delta_drift_fraction": self.delta_drift_fraction,
                "delta_range": list(self.delta_range), "slack": self.slack,
                "slack_state": None if self.slack_state is None else self.slack_state.to_json(),
                "min_tension": self.min_tension, "evaluations": self.evaluations,
                "delta_nominal": self.delta_nominal}


def delta_extremes(rig: Rig, materials: DriftMaterials, box: EnvironmentBox):
    """Δ_eff at the 8 corners (its extremes: affine in ΔT, ΔRH, monotonic in t)."""
    return [effective_rig(rig, s, materials, reference=box.reference)
            for s in environment_corners(box)]


def stretch_range(stretch, wire_length, tube_diameter, materials: DriftMaterials,
                  catalogue_or_box=None):
    """(min, max) of Δ_eff over the box's corners, vectorised over designs (numpy arrays, m).

    The cheap screen for an optimiser: the same Δ_eff as :func:`effective_rig` (wrapped
    form) without building rigs. Slack where min ≤ the gravity threshold (≈ (mg/n) l_w/EA).
    """
    box = _box_of(catalogue_or_box)
    tube = materials.tube or materials.container
    vals = []
    for s in environment_corners(box):
        d_h = hygrothermal_stretch(stretch=np.asarray(stretch, float),
                                   wire_length=np.asarray(wire_length, float),
                                   tube_diameter=np.asarray(tube_diameter, float),
                                   e_container=materials.container.strain(s.dT, s.dRH),
                                   e_tube=tube.strain(s.dT, s.dRH),
                                   e_line=materials.line.strain(s.dT, s.dRH))
        R = relaxed_fraction(materials.line, s.hours, box.reference)
        vals.append(np.where(d_h > 0, d_h * (1 - R), d_h))
    v = np.stack(vals)
    return v.min(axis=0), v.max(axis=0)


def worst_over_environment(rig: Rig, materials: DriftMaterials, catalogue_or_box=None, *,
                           margin_fn: Callable[[Rig], float] | None = None,
                           points: int = 3) -> EnvironmentWorst:
    """The margin of ``rig`` over the environment box, the drift of Δ and the slack check.

    ``margin_fn(rig) -> float`` (default :func:`isola_margin`) is evaluated on the effective
    rig at each of ``points``³ states of the box (corners included); a slack state counts
    as -inf. ``delta_drift`` (m) is the largest |Δ_eff − Δ| over the box.
    """
    box = _box_of(catalogue_or_box)
    fn = margin_fn or isola_margin
    corners = delta_extremes(rig, materials, box)
    deltas = [c.stretch for c in corners]
    nominal = corners[0].stretch_nominal
    slack_c = [c for c in corners if c.slack]
    best: tuple[float, EnvState] | None = None
    n = 0
    for s in environment_grid(box, points):
        e = effective_rig(rig, s, materials, reference=box.reference)
        m = -math.inf if e.slack else float(fn(e.rig))
        n += 1
        if best is None or m < best[0]:
            best = (m, s)
    e0 = effective_rig(rig, EnvState(0.0, 0.0, box.settle), materials, reference=box.reference)
    m0 = -math.inf if e0.slack else float(fn(e0.rig))
    corner_set = {(c.state.dT, c.state.dRH, c.state.hours) for c in corners}
    w = EnvironmentWorst(
        margin=best[0], state=best[1],
        at_corner=(best[1].dT, best[1].dRH, best[1].hours) in corner_set,
        margin_nominal=m0, delta_drift=max(abs(d - nominal) for d in deltas),
        delta_range=(min(deltas), max(deltas)), slack=bool(slack_c),
        slack_state=slack_c[0].state if slack_c else None,
        min_tension=min(c.min_tension for c in corners), evaluations=n, delta_nominal=nominal)
    return w


# ----------------------------------------------------------------------------------------
# Existence intervals in the room's variables (the library side of `tolerance --param
# temperature|humidity|hours`)
# ----------------------------------------------------------------------------------------

ENV_PARAMS = {"temperature": ("K", "K"), "humidity": ("%RH", "%RH"), "hours": ("h", "h")}


def _env_state(param: str, x: float, base: EnvState) -> EnvState:
    if param == "temperature":
        return replace(base, dT=float(x))
    if param == "humidity":
        return replace(base, dRH=float(x))
    return replace(base, hours=float(x))


def evaluate_environment(rig: Rig, materials: DriftMaterials, box: EnvironmentBox, param: str,
                         x: float, base: EnvState) -> dict[str, Any]:
    """The isola at one value of a room variable: the keys of tolerance.evaluate_point."""
    return _evaluate_many([x], rig, materials, box, param, base)[0]


def _evaluate_many(xs, rig, materials, box, param, base):
    """:func:`evaluate_environment` over a chunk of values, the rigs' isolas in one batch."""
    from .inputs import rig_with
    from .tolerance import invalid_point, isola_of_each

    def rig_of(x):
        e = effective_rig(rig, _env_state(param, x, base), materials, reference=box.reference)
        if e.slack:
            return invalid_point(x, "slack line")
        try:
            return rig_with(e.rig, {})  # validated, as a scan of a rig input
        except InputError as err:
            return invalid_point(x, str(err))

    return isola_of_each(map(float, xs), rig_of)


def environment_margin(rig: Rig, materials: DriftMaterials, box: EnvironmentBox, param: str,
                       x: float, base: EnvState) -> float:
    """The isola margin with one room variable at ``x`` (-inf where slack)."""
    e = effective_rig(rig, _env_state(param, x, base), materials, reference=box.reference)
    return -math.inf if e.slack else isola_margin(e.rig)


def environment_interval(rig: Rig, param: str, materials: DriftMaterials,
                         catalogue_or_box=None, *, bounds: tuple[float, float] | None = None,
                         points: int = 121, base: EnvState | None = None, xtol: float = 1e-6,
                         executor=None, chunk_size: int = 8):
    """Where the isola exists as the room's temperature, humidity or the time varies.

    ``param``: ``temperature`` (ΔT in K from assembly; present value 0; default scan ±30 K),
    ``humidity`` (ΔRH in %RH from assembly; 0; default the physical range 0-100 %RH) or
    ``hours`` (since assembly; present value the test's start ``settle``; default scan
    ``reference`` .. 1000 h, logarithmic). The other room variables stay at ``base``
    (default ΔT = ΔRH = 0 at the test's start). Scan and refinement are those of
    :func:`design.study.tolerance.tolerance_interval` (``scan_grid``,
    ``existence_intervals``); the result has its JSON keys, with ``param`` =
    ``environment.<name>``. An end of the scan inside the isola is reported open.
    """
    from .executors import map_chunks
    from .tolerance import check_present, check_scan_points, existence_intervals, scan_grid

    if param not in ENV_PARAMS:
        raise InputError("--param", param, f"must be one of {', '.join(ENV_PARAMS)} for the "
                         "room's variables")
    check_present(rig)  # the room moves the lines, never the shaker's damping
    box = _box_of(catalogue_or_box)
    base = base or EnvState(0.0, 0.0, box.settle)
    x0 = {"temperature": base.dT, "humidity": base.dRH,
          "hours": base.hours if base.hours is not None else box.reference}[param]
    if bounds is None:
        bounds = {"temperature": (-30.0, 30.0),
                  "humidity": (-box.assembly_humidity, 100.0 - box.assembly_humidity),
                  "hours": (box.reference, max(1000.0, 10 * x0))}[param]
    lo, hi = (float(v) for v in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and lo <= x0 <= hi):
        raise InputError("--range", list(bounds), f"must be two finite numbers LO < HI around "
                         f"the present value {x0!r}")
    if param == "hours" and lo <= 0:
        raise InputError("--range", list(bounds), "hours must be positive")
    check_scan_points(points)
    grid = scan_grid(x0, lo, hi, points)
    scan = map_chunks(_evaluate_many, list(grid), rig, materials, box, param, base,
                      executor=executor, chunk_size=chunk_size)
    mvals = np.array([s["margin"] if s["valid"] else -math.inf for s in scan])
    intervals, opens = existence_intervals(
        grid, mvals, lambda x: environment_margin(rig, materials, box, param, x, base), xtol)
    i0 = int(np.searchsorted(grid, x0))
    k = next((j for j, (a, b) in enumerate(intervals) if a <= x0 <= b and mvals[i0] > 0), None)
    step = float(np.log(hi / lo) / (points - 1)) if lo > 0 else float((hi - lo) / (points - 1))
    if k is None:
        interval, mlo, mhi, open_ends, others = None, None, None, (False, False), intervals
    else:
        interval = intervals[k]
        mlo, mhi, open_ends = x0 - interval[0], interval[1] - x0, opens[k]
        others = [iv for j, iv in enumerate(intervals) if j != k]
    return EnvironmentToleranceResult(
        param=f"environment.{param}", name=param, value=float(x0), interval=interval,
        margin_lo=mlo, margin_hi=mhi, open_ends=open_ends, other_intervals=others,
        margin_at_value=float(scan[i0]["margin"]), band_hz=scan[i0]["band_hz"],
        scan_range=(lo, hi), scan_step_rel=step, scan=scan, patch=None,
        unit=ENV_PARAMS[param][0])


def _tolerance_result_class():
    from .tolerance import ToleranceResult
    return ToleranceResult


class EnvironmentToleranceResult(_tolerance_result_class()):
    """A :class:`~design.study.tolerance.ToleranceResult` in a room variable (K, %RH, h)."""

    def summary(self) -> str:
        u = self.unit
        what = {"temperature": "ΔT", "humidity": "ΔRH", "hours": "hours after assembly"}[self.name]
        if self.interval is None:
            return f"no isola at {what} = {self.value:.4g} {u}"
        lo, hi = same_decimals(*self.interval)
        left = f"{lo} {u}" + (" (scan limit)" if self.open_ends[0] else "")
        right = f"{hi} {u}" + (" (scan limit)" if self.open_ends[1] else "")
        return f"isola for {left} < {what} < {right}"


def same_decimals(lo: float, hi: float, digits: int = 4) -> tuple[str, str]:
    """Both ends of an interval of a room variable with the decimals that give the larger
    end ``digits`` significant digits: an offset's ends often straddle zero and differ in
    size ("-15.16 < ΔT < 6.22", not "-15.16 < ΔT < 6.221")."""
    big = max(abs(lo), abs(hi))
    dec = 0 if big == 0 or not math.isfinite(big) else max(0, digits - 1 - math.floor(math.log10(big)))
    return f"{lo:.{dec}f}", f"{hi:.{dec}f}"


# ----------------------------------------------------------------------------------------
# The drift map (the library side of `isola-rig drift`)
# ----------------------------------------------------------------------------------------

def fold_jumps(rig: Rig) -> tuple[float, float] | None:
    """Stand-in for the predicted jumps (Hz): the isola's two folds (its band ends)."""
    from ..physics.isola import isola_band
    from ..physics.params import rig_params

    rp = rig_params(rig)
    b = isola_band(rp.dimensionless)
    return None if b is None else (b[0] * rp.f_s_hz, b[1] * rp.f_s_hz)


@dataclass
class DriftMap:
    """The isola's band and jumps (Hz) over the room's temperature and time (and humidity).

    2-D arrays are indexed [temperature, hours] at ΔRH = ``humidity``; the humidity line is
    at ΔT = 0, t = settle. NaN where there is no isola (or slack lines).
    """

    temperatures: np.ndarray  # K from assembly
    hours: np.ndarray  # h since assembly
    humidity: float  # %RH from assembly, of the 2-D maps
    band_lo: np.ndarray  # Hz
    band_hi: np.ndarray
    jump_up: np.ndarray  # Hz (the stepped-sine jumps; folds as a stand-in)
    jump_down: np.ndarray
    margin: np.ndarray
    delta: np.ndarray  # m, Δ_eff
    slack: np.ndarray  # bool
    humidities: np.ndarray  # %RH from assembly
    band_lo_rh: np.ndarray
    band_hi_rh: np.ndarray
    margin_rh: np.ndarray
    delta_rh: np.ndarray
    slack_rh: np.ndarray  # bool
    box: EnvironmentBox
    materials: DriftMaterials
    band_nominal: tuple[float, float] | None  # Hz, at assembly (t0)

    def to_json(self) -> dict[str, Any]:
        def arr(a):
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, np.nan).tolist()

        def clean(x):
            if isinstance(x, list):
                return [clean(v) for v in x]
            return None if isinstance(x, float) and not math.isfinite(x) else x

        return {"temperatures_K": self.temperatures.tolist(), "hours": self.hours.tolist(),
                "humidity_pct": self.humidity, "band_lo_hz": clean(arr(self.band_lo)),
                "band_hi_hz": clean(arr(self.band_hi)), "jump_up_hz": clean(arr(self.jump_up)),
                "jump_down_hz": clean(arr(self.jump_down)), "margin": clean(arr(self.margin)),
                "delta_m": clean(arr(self.delta)), "slack": self.slack.tolist(),
                "humidities_pct": self.humidities.tolist(),
                "band_lo_hz_humidity": clean(arr(self.band_lo_rh)),
                "band_hi_hz_humidity": clean(arr(self.band_hi_rh)),
                "margin_humidity": clean(arr(self.margin_rh)),
                "delta_m_humidity": clean(arr(self.delta_rh)),
                "slack_humidity": self.slack_rh.tolist(),
                "box": self.box.to_json(), "materials": self.materials.to_json(),
                "band_nominal_hz": None if self.band_nominal is None else list(self.band_nominal),
                "jumps": "fold band (stand-in for the stepped-sine jumps)"}


def _band_row(rig, materials, box, states, jumps_fn):
    out = []
    for s in states:
        e = effective_rig(rig, s, materials, reference=box.reference)
        if e.slack:
            out.append((math.nan,) * 5 + (e.stretch, True))
            continue
        fb = fold_jumps(e.rig)
        j = jumps_fn(e.rig) if jumps_fn is not None else fb
        lo, hi = fb if fb is not None else (math.nan, math.nan)
        ju, jd = j if j is not None else (math.nan, math.nan)
        out.append((lo, hi, ju, jd, isola_margin(e.rig), e.stretch, False))
    return out


def drift_map(rig: Rig, materials: DriftMaterials, catalogue_or_box=None, *,
              temperatures=None, hours=None, humidities=None, humidity: float = 0.0,
              jumps_fn: Callable[[Rig], tuple[float, float] | None] | None = None) -> DriftMap:
    """The isola's band and jumps over temperature × time (at ΔRH = ``humidity``) and humidity.

    Defaults: ΔT over ±max(5 K, 2.5 × the box) (41 points), hours from ``reference`` to
    3 × the end of the test (25 points, log), ΔRH over ±2.5 × the box within 0-100 %RH
    (51 points).
    ``jumps_fn(rig) -> (up, down) Hz`` gives the predicted jumps; default the folds.
    """
    box = _box_of(catalogue_or_box)
    T = np.asarray(temperatures if temperatures is not None else
                   np.linspace(-max(5.0, 2.5 * box.temperature), max(5.0, 2.5 * box.temperature),
                               41), float)
    H = np.asarray(hours if hours is not None else
                   np.geomspace(box.reference, 3 * box.hours[1], 25), float)
    if humidities is None:
        w = 2.5 * max(box.humidity, 1)
        humidities = np.linspace(max(-w, -box.assembly_humidity),
                                 min(w, 100 - box.assembly_humidity), 51)
    RH = np.asarray(humidities, float)
    rows = [_band_row(rig, materials, box, [EnvState(float(t), humidity, float(h)) for h in H],
                      jumps_fn) for t in T]
    a = np.array([[r[:6] for r in row] for row in rows], dtype=float)
    slack = np.array([[r[6] for r in row] for row in rows], dtype=bool)
    rows_rh = _band_row(rig, materials, box, [EnvState(0.0, float(x), box.settle) for x in RH],
                        jumps_fn)
    rh = np.array([r[:6] for r in rows_rh], dtype=float)
    e0 = effective_rig(rig, EnvState(), materials, reference=box.reference)
    nominal = None if e0.slack else fold_jumps(e0.rig)
    return DriftMap(temperatures=T, hours=H, humidity=float(humidity), band_lo=a[..., 0],
                    band_hi=a[..., 1], jump_up=a[..., 2], jump_down=a[..., 3], margin=a[..., 4],
                    delta=a[..., 5], slack=slack, humidities=RH, band_lo_rh=rh[:, 0],
                    band_hi_rh=rh[:, 1], margin_rh=rh[:, 4], delta_rh=rh[:, 5],
                    slack_rh=np.array([r[6] for r in rows_rh], dtype=bool), box=box,
                    materials=materials, band_nominal=nominal)


__all__ = ["Material", "MATERIAL_KEYS", "material_from_dict", "materials_from_dict",
           "load_materials", "EnvironmentBox", "environment_from_dict", "EnvState",
           "DriftMaterials", "drift_materials", "relaxed_fraction", "EffectiveRig",
           "hygrothermal_stretch", "gravity_share", "effective_rig", "environment_corners",
           "environment_grid", "isola_margin", "stretch_range", "EnvironmentWorst", "delta_extremes", "same_decimals",
           "worst_over_environment", "DEFAULT_MATERIALS", "ENV_PARAMS", "evaluate_environment",
           "environment_margin", "environment_interval", "EnvironmentToleranceResult",
           "fold_jumps", "DriftMap", "drift_map"]
