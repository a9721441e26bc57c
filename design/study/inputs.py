"""The rig inputs that enter the analytical model: names, values and changes.

A rig input is named ``section.field`` (``shaker.mass``, ``attachment.stretch``). A bare
field name (``stretch``, ``line_diameter``, ``force``) is accepted when it is unique
among the model inputs; ``mass`` and ``damping`` exist in both the shaker and the
attachment and must be qualified (``shaker.mass`` / ``attachment.mass``,
``shaker.damping`` / ``attachment.damping``).

Only continuous inputs that change (μ, Ω0, γ, ζ_s, ζ) are model inputs: the geometry
section feeds the Drake model only, and ``pairs`` is an integer.
"""

from __future__ import annotations

from ..errors import InputError, did_you_mean
from ..rig import Rig, default_wire_length, with_changes

SHAKER_INPUTS = ("mass", "stiffness", "damping", "force")
WRAPPED_INPUTS = ("container_diameter", "tube_diameter", "line_diameter", "line_modulus",
                  "stretch", "wire_length", "mass", "damping")
DIRECT_INPUTS = ("line_stiffness", "length", "free_length", "mass", "damping")

# SI unit of each field and the unit it is shown in (scale: shown = SI * scale)
UNITS = {
    "mass": ("kg", "g", 1e3), "stiffness": ("N/m", "N/m", 1.0),
    "damping": ("N s/m", "N s/m", 1.0), "force": ("N", "N", 1.0),
    "container_diameter": ("m", "mm", 1e3), "tube_diameter": ("m", "mm", 1e3),
    "line_diameter": ("m", "mm", 1e3), "line_modulus": ("Pa", "GPa", 1e-9),
    "stretch": ("m", "mm", 1e3), "wire_length": ("m", "mm", 1e3),
    "line_stiffness": ("N/m", "N/m", 1.0), "length": ("m", "mm", 1e3),
    "free_length": ("m", "mm", 1e3),
}


def model_inputs(rig: Rig) -> dict[str, float]:
    """Canonical name -> present value (SI) of every input of the analytical model.

    For a wrapped rig without an explicit ``wire_length`` the value shown is the default
    l_w = (2 + π/4) D; changing ``container_diameter`` then moves l_w with it.
    """
    s, a = rig.shaker, rig.attachment
    out = {f"shaker.{f}": float(getattr(s, f)) for f in SHAKER_INPUTS}
    fields = WRAPPED_INPUTS if a.form == "wrapped" else DIRECT_INPUTS
    for f in fields:
        v = getattr(a, f)
        if f == "wire_length" and v is None:
            v = default_wire_length(a.container_diameter)
        out[f"attachment.{f}"] = float(v)
    return out


def pretension_input(rig: Rig) -> str:
    """The input that sets the lines' pre-tension: the stretch Δ of a wrapped attachment,
    the free length l0 of direct lines."""
    return "attachment.stretch" if rig.attachment.form == "wrapped" else "attachment.free_length"


def default_params(rig: Rig) -> tuple[str, str]:
    """What a fit identifies unless told: the lines' pre-tension (the stretch Δ, or the free
    length l0 of direct lines) and the attachment damping c₁."""
    return (pretension_input(rig), "attachment.damping")


def half_width(rig: Rig, name: str, value: float, lo: float, hi: float) -> float:
    """An interval's half-width relative to what the input sets: the value itself, but for
    the free length l0 of direct lines the pre-stretch l - l0 (±1 µm on a 34 mm l0 is 3e-5
    of it and a third of a 3 µm pre-stretch)."""
    ref = rig.attachment.length - value if name == "attachment.free_length" else value
    return (hi - lo) / (2 * ref)


def resolve_input(rig: Rig, name: str, flag: str = "--param") -> str:
    """The canonical ``section.field`` of a model input named ``name`` (bare or qualified)."""
    inputs = model_inputs(rig)
    if name in inputs:
        return name
    if "." not in name:
        hits = [k for k in inputs if k.split(".", 1)[1] == name]
        if len(hits) == 1:
            return hits[0]
        if len(hits) > 1:
            raise InputError(flag, name, f"is ambiguous: use {' or '.join(hits)}")
    field = name.split(".", 1)[-1]
    if name.startswith("geometry.") or field in ("tube_length", "com_offset", "plane_spacing",
                                                 "shaker_axis", "gravity"):
        why = "is a geometry input: it enters the Drake model only, not the analytical one"
    elif field == "pairs":
        why = "is an integer (the number of line pairs); give a continuous input"
    elif field in WRAPPED_INPUTS + DIRECT_INPUTS:
        why = (f"is not an input of this {rig.attachment.form!r} attachment")
    else:
        why = "is not a rig input" + did_you_mean(name, [*inputs, *_short_names(inputs)])
    raise InputError(flag, name, f"{why}; the inputs are {', '.join(_short_names(inputs))}")


def _short_names(inputs) -> list[str]:
    fields = [k.split(".", 1)[1] for k in inputs]
    return [k.split(".", 1)[1] if fields.count(k.split(".", 1)[1]) == 1 else k for k in inputs]


def short_name(rig: Rig, canonical: str) -> str:
    """The shortest unambiguous name of an input (``stretch``, ``attachment.mass``)."""
    return dict(zip(model_inputs(rig), _short_names(model_inputs(rig))))[canonical]


def rig_with(rig: Rig, changes: dict[str, float]) -> Rig:
    """``rig`` with model inputs (canonical names) changed, re-resolved and validated.

    Raises :class:`InputError` when the changed rig is invalid (e.g. Δ ≤ 0, D ≤ d_m).
    """
    return with_changes(rig, **{k: float(v) for k, v in changes.items()})


def unit(canonical: str) -> tuple[str, str, float]:
    """(SI unit, display unit, display scale) of an input."""
    return UNITS[canonical.split(".", 1)[1]]
