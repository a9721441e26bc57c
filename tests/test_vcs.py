"""design.vcs: the commit a result's provenance names (checkout, installed wheel, neither)."""

import shutil

import pytest

from design.vcs import COMMIT_FILE, checkout_commit, git_commit
from shared import commit_all

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")

def _repo(path, files):
    """A git repository at ``path`` holding ``files`` (relative path -> text), one commit."""
    for rel, text in files.items():
        (path / rel).parent.mkdir(parents=True, exist_ok=True)
        (path / rel).write_text(text)
    return commit_all(path)


def test_a_checkout_names_its_commit_and_says_dirty(tmp_path):
    head = _repo(tmp_path, {"design/io.py": "x = 1\n", "pyproject.toml": ""})
    assert checkout_commit(tmp_path / "design") == head == git_commit(tmp_path / "design")
    (tmp_path / "design/io.py").write_text("x = 2\n")
    assert git_commit(tmp_path / "design") == head + "-dirty"


def test_a_package_installed_inside_another_repository_is_not_that_repository(tmp_path):
    # a venv in a user's own project: site-packages/design sits inside the user's checkout,
    # whose commit says nothing about the package (before, the provenance named it)
    _repo(tmp_path, {"README": "a lab's notes\n"})
    pkg = tmp_path / ".venv/lib/python3/site-packages/design"
    pkg.mkdir(parents=True)
    assert checkout_commit(pkg) is None and git_commit(pkg) is None
    # an installed wheel names the commit it was built from (design._buildinfo writes it)
    (pkg / COMMIT_FILE).write_text("0123abc\n")
    assert git_commit(pkg) == "0123abc"


def test_outside_any_repository_and_without_a_record_there_is_no_commit(tmp_path):
    pkg = tmp_path / "design"
    pkg.mkdir()
    assert git_commit(pkg) is None
