"""A real install: the wheel carries the Drake model files and the paper's rigs.

The repository keeps models/ once, at its top; pyproject.toml maps it to the package
design.models, so `pip install .` puts it inside the installed package and `pip install -e .`
finds it beside the source. The slow tests build and install the package into fresh venvs
(``--system-site-packages``: drake, numpy, ... come from this environment, nothing is
downloaded) and run the Drake commands from a folder outside the repository.
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from design.rig import MODELS_DIR, PAPER_RIGS, load_rig, paper_rig_path
from shared import commit_all

ROOT = Path(__file__).resolve().parents[1]
MODEL_FILES = ("package.xml", "rig.sdf.in", "table1.toml", "table3.toml")


def test_packages_listed_in_pyproject_are_the_folders_of_design():
    """pyproject lists the packages (design.models is mapped, not found): a folder of design/
    with modules that the list forgets would be missing from the wheel."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    folders = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "design").rglob("*.py")
               if "__pycache__" not in p.parts}
    assert folders <= listed, f"add to [tool.setuptools] packages: {sorted(folders - listed)}"
    assert cfg["package-dir"]["design.models"] == "models"
    assert listed - folders == {"design.data", "design.models"}


def test_the_build_step_runs_where_the_package_cannot_be_imported(monkeypatch):
    """pip's isolated build of `pip install -e .` loads pyproject's build_py from its file
    while `design` is not importable. The build step imported design.vcs, and a fresh
    editable install failed (ModuleNotFoundError); it now loads vcs.py from its file."""
    import importlib.util

    monkeypatch.setitem(sys.modules, "design", None)  # `import design...` now fails
    with pytest.raises(ImportError):
        import design.vcs  # noqa: F401
    spec = importlib.util.spec_from_file_location("design._buildinfo",
                                                  ROOT / "design" / "_buildinfo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    vcs = mod._vcs()
    assert vcs.COMMIT_FILE == "_commit.txt"
    commit = vcs.checkout_commit(ROOT / "design")  # a clone: its commit; an sdist: None
    assert commit is None or len(commit.removesuffix("-dirty")) == 40


def test_models_dir_holds_the_model_files_and_the_paper_rigs():
    for name in MODEL_FILES:
        assert (MODELS_DIR / name).is_file(), name
    for which in PAPER_RIGS:
        assert load_rig(paper_rig_path(which)).name == which


def _copy_source(dest: Path) -> tuple[Path, str]:
    """The files a build needs, copied so that the build leaves nothing in the repository,
    and committed in a new git repository there: (folder, commit)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", "*.pyc")
    for d in ("design", "models"):
        shutil.copytree(ROOT / d, dest / d, ignore=ignore)
    for f in ("pyproject.toml", "README.md", ".gitignore"):
        shutil.copy2(ROOT / f, dest / f)
    return dest, commit_all(dest)


def _run(args, cwd, timeout=900):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                       timeout=timeout, env=env)
    assert r.returncode == 0, f"{args}\n{r.stdout}\n{r.stderr}"
    return r


def _venv(path: Path) -> Path:
    _run([sys.executable, "-m", "venv", "--system-site-packages", path], cwd=path.parent)
    return path / "bin"


def _check_commands(bin_dir: Path, work: Path, expect_root: Path, commit: str) -> None:
    """From a folder outside the repository: the copy that runs is ``expect_root``'s, its
    results name ``commit``, and modes, a short sweep and propose run on the paper rig that
    the package exposes."""
    r = _run([bin_dir / "python", "-c",
              "import design, design.rig as r; print(design.__file__); print(r.MODELS_DIR); "
              "print(r.paper_rig_path('table3'))"], cwd=work)
    pkg_file, models, rig = (Path(s) for s in r.stdout.split())
    assert pkg_file.is_relative_to(expect_root) and models.is_relative_to(expect_root)
    assert not pkg_file.is_relative_to(ROOT)

    _run([bin_dir / "isola-rig", "modes", rig, "--json", "modes.json"], cwd=work)
    modes = json.loads((work / "modes.json").read_text())
    assert modes["provenance"]["versions"]["isola-rig"] == "0.1.0"
    assert modes["provenance"]["git_commit"] == commit

    r = _run([bin_dir / "isola-rig", "sweep", rig, "--from", "20", "--to", "20.2", "--step", "0.1",
              "--json", "sweep.json", "--no-progress"], cwd=work)
    sweep = json.loads((work / "sweep.json").read_text())
    assert [round(s["f_hz"], 6) for s in sweep["steps"]] == [20.0, 20.1, 20.2]

    _run([bin_dir / "isola-rig", "propose", "--top", "1", "--json", "proposals.json"], cwd=work)
    prop = json.loads((work / "proposals.json").read_text())
    assert len(prop["proposals"]) == 1
    assert load_rig(work / prop["proposals"][0]["rig_file"]).attachment.form == "wrapped"

    # the README's relative path does not exist here: the message says where the rigs are
    r = subprocess.run([bin_dir / "isola-rig", "params", "models/table3.toml"], cwd=work,
                       capture_output=True, text=True)
    assert r.returncode == 2 and str(models) in r.stderr and len(r.stderr.splitlines()) == 1


@pytest.mark.slow
@pytest.mark.drake
def test_wheel_install_runs_the_drake_commands_from_any_folder(tmp_path):
    src, commit = _copy_source(tmp_path / "src")
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
          "-w", dist, src], cwd=tmp_path)
    (wheel,) = dist.glob("isola_rig-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"design/models/{f}" for f in MODEL_FILES} <= names
    assert not any(n.startswith("models/") for n in names)  # no top-level "models" package
    # the commit it was built from (design._buildinfo): an installed copy has no checkout
    assert zipfile.ZipFile(wheel).read("design/_commit.txt").decode().strip() == commit

    bin_dir = _venv(tmp_path / "venv")
    _run([bin_dir / "python", "-m", "pip", "install", "--no-deps", "--no-index", "--force-reinstall",
          wheel], cwd=tmp_path)
    shutil.rmtree(src)  # the installed copy must not need the source
    work = tmp_path / "work"
    work.mkdir()
    _check_commands(bin_dir, work, tmp_path / "venv", commit)


@pytest.mark.slow
@pytest.mark.drake
def test_editable_install_finds_the_models_beside_the_source(tmp_path):
    src, commit = _copy_source(tmp_path / "src")
    bin_dir = _venv(tmp_path / "venv")
    _run([bin_dir / "python", "-m", "pip", "install", "--no-deps", "--no-build-isolation",
          "--no-index", "-e", src], cwd=tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    _check_commands(bin_dir, work, src, commit)  # the checkout's own commit, read live
