"""The build step that makes a wheel name the commit it was built from.

pyproject.toml names :class:`BuildPy` as setuptools' ``build_py``: after copying the modules,
it writes ``design/_commit.txt`` (:data:`design.vcs.COMMIT_FILE`) into the build (never into the source tree) with the git
commit of the source, ``-dirty`` if tracked files were changed. An installed copy has no
checkout to ask, so :func:`design.vcs.git_commit` reads that file and every result file's
provenance still names its commit. A build from a folder that is not a checkout (an sdist)
writes nothing, and the provenance says ``null``, as before.

Imported by the build only (setuptools is there); the package never imports it.
"""

from __future__ import annotations

from pathlib import Path

from setuptools.command.build_py import build_py as _build_py

from design.vcs import COMMIT_FILE, checkout_commit


class BuildPy(_build_py):
    def run(self):
        super().run()
        commit = checkout_commit(Path(__file__).resolve().parent)
        if commit is not None and not self.editable_mode:
            out = Path(self.build_lib) / "design" / COMMIT_FILE
            out.write_text(commit + "\n")
