"""Rig files written with the precision of their inputs (design.rig.toml_number)."""

import pytest

from design.rig import load_rig, rig_to_toml, toml_number


def test_rig_files_carry_the_precision_of_their_inputs(tmp_path, table3):
    """A mass summed from parts is written as typed (0.0045, not 0.0045000000000000005) and
    comes back within 1e-12; values typed with up to 12 digits come back exactly; large
    round numbers read 3e9; every number is a TOML float."""
    import dataclasses
    import re
    import tomllib

    summed = 0.004 + 0.0005
    assert summed != 0.0045
    rig = dataclasses.replace(table3, attachment=dataclasses.replace(table3.attachment, mass=summed))
    text = rig_to_toml(rig)
    assert "\nmass = 0.0045  # kg" in text and "0.0045000000000000005" not in text
    assert "line_modulus = 3e9" in text
    # no number in the file with more digits than a person types
    assert not re.search(r"\d{13,}", text), text
    f = tmp_path / "r.toml"
    f.write_text(text)
    back = load_rig(f)
    assert back.attachment.mass == pytest.approx(summed, rel=1e-12)
    assert back.shaker == table3.shaker
    for v in (0.0045000000000000005, 1 / 600, 1 / 3, 3e9, 2.5e10, 13700.0, 5e-05, 0.0, -3e9,
              9.99999999999e-7, 1.00000000001, 1e-300, 0.1 + 0.2, 12345.678901234567):
        s = toml_number(v)
        w = tomllib.loads(f"x = {s}")["x"]
        assert isinstance(w, float) and abs(w - v) <= 1e-12 * abs(v), (v, s)
        if float(f"{v:.12g}") == v:  # typed with <= 12 digits: exact
            assert w == v, (v, s)
    assert [toml_number(v) for v in (0.0045000000000000005, 1 / 600, 3e9, 5e-05, 13700.0)] == \
        ["0.0045", "0.001666666666667", "3e9", "5e-5", "13700.0"]


def test_a_free_length_next_to_the_length_is_written_exactly(tmp_path, table1):
    """A direct rig whose l0 lies within 1e-12 of l (a fitted tap test's, say) would read
    back slack with 12 digits (0.034 = l): the file then carries every number exactly."""
    import dataclasses

    a = dataclasses.replace(table1.attachment, free_length=table1.attachment.length * (1 - 3e-13))
    rig = dataclasses.replace(table1, attachment=a)
    text = rig_to_toml(rig)
    f = tmp_path / "r.toml"
    f.write_text(text)
    back = load_rig(f)
    assert back.attachment.free_length == a.free_length < back.attachment.length
    assert back == dataclasses.replace(rig, name=back.name)
    assert "length = 0.034  # m" in rig_to_toml(table1)  # as typed otherwise
    assert "free_length = 0.0339999999999898  # m" in text  # the exact number, not 0.034


def test_a_name_beyond_the_bmp_is_written_as_itself(tmp_path, table3):
    """json.dumps escapes an emoji as a surrogate pair, which TOML refuses."""
    import dataclasses
    import tomllib

    text = rig_to_toml(dataclasses.replace(table3, name="rig \U0001F600"))
    assert tomllib.loads(text)["name"] == "rig \U0001F600"
