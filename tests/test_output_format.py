"""Numbers a person can read, in every command's terminal output: intervals as 'a … b'
(never 'a-b'), frequencies to 0.01 Hz at most, no 15-digit floats, one name per jump kind."""

import re

import pytest

from design.cli import main
from design.rig import MODELS_DIR

from shared import SMALL

T3 = str(MODELS_DIR / "table3.toml")

# a hyphen between two numbers: '15-45 Hz', '1.91e-04-1.66e-02', '0.3 - 0.4' (not 'e-04')
DASHED = re.compile(r"(?<![eE])\d-\.?\d|\d - \.?\d")
LONG_HZ = re.compile(r"\d\.\d{3,} ?Hz")  # more than 0.01 Hz
LONG_FLOAT = re.compile(r"[1-9](\.?\d){9,}")  # 10 significant digits or more: 30.1831051673568
RAW_KINDS = re.compile(r"neimark_sacker|slow_flow|\binstability\b")


def _check(text: str) -> None:
    for rx, what in ((DASHED, "an interval written a-b"), (LONG_HZ, "a frequency below 0.01 Hz"),
                     (LONG_FLOAT, "a number with too many digits"), (RAW_KINDS, "a raw kind name")):
        bad = [line for line in text.splitlines() if rx.search(line)]
        assert not bad, f"{what}: {bad}"


@pytest.mark.parametrize("args", [
    ["params", T3],
    ["frc", T3, "--fmin", "15", "--fmax", "45"],
    ["frc", "--mu", "0.2", "--Omega0", "0.2", "--gamma", "0.022", "--zeta-s", "0.02",
     "--zeta", "0.03", "--no-floquet"],
    ["isola", T3],
    ["isola", "--mu", "0.2", "--Omega0", "0.2", "--zeta-s", "0.02", "--zeta", "0.03",
     "--gamma", "0.022"],
    ["tolerance", T3, "--param", "stretch"],
    ["sweep", T3, "--from", "29", "--to", "28.5", "--model", "lumped", "--start", "ramp",
     "--ramp-periods", "10", "--no-progress"],
], ids=lambda a: " ".join(a[:1] + a[2:4]))
def test_analytical_commands_print_readable_numbers(args, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the sweep's checkpoint
    assert main(args) == 0
    _check(capsys.readouterr().out)


@pytest.mark.slow
def test_propose_prints_readable_numbers_and_counts_once(tmp_path, capsys):
    cat = tmp_path / "small.toml"
    cat.write_text(SMALL)
    assert main(["propose", "--catalogue", str(cat), "--top", "2"]) == 0
    out = capsys.readouterr().out
    _check(out)
    # the search counts once (the progress line), not again in the table's header
    assert out.count(" combinations") == 1
    # every column that does not explain itself is explained under the table
    for col in ("margin:", "worst:", "Δ drift mm:", "isola Hz:", "binding limit:"):
        assert sum(line.strip().startswith(col) for line in out.splitlines()) == 1, col
    assert "1.91e-04-" not in out and " … " in out


@pytest.mark.drake
def test_modes_prints_readable_numbers(capsys):
    assert main(["modes", T3]) == 0
    _check(capsys.readouterr().out)


@pytest.mark.drake
@pytest.mark.slow
def test_verify_prints_readable_numbers(capsys):
    assert main(["verify", T3, "--quick", "--no-progress"]) == 0
    out = capsys.readouterr().out
    _check(out)
    assert "sweep up started from rest (amplitude ramped up) at" in out
    assert "landed on the detached curve's lower branch" in out
