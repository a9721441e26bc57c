"""The environment model: material data, the effective rig under drift, the box, bad input.

Hand calculations use explicit materials (not the shipped data) so that they test the
formulas; the shipped data are tested for provenance and plausibility only.
"""

import json
import math

import numpy as np
import pytest

from design.cli import main
from design.errors import InputError
from design.physics.params import rig_params
from design.rig import replace, with_changes  # noqa: F401
from design.study.catalogue import DEFAULT_CATALOGUE, catalogue_from_dict, load_catalogue
from design.study.environment import (MATERIAL_KEYS, DriftMaterials, EnvironmentBox, EnvState,
                                      Material, drift_map, drift_materials, effective_rig,
                                      environment_corners, environment_grid,
                                      environment_interval, load_materials, same_decimals,
                                      stretch_range, material_from_dict, relaxed_fraction,
                                      worst_over_environment)
from design.study.tolerance import tolerance_interval

# the issue's rough figure: bulk nylon (9e-5 /K) in a glass jar (1e-5 /K)
BULK_NYLON = Material("bulk nylon", expansion=9e-5)
GLASS = Material("glass", expansion=1e-5)


def hand_stretch(D, dm, L, delta, e_c, e_t, e_l):
    """The wrapped wire, span by span: 4 spans (D − d_m)/2 and L − 4l on the container."""
    l = 0.5 * (D - dm)
    l_new = 0.5 * (D * (1 + e_c) - dm * (1 + e_t))
    path = (L - 4 * l) * (1 + e_c) + 4 * l_new
    free = (L - delta) * (1 + e_l)
    return path - free


# ----------------------------------------------------------------------------------------
# Material data
# ----------------------------------------------------------------------------------------

def test_shipped_materials_have_sources_and_plausible_values():
    mats = load_materials()
    assert {"nylon6", "nylon66", "pvdf", "PET", "PP", "HDPE", "glass", "PMMA"} <= set(mats)
    for m in mats.values():
        assert len(m.source) > 40, m.name  # a citation, or "typical" with its range
        for key, (_, lo, hi, _) in MATERIAL_KEYS.items():
            assert lo <= getattr(m, key) <= hi
            if key in m.ranges:
                a, b = m.ranges[key]
                assert a <= getattr(m, key) <= b
    ny = mats["nylon6"]
    # nylon 6: swelling 1-3e-4 /%RH (Morton & Hearle axial swelling x PA6 sorption slope)
    assert 1e-4 <= ny.swelling <= 3e-4 and ny.modulus_humidity < 0 and ny.modulus_temperature < 0
    assert mats["glass"].expansion < 1e-5 < mats["PET"].expansion
    assert mats["pvdf"].swelling == 0  # fluorocarbon line takes up no water


def test_default_catalogue_names_materials_and_box():
    c = load_catalogue()
    assert all(x.material == "PET" for x in c.containers)
    # nylon lines, and fluorocarbon ones that take up no water (the humid room's answer)
    assert {x.material for x in c.lines} == {"nylon6", "pvdf"}
    assert all(x.material == "pvdf" for x in c.lines if x.name.startswith("fluorocarbon"))
    assert all(x.material == "PMMA" for x in c.tubes)
    # ISO 291 class 2 (23 °C / 50 %RH ± 2 K, ± 10 %RH); a 3 h test 1 h after assembly
    assert c.environment == EnvironmentBox()
    assert (c.environment.temperature, c.environment.humidity) == (2.0, 10.0)
    dm = drift_materials(c, line=c.lines[0], container=c.containers[0], tube=c.tubes[0])
    assert (dm.line.name, dm.container.name, dm.tube.name) == ("nylon6", "PET", "PMMA")


# ----------------------------------------------------------------------------------------
# The effective rig: hand calculations on the Table 3 geometry
# ----------------------------------------------------------------------------------------

def test_one_kelvin_on_table3_matches_the_issue_figure_and_a_hand_calculation(table3):
    a = table3.attachment  # D = 75 mm, d_m = 8 mm, l_w = 0.2 m, Δ = 0.3 mm (Section 4)
    mats = DriftMaterials(line=BULK_NYLON, container=GLASS)  # tube expands like the jar
    e = effective_rig(table3, EnvState(dT=-1.0), mats)
    hand = hand_stretch(a.container_diameter, a.tube_diameter, a.wire_length, a.stretch,
                        -1e-5, -1e-5, -9e-5)
    assert e.stretch == pytest.approx(hand, rel=1e-12)
    # the issue's rough figure: (α_line − α_jar) l_w = 8e-5 × 0.2 m = 0.016 mm per kelvin
    assert e.delta_change == pytest.approx(0.016e-3, rel=2e-3)
    # and the effective rig is Eq. (5) of the drifted construction
    r = e.rig.attachment
    D1, dm1 = 0.075 * (1 - 1e-5), 0.008 * (1 - 1e-5)
    l1 = 0.5 * (D1 - dm1)
    Lw1 = 0.2 * (1 - 1e-5)
    l01 = l1 / (1 + hand / Lw1)
    k1 = 3e9 * math.pi * (0.3e-3) ** 2 / (4 * l01)
    assert (r.length, r.free_length, r.line_stiffness) == pytest.approx((l1, l01, k1), rel=1e-12)


def test_tube_and_container_swelling_and_the_line_modulus(table3):
    line = Material("line", expansion=-3e-5, swelling=2e-4, modulus_temperature=-6e-3,
                    modulus_humidity=-4e-3)
    cont = Material("jar", expansion=6.5e-5, swelling=3e-6)
    tube = Material("tube", expansion=7e-5, swelling=2e-5)
    st = EnvState(dT=1.5, dRH=-3.0)
    e = effective_rig(table3, st, DriftMaterials(line, cont, tube))
    e_c, e_t, e_l = 6.5e-5 * 1.5 + 3e-6 * -3, 7e-5 * 1.5 + 2e-5 * -3, -3e-5 * 1.5 + 2e-4 * -3
    assert e.stretch == pytest.approx(hand_stretch(0.075, 0.008, 0.2, 0.3e-3, e_c, e_t, e_l),
                                      rel=1e-12)
    assert e.rig.attachment.line_modulus == pytest.approx(3e9 * (1 - 6e-3 * 1.5 + 4e-3 * 3))
    # first order (the docstring): Δ + (e_c − e_l) l_w + 2 d_m (e_c − e_t), error e_l Δ
    first = 0.3e-3 + (e_c - e_l) * 0.2 + 2 * 0.008 * (e_c - e_t)
    assert abs(e.stretch - first) == pytest.approx(abs(e_l) * 0.3e-3, rel=1e-9)


def test_relaxation_lowers_k1_and_leaves_k3(table3):
    r = 0.04
    line = Material("line", expansion=0.0, relaxation_per_decade=r)
    mats = DriftMaterials(line, Material("jar", expansion=0.0))
    e0 = effective_rig(table3, EnvState(hours=0.1), mats, reference=0.1)
    e = effective_rig(table3, EnvState(hours=10.0), mats, reference=0.1)  # two decades
    assert e0.relaxed == 0 and e.relaxed == pytest.approx(2 * r)
    assert e.stretch == pytest.approx(0.3e-3 * (1 - 2 * r), rel=1e-12)
    p0, p = rig_params(e0.rig), rig_params(e.rig)
    # k3 = n k l0/l³ = n EA/l³: the axial stiffness does not relax; k1 ∝ the pre-tension does
    assert p.k3 == pytest.approx(p0.k3, rel=1e-12)
    assert p.k1 / p0.k1 == pytest.approx(1 - 2 * r, rel=1e-9)
    # before t0 nothing has relaxed; the fraction is capped below 1
    assert relaxed_fraction(line, 0.01, 0.1) == 0.0 and relaxed_fraction(line, 1e30, 0.1) == 1.0


def test_direct_form_drifts_its_lengths(table3):
    a = table3.attachment
    direct = with_changes(table3)  # copy
    from design.rig import rig_from_dict

    d = rig_from_dict({"shaker": {"mass": 0.32, "stiffness": 1.37e4, "damping": 1.96, "force": 1.8},
                       "attachment": {"form": "direct", "line_stiffness": a.line_stiffness,
                                      "length": a.length, "free_length": a.free_length,
                                      "mass": a.mass, "pairs": 4, "damping": 0.01}})
    line = Material("line", expansion=-3e-5, modulus_temperature=-5e-3,
                    relaxation_per_decade=0.03)
    cont = Material("jar", expansion=6.5e-5)
    e = effective_rig(d, EnvState(dT=2.0, hours=1.0), DriftMaterials(line, cont), reference=0.1)
    l1, l01 = a.length * (1 + 1.3e-4), a.free_length * (1 - 6e-5)
    pre = (l1 - l01) * (1 - 0.03)
    k = a.line_stiffness * (1 - 1e-2) * a.free_length / (l1 - pre)
    ea = e.rig.attachment
    assert (ea.length, ea.free_length, ea.line_stiffness) == pytest.approx((l1, l1 - pre, k),
                                                                          rel=1e-12)
    assert direct.attachment == table3.attachment


def test_slack_lines_and_the_weight_of_the_tube(table3):
    mats = DriftMaterials(Material("line", expansion=0.0, swelling=2e-4), Material("jar", expansion=0.0))
    e = effective_rig(table3, EnvState(dRH=8.0), mats)  # Δ_eff = 0.3 mm − 2e-4·8·(0.2 − 0.3 mm) < 0
    assert e.stretch < 0 and e.slack and e.rig is None
    # the lowest line at rest: T0 − k m g / (n (k + T0/l)) (tube sagging in the plane of the
    # lines with a horizontal shaker axis); it is slack a little before Δ_eff reaches 0
    a = table3.attachment
    ea_axial = 3e9 * math.pi * (0.3e-3) ** 2 / 4
    share = a.mass * 9.81 / a.pairs  # N, ≈ mg/n for T0/l << k
    d_slack = share / ea_axial * 0.2  # Δ at which T0 = mg/n (ε = Δ/l_w)
    rh = (0.3e-3 - 0.98 * d_slack) / (2e-4 * (0.2 - 0.3e-3))  # ΔRH that leaves Δ_eff just below it
    e2 = effective_rig(table3, EnvState(dRH=rh), mats)
    assert 0 < e2.stretch < d_slack and e2.slack and e2.rig is not None
    k, t0, l = e2.rig.attachment.line_stiffness, e2.tension, e2.rig.attachment.length
    assert e2.min_tension == pytest.approx(t0 - k * a.mass * 9.81 / (4 * (k + t0 / l)), rel=1e-12)
    vertical = replace(table3, geometry=replace(table3.geometry, shaker_axis="vertical"))
    e3 = effective_rig(vertical, EnvState(dRH=rh), mats)
    assert not e3.slack and e3.min_tension == pytest.approx(e3.tension)  # gravity along the motion


# ----------------------------------------------------------------------------------------
# Over the box
# ----------------------------------------------------------------------------------------

def test_delta_extremes_are_at_the_corners(table3):
    box = EnvironmentBox(temperature=2.0, humidity=4.0, duration=3.0, settle=1.0)
    mats = drift_materials()
    corners = environment_corners(box)
    assert len(corners) == 8 and {c.hours for c in corners} == {1.0, 4.0}
    dense = [effective_rig(table3, s, mats, reference=box.reference).stretch
             for s in environment_grid(box, points=5)]
    w = worst_over_environment(table3, mats, box)
    assert w.delta_range == pytest.approx((min(dense), max(dense)), rel=1e-12)
    assert w.delta_drift == pytest.approx(max(abs(d - 0.3e-3) for d in dense), rel=1e-12)
    assert w.delta_drift_fraction == pytest.approx(w.delta_drift / 0.3e-3)
    assert w.evaluations == 27 and w.margin <= w.margin_nominal
    # the vectorised screen gives the same range
    lo, hi = stretch_range(np.array([0.3e-3, 0.05e-3]), np.array([0.2, 0.2]),
                           np.array([0.008, 0.008]), mats, box)
    assert (lo[0], hi[0]) == pytest.approx(w.delta_range, rel=1e-12)
    assert json.dumps(w.to_json(), allow_nan=False)


def test_a_normal_room_slackens_the_default_proposal_lines(table3):
    # regression values of the shipped data: proposal 1 of `isola-rig propose` (100 mm jar,
    # 0.40 mm line, Δ = 0.05 mm) goes slack inside the ISO 291 class 2 box; Table 3 too
    p1 = with_changes(table3, container_diameter=0.1, line_diameter=0.4e-3, stretch=0.05e-3,
                      **{"attachment.mass": 4.5e-3, "shaker.mass": 0.362})
    p1 = with_changes(p1, **{"attachment.wire_length": (2 + math.pi / 4) * 0.1})
    for rig in (table3, p1):
        w = worst_over_environment(rig, drift_materials(), EnvironmentBox())
        assert w.slack and w.margin == -math.inf
    # a class 1 room held to ±0.5 %RH keeps the Table 3 isola
    w = worst_over_environment(table3, drift_materials(), EnvironmentBox(temperature=1.0, humidity=0.5))
    assert not w.slack and w.margin > 0


def test_temperature_interval_agrees_with_the_stretch_interval(table3):
    # with only the line's axial expansion, Δ' = Δ − α ΔT (l_w − Δ) exactly and nothing else
    # moves, so the temperature interval is the stretch interval mapped through that line
    alpha = -3e-5
    mats = DriftMaterials(Material("line", expansion=alpha), Material("jar", expansion=0.0))
    box = EnvironmentBox()
    base = EnvState(0.0, 0.0, None)
    res = environment_interval(table3, "temperature", mats, box, base=base, bounds=(-100, 100))
    tol = tolerance_interval(table3, "stretch")
    assert tol.open_ends == (True, False)  # Δ's interval runs down to its scan's end
    # warming shortens the line (α < 0): the upper end of Δ is the upper end of ΔT
    hi_T = (0.3e-3 - tol.interval[1]) / (alpha * (0.2 - 0.3e-3))
    assert res.interval[1] == pytest.approx(hi_T, abs=1e-6)
    # cooling loosens it until the tube's weight slackens the lowest line (Δ ≈ 14 µm)
    lo_T = res.interval[0]
    assert effective_rig(table3, replace(base, dT=lo_T - 1e-3), mats).slack
    ok = effective_rig(table3, replace(base, dT=lo_T + 1e-3), mats)
    assert not ok.slack and ok.stretch == pytest.approx(14e-6, rel=0.05)
    # the JSON keys of the other parameters
    keys = set(tol.to_json())
    assert set(res.to_json()) == keys
    j = res.to_json()
    assert j["param"] == "environment.temperature" and j["unit"] == "K" and j["value"] == 0.0
    lo, hi = same_decimals(*res.interval)
    assert res.summary() == f"isola for {lo} K < ΔT < {hi} K"
    # both ends with the decimals of the larger's four significant digits
    assert lo.count(".") == hi.count(".") and len(lo.split(".")[-1]) == len(hi.split(".")[-1])


def test_room_interval_ends_share_their_decimals():
    assert same_decimals(-15.1612, 6.22071) == ("-15.16", "6.22")
    assert same_decimals(-0.31234, 0.0421) == ("-0.3123", "0.0421")
    assert same_decimals(-250.4, 1234.56) == ("-250", "1235")
    assert same_decimals(0.0, 0.0) == ("0", "0")


def test_humidity_and_hours_intervals(table3):
    mats = drift_materials()
    h = environment_interval(table3, "humidity", mats)
    lo, hi = h.interval
    assert lo < 0 < hi and h.scan_range == (-50.0, 50.0)
    # the upper end is where the lines go slack (the margin is -inf beyond it)
    from design.study.environment import environment_margin

    base = EnvState(0.0, 0.0, 1.0)
    assert environment_margin(table3, mats, EnvironmentBox(), "humidity", hi + 0.01, base) == -math.inf
    t = environment_interval(table3, "hours", mats)
    assert t.value == 1.0 and t.interval[0] == pytest.approx(0.1) and t.open_ends[0]
    with pytest.raises(InputError):
        environment_interval(table3, "pressure", mats)


def test_drift_map_and_figure(table3, tmp_path):
    from design.io import save_figure
    from design.report.drift_plot import plot_drift

    dm = drift_map(table3, drift_materials(), temperatures=np.linspace(-3, 3, 5),
                   hours=np.array([0.1, 1.0, 4.0]), humidities=np.linspace(-5, 10, 7))
    assert dm.band_lo.shape == (5, 3) and dm.band_lo_rh.shape == (7,)
    # at assembly: the Table 3 rig's fold band (regression value of design.physics.isola)
    assert dm.band_nominal == pytest.approx((22.65, 30.21), abs=0.01)
    assert dm.slack_rh[-1] and not dm.slack_rh[0]
    ok = np.isfinite(dm.band_lo)
    assert (dm.band_lo[ok] < dm.band_hi[ok]).all()
    s = json.dumps(dm.to_json(), allow_nan=False)
    assert "band_lo_hz" in s
    fig = plot_drift(dm)
    out = tmp_path / "drift.png"
    save_figure(fig, out, {})
    assert out.read_bytes()[:4] == b"\x89PNG"


# ----------------------------------------------------------------------------------------
# Catalogue input
# ----------------------------------------------------------------------------------------

def test_materials_override_and_extend():
    base = load_materials()
    m = material_from_dict("nylon6", {"swelling": 1e-4}, base=base["nylon6"])
    assert m.swelling == 1e-4 and m.expansion == base["nylon6"].expansion
    assert "swelling" not in m.ranges and "catalogue override" in m.source
    import tomllib

    data = tomllib.loads(DEFAULT_CATALOGUE.read_text())
    data["materials"] = {"steel": {"expansion": 1.2e-5, "source": "handbook"}}
    data["container"][0]["material"] = "steel"
    c = catalogue_from_dict(data)
    assert c.containers[0].material == "steel" and c.materials["steel"].expansion == 1.2e-5


BAD = [
    ({"environment": {"duration": -1.0}}, "environment.duration"),
    ({"environment": {"assembly_humidity": 120.0}}, "environment.assembly_humidity"),
    ({"environment": {"humidity": 60.0}}, "environment.humidity"),
    ({"environment": {"line_material": "silk"}}, "environment.line_material"),
    ({"materials": {"nylon6": {"expansion": "9e-5 /K"}}}, "materials.nylon6.expansion"),
    ({"materials": {"nylon6": {"expansion": 90}}}, "materials.nylon6.expansion"),  # ppm/K
    ({"materials": {"nylon6": {"relaxation_per_decade": 4}}}, "materials.nylon6.relaxation_per_decade"),
    ({"materials": {"steel": {"swelling": 0.0}}}, "materials.steel.expansion"),  # new: needs it
    ({"materials": {"nylon6": {"colour": "clear"}}}, "materials.nylon6.colour"),
]


@pytest.mark.parametrize("change, field", BAD)
def test_bad_environment_input_is_one_line_naming_the_field(change, field):
    import tomllib

    data = tomllib.loads(DEFAULT_CATALOGUE.read_text())
    for k, v in change.items():
        data[k] = {**data.get(k, {}), **v}
    with pytest.raises(InputError) as exc:
        catalogue_from_dict(data, source="bad.toml")
    assert exc.value.field == field and "\n" not in str(exc.value)


def test_unknown_part_material_is_rejected():
    import tomllib

    data = tomllib.loads(DEFAULT_CATALOGUE.read_text())
    data["line"][2]["material"] = "cotton"
    with pytest.raises(InputError) as exc:
        catalogue_from_dict(data)
    assert exc.value.field == "line[2].material"


@pytest.mark.parametrize("snippet, field", [
    ("duration = -2.0", "environment.duration"),
    ("assembly_humidity = 101.0", "environment.assembly_humidity"),
])
def test_propose_rejects_a_bad_environment_in_one_line(tmp_path, capsys, snippet, field):
    text = DEFAULT_CATALOGUE.read_text().replace("[environment]", f"[environment]\n{snippet}", 1)
    text = text.replace("duration = 3.0", "") if "duration" in snippet else \
        text.replace("assembly_humidity = 50.0", "")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["propose", "--catalogue", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


def test_propose_rejects_an_expansion_given_as_text(tmp_path, capsys):
    text = DEFAULT_CATALOGUE.read_text() + '\n[materials.nylon6]\nexpansion = "90 ppm/K"\n'
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["propose", "--catalogue", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "materials.nylon6.expansion" in err[0] and "number" in err[0]
