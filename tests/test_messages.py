"""Small things a user meets: a mistyped key gets the nearest allowed one, a command with no
input says what to give, a sweep says what became of its checkpoint, and what the README's
examples write in the clone is ignored by git."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

import design.multibody.sweep as msweep
from design.cli import main
from design.errors import InputError, check_table, did_you_mean
from design.rig import MODELS_DIR

ROOT = Path(__file__).resolve().parents[1]
TABLE3 = (MODELS_DIR / "table3.toml").read_text()


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_did_you_mean():
    assert did_you_mean("strech", {"stretch", "mass"}) == " (did you mean 'stretch'?)"
    assert did_you_mean("MASS", {"stretch", "mass"}) == " (did you mean 'mass'?)"
    assert did_you_mean("zzzz", {"stretch", "mass"}) == ""


def test_check_table_names_field_value_suggestion_and_allowed_keys():
    with pytest.raises(InputError) as e:
        check_table("attachment", {"strech": 3e-4}, {"stretch", "mass"}, set(), "rig.toml")
    assert str(e.value) == ("rig.toml: attachment.strech = 0.0003: unknown key 'strech' in "
                            "[attachment] (did you mean 'stretch'?); allowed keys are mass, stretch")


@pytest.mark.parametrize("old, new, field, hint", [
    ("stretch = ", "strech = ", "attachment.strech", "stretch"),
    ("[shaker]", "[shakr]", "shakr", "shaker"),
    ("tube_length = ", "tube_lenght = ", "geometry.tube_lenght", "tube_length"),
])
def test_rig_file_typo_suggests_the_key(tmp_path, capsys, old, new, field, hint):
    f = tmp_path / "rig.toml"
    f.write_text(TABLE3.replace(old, new, 1))
    assert main(["params", str(f)]) == 2
    err = _one_line(capsys)
    assert f"{field} = " in err and f"did you mean '{hint}'?" in err and "allowed keys are" in err


def test_shaker_catalogue_and_tolerance_files_suggest_too(tmp_path, capsys):
    shaker = tmp_path / "shaker.toml"
    shaker.write_text((ROOT / "design/data/shaker.toml").read_text().replace("stroke =", "strok ="))
    assert main(["propose", "--shaker", str(shaker)]) == 2
    assert "did you mean 'stroke'?" in _one_line(capsys)

    cat = tmp_path / "cat.toml"
    cat.write_text((ROOT / "design/data/catalogue.toml").read_text()
                   .replace("safety_factor =", "safety_facter =", 1))
    assert main(["propose", "--catalogue", str(cat)]) == 2
    assert "did you mean 'safety_factor'?" in _one_line(capsys)

    tol = tmp_path / "tol.toml"
    tol.write_text('[stretch]\ndistribution = "normal"\nstdd = 0.05e-3\n')
    assert main(["tolerance", str(MODELS_DIR / "table3.toml"), "--monte-carlo", "10",
                 "--tolerances", str(tol)]) == 2
    assert "did you mean 'std'?" in _one_line(capsys)
    tol.write_text('[strech]\ndistribution = "normal"\nstd = 0.05e-3\n')
    assert main(["tolerance", str(MODELS_DIR / "table3.toml"), "--monte-carlo", "10",
                 "--tolerances", str(tol)]) == 2
    assert "did you mean 'stretch'?" in _one_line(capsys)


@pytest.mark.parametrize("cmd, flags", [
    ("frc", "--mu --Omega0 --gamma --zeta-s --zeta"),
    ("isola", "--mu --Omega0 --zeta-s --zeta"),  # γ is optional for isola
])
def test_no_input_says_what_to_give(capsys, cmd, flags):
    assert main([cmd]) == 2
    err = _one_line(capsys)
    assert err == f"isola-rig {cmd}: error: no input: give a RIG.toml file or all of {flags}\n"
    assert main([cmd, "--mu", "0.2", "--zeta", "0.03"]) == 2
    err = _one_line(capsys)
    assert err.startswith(f"isola-rig {cmd}: error: missing --Omega0 ") and flags in err


@pytest.mark.parametrize("cmd", ["frc", "isola"])
def test_a_rig_file_and_dimensionless_flags_name_the_flags_given(capsys, cmd):
    rig = str(MODELS_DIR / "table3.toml")
    assert main([cmd, rig, "--gamma", "0.01"]) == 2
    assert _one_line(capsys) == (f"isola-rig {cmd}: error: --gamma = 0.01: give either a RIG "
                                 "file or dimensionless parameters, not both\n")
    assert main([cmd, rig, "--mu", "0.1", "--zeta", "0.01"]) == 2
    assert _one_line(capsys).startswith(f"isola-rig {cmd}: error: --mu --zeta = [0.1, 0.01]: ")


@pytest.mark.parametrize("argv, field", [
    (["params", "FOLDER"], "RIG"),
    (["compare", str(MODELS_DIR / "table3.toml"), "FOLDER"], "DATA"),
    (["drift", str(MODELS_DIR / "table3.toml"), "--catalogue", "FOLDER"], "--catalogue"),
])
def test_a_folder_given_as_an_input_file_is_named_a_folder(tmp_path, capsys, argv, field):
    argv = [str(tmp_path) if a == "FOLDER" else a for a in argv]
    assert main(argv) == 2
    assert _one_line(capsys).endswith(f"error: {field} = {str(tmp_path)!r}: is a folder; give a file\n")


def test_sweep_says_it_removed_its_checkpoint(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["sweep", str(MODELS_DIR / "table3.toml"), "--from", "25", "--to", "25.2",
                 "--step", "0.2", "--model", "lumped", "--json", str(js), "--no-progress"]) == 0
    ck = tmp_path / "s.checkpoint.json"
    assert f"checkpoint {ck} removed" in capsys.readouterr().out
    assert not ck.exists()


def test_interrupted_sweep_keeps_its_checkpoint_and_says_where(tmp_path, capsys, monkeypatch):
    real = msweep.sweep_rig

    def interrupted_after_one_step(*a, **kw):
        def on_step(i, step):
            if i == 1:
                raise KeyboardInterrupt
        return real(*a, **kw, on_step=on_step)

    monkeypatch.setattr(msweep, "sweep_rig", interrupted_after_one_step)
    js = tmp_path / "s.json"
    argv = ["sweep", str(MODELS_DIR / "table3.toml"), "--from", "25", "--to", "25.4", "--step",
            "0.2", "--model", "lumped", "--json", str(js), "--no-progress"]
    assert main(argv) == 130
    ck = tmp_path / "s.checkpoint.json"
    err = _one_line(capsys)
    assert ck.exists() and f"checkpoint kept in {ck}" in err and not js.exists()
    monkeypatch.setattr(msweep, "sweep_rig", real)
    assert main(argv) == 0
    assert "resumed 2 steps" in capsys.readouterr().out and not ck.exists()


def _readme_outputs() -> list[str]:
    block = re.search(r"## Examples.*?```sh\n(.*?)```", (ROOT / "README.md").read_text(), re.S)[1]
    outs = re.findall(r"--(?:json|plot|out)\s+(\S+)", block)
    # propose writes its rig files beside --json; sweep a checkpoint beside --json or here
    outs += [Path(j).stem + ".proposal-1.toml" for j in re.findall(r"propose.*--json\s+(\S+)", block)]
    outs += [Path(j).stem + ".checkpoint.json" for j in re.findall(r"sweep.*--json\s+(\S+)", block)]
    outs += [".isola-sweep-0123456789ab.checkpoint.json", ".frc.json.0a1b2c3d4e5f.tmp"]
    return outs


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                    reason="needs a git checkout")
def test_gitignore_covers_what_the_readme_examples_write():
    outs = _readme_outputs()
    assert {"params.json", "fig9.png", "rig.html", "report/", "proposals.proposal-1.toml"} <= set(outs)
    paths = [o.rstrip("/") + ("/report.md" if o.endswith("/") else "") for o in outs]
    r = subprocess.run(["git", "check-ignore", "--no-index", *paths], cwd=ROOT,
                       capture_output=True, text=True)
    assert sorted(r.stdout.split()) == sorted(paths)
    # and nothing the repository keeps is ignored
    r = subprocess.run(["git", "ls-files", "-ci", "--exclude-standard"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.stdout == ""
