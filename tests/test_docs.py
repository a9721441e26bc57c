"""The documentation stands on its own: no link or path out of the repository.

A clone has only the repository; what a user needs from the paper's digest is in
docs/paper-notes.md.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARKDOWN = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")
PARENT_PATH = re.compile(r"(?<![\w.])((?:\.\./)+[\w./-]*)")
URL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)


def _inside(path: Path) -> bool:
    return path.resolve().is_relative_to(ROOT)


@pytest.mark.parametrize("md", MARKDOWN, ids=lambda p: p.name)
def test_links_stay_in_the_repository_and_exist(md):
    text = md.read_text()
    for target in LINK.findall(text):
        if URL.match(target) or target.startswith("#"):
            continue
        dest = md.parent / target.split("#", 1)[0]
        assert _inside(dest), f"{md.name}: link {target!r} leaves the repository"
        assert dest.exists(), f"{md.name}: link {target!r} points to nothing"
    for path in PARENT_PATH.findall(text):
        assert _inside(md.parent / path), f"{md.name}: path {path!r} leaves the repository"


def test_nothing_refers_to_the_papers_folder_outside_the_repository():
    files = MARKDOWN + [p for d in ("design", "models", "notebooks") for p in (ROOT / d).rglob("*")
                        if p.is_file() and p.suffix in (".py", ".md", ".toml", ".ipynb", ".in", ".xml")]
    bad = [str(p.relative_to(ROOT)) for p in files
           if re.search(r"shared/paper|\bNOTES\.md\b|\.\./shared", p.read_text())]
    assert bad == [], "refer to docs/paper-notes.md instead"


def test_readme_links_the_paper_notes():
    assert "(docs/paper-notes.md)" in (ROOT / "README.md").read_text()
    notes = (ROOT / "docs" / "paper-notes.md").read_text()
    assert "10.1016/j.jsv.2017.02.008" in notes  # the paper, cited by its DOI
    for item in ("Eq. (1b)", "2n", "8 ζ_s ζ μ Ω²", "0.2089", "Eq. (2)", "Fig. 9"):
        assert item in notes, item


def test_the_readme_rig_file_is_a_rig_file():
    """The README's rig-file example reads as one (every table in it, [materials] too)."""
    import re
    import tomllib

    from design.rig import rig_from_dict

    text = (ROOT / "README.md").read_text()
    (block,) = [b for b in re.findall(r"```toml\n(.*?)```", text, re.S) if "[shaker]" in b]
    rig = rig_from_dict(tomllib.loads(block))
    assert rig.materials.line == "nylon6" and rig.geometry.plane_spacing == 0.02
