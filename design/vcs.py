"""Which commit the package runs from, for the provenance of every result file.

Standard library only: the wheel's build step (design._buildinfo) calls it too, in a build
environment that has none of the package's dependencies.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

COMMIT_FILE = "_commit.txt"  # in the installed package: the commit its wheel was built from


def checkout_commit(package_dir: Path) -> str | None:
    """The commit of the git checkout whose top folder holds ``package_dir`` (``-dirty``
    if tracked files changed); None if ``package_dir`` is not the package folder of a
    checkout. A package installed inside some other repository (a venv in a user's project)
    is not that repository's: the top folder must be ``package_dir``'s parent."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=package_dir, capture_output=True, text=True,
                              timeout=5)

    try:
        out = git("rev-parse", "--show-toplevel", "HEAD")  # two lines: the top, the commit
        lines = out.stdout.splitlines()
        if out.returncode != 0 or len(lines) != 2:
            return None
        top, head = lines
        if Path(top).resolve() != package_dir.parent.resolve():
            return None
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip()
        return head + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def git_commit(package_dir: Path | None = None) -> str | None:
    """The commit the package runs from: its checkout's, else the one an installed wheel
    was built from (``_commit.txt``, written by design._buildinfo), else None."""
    here = Path(__file__).resolve().parent if package_dir is None else Path(package_dir)
    commit = checkout_commit(here)
    if commit is None:
        try:
            commit = (here / COMMIT_FILE).read_text().strip() or None
        except OSError:
            pass
    return commit
