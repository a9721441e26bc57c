"""The build step that makes a wheel name the commit it was built from.

pyproject.toml names :class:`BuildPy` as setuptools' ``build_py``: after copying the modules,
it writes ``design/_commit.txt`` (:data:`design.vcs.COMMIT_FILE`) into the build (never into
the source tree) with the git commit of the source, ``-dirty`` if tracked files were
changed. An installed copy has no checkout to ask, so :func:`design.vcs.git_commit` reads
that file and every result file's provenance still names its commit. A build from a folder that is not a checkout (an sdist)
writes nothing, and the provenance says ``null``, as before.

Imported by the build only (setuptools is there); the package never imports it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from setuptools.command.build_py import build_py as _build_py


def _vcs():
    """design/vcs.py, loaded from its file: setuptools reads this module while the package
    itself is not importable (pip's isolated build of an editable install)."""
    spec = importlib.util.spec_from_file_location("_isola_rig_vcs",
                                                  Path(__file__).with_name("vcs.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class BuildPy(_build_py):
    def run(self):
        super().run()
        if self.editable_mode:  # the checkout itself runs: its commit is read live
            return
        vcs = _vcs()
        commit = vcs.checkout_commit(Path(__file__).resolve().parent)
        if commit is not None:
            (Path(self.build_lib) / "design" / vcs.COMMIT_FILE).write_text(commit + "\n")
