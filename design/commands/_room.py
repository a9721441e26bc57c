"""The room's flags shared by `tolerance --param temperature|humidity|hours` and `drift`.

Materials and the environment box come from ``--catalogue FILE`` (its ``[environment]`` and
``[materials.NAME]``; default the shipped catalogue), each overridable by a flag. Every flag
is checked as the catalogue's key would be (one line, exit 2, before any work).
"""

from __future__ import annotations

from ..errors import InputError
from . import _common as c

# flag -> (box key, unit)
BOX_FLAGS = {"temperature": ("temperature", "K"), "humidity": ("humidity", "%RH"),
             "assembly_humidity": ("assembly_humidity", "%RH"), "duration": ("duration", "h"),
             "settle": ("settle", "h")}


def add_room_arguments(p, box: bool = True) -> None:
    g = p.add_argument_group("the room (materials and environment box; default: the catalogue's)")
    g.add_argument("--catalogue", metavar="FILE",
                   help="catalogue whose [environment] and [materials] to use (default: the "
                        "shipped one: ±2 K, ±10 %%RH, a 3 h test 1 h after assembly)")
    g.add_argument("--line-material", dest="line_material", metavar="NAME",
                   help="line material (e.g. nylon6, nylon66, pvdf; default nylon6)")
    g.add_argument("--container-material", dest="container_material", metavar="NAME",
                   help="container material (e.g. PET, PP, HDPE, glass; default PET)")
    g.add_argument("--tube-material", dest="tube_material", metavar="NAME",
                   help="tube material (default PMMA)")
    if box:
        g.add_argument("--temperature", type=float, metavar="K",
                       help="± K about the temperature at assembly")
        g.add_argument("--humidity", type=float, metavar="PCT",
                       help="± %%RH about the humidity at assembly")
        g.add_argument("--assembly-humidity", dest="assembly_humidity", type=float,
                       metavar="PCT", help="%%RH at assembly (0-100)")
        g.add_argument("--duration", type=float, metavar="H",
                       help="hours of the test (the test ends by 1000 h after assembly)")
        g.add_argument("--settle", type=float, metavar="H",
                       help="hours from assembly to the start of the test (0-1000)")


ROOM_FLAGS = ("catalogue", "line_material", "container_material", "tube_material", *BOX_FLAGS)


def check_room_unused(args, used_by: str) -> None:
    """A room flag given to a run that does not read the room is an error (it would be
    ignored, and a missing --catalogue file would pass unnoticed)."""
    c.check_unused(args, ROOM_FLAGS, used_by, "this run does not use the room")


def room_from_args(args, rig=None):
    """(DriftMaterials, EnvironmentBox, inputs for the provenance) from the flags; the
    materials the rig file names (``[materials]``) stand before the catalogue's defaults,
    and a flag before both."""
    from ..study.catalogue import DEFAULT_CATALOGUE, load_catalogue
    from ..study.environment import box_value, drift_materials, environment_from_dict

    cat = load_catalogue(getattr(args, "catalogue", None))
    table = cat.environment.to_json()
    for flag, (key, _) in BOX_FLAGS.items():
        v = getattr(args, flag, None)
        if v is None:
            continue
        table[key] = box_value("--" + flag.replace("_", "-"), key, v)
    named = {} if rig is None else rig.materials.given()
    for role, v in named.items():
        if v not in cat.materials:
            raise InputError(f"materials.{role}", v,
                             f"must be one of {', '.join(sorted(cat.materials))} (the "
                             "catalogue's materials)", getattr(args, "rig", None))
        table[f"{role}_material"] = v
    for role in ("line", "container", "tube"):
        v = getattr(args, f"{role}_material", None)
        if v is not None:
            if v not in cat.materials:
                raise InputError(f"--{role}-material", v,
                                 f"must be one of {', '.join(sorted(cat.materials))}")
            table[f"{role}_material"] = v
    box = environment_from_dict(table, materials=cat.materials, source="command line")
    mats = drift_materials(_with_box(cat, box))
    inputs = c.file_inputs(catalogue_file=getattr(args, "catalogue", None) or DEFAULT_CATALOGUE) | {
        "environment": box.to_json(), "materials": mats.to_json()}
    return mats, box, inputs


def _with_box(cat, box):
    from dataclasses import replace

    return replace(cat, environment=box)
