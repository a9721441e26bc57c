"""design.io: result files get the mode the user's umask gives, atomically, nothing left over."""

import os
import stat
import sys

import pytest

from design.io import atomic_write_text, provenance, save_figure, write_csv, write_json

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX file modes")


@pytest.fixture
def umask():
    """Set the process umask for one test and restore it afterwards."""
    old = os.umask(0o022)
    os.umask(old)
    yield lambda m: os.umask(m)
    os.umask(old)


def _write_all(folder):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prov = provenance({"x": 1})
    write_json(folder / "r.json", {"a": 1.0}, prov)
    write_csv(folder / "r.csv", ["f", "a"], [(1.0, 2.0)], prov)
    atomic_write_text(folder / "r.txt", "text\n")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    save_figure(fig, folder / "r.png", prov)
    plt.close(fig)
    return [folder / n for n in ("r.json", "r.csv", "r.txt", "r.png")]


def _mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_new_files_get_the_mode_of_the_umask(tmp_path, umask, mask, expected):
    umask(mask)
    files = _write_all(tmp_path)
    assert {p.name: oct(_mode(p)) for p in files} == {p.name: oct(expected) for p in files}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in files)  # no .tmp


def test_rewriting_a_file_keeps_its_mode(tmp_path, umask):
    umask(0o022)
    p = tmp_path / "r.txt"
    atomic_write_text(p, "one\n")
    os.chmod(p, 0o600)
    atomic_write_text(p, "two\n")
    assert p.read_text() == "two\n" and _mode(p) == 0o600


def test_the_longest_names_a_folder_allows_are_written_and_longer_ones_refused_up_front(tmp_path):
    """A 250-character name is written (its temporary name is bounded: the name, a prefix
    and a suffix passed the folder's 255 bytes and failed after the work); a 256-character
    one is refused by check_writable before any work, naming the flag; the default
    checkpoint folder beside a long JSON name stays within the limit."""
    from design.checkpoint import default_checkpoint_root
    from design.errors import InputError
    from design.io import check_writable

    long = tmp_path / ("a" * 245 + ".json")
    assert check_writable(long, "--json") == long
    write_json(long, {"a": 1.0}, provenance({}))
    assert [p.name for p in tmp_path.iterdir()] == [long.name]
    with pytest.raises(InputError) as e:
        check_writable(tmp_path / ("b" * 252 + ".png"), "--plot")
    assert e.value.field == "--plot" and "longer than the folder allows" in str(e.value)
    assert len(default_checkpoint_root(long).name) <= 255
    # bytes, not characters: 80 three-byte characters (245 bytes) are a valid name, and the
    # temporary name is cut between characters
    wide = tmp_path / ("界" * 80 + ".json")
    write_json(check_writable(wide, "--json"), {"a": 1.0}, provenance({}))
    assert wide.exists() and not list(tmp_path.glob(".*.tmp"))
    # two long names that share their first 200 bytes keep their own checkpoint folders
    a, b = (default_checkpoint_root(tmp_path / ("界" * 70 + s + ".json")) for s in ("_1", "_2"))
    assert a != b and all(len(os.fsencode(r.name)) <= 255 for r in (a, b))
