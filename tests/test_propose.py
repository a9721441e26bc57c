"""`isola-rig propose`: the table, the JSON, the report folder, rig files, bad input."""

import json
import subprocess
import sys

import pytest

from design.rig import load_rig

from shared import SMALL, SMALL_ROOM


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("cat") / "small.toml"
    p.write_text(SMALL)
    return p


def _run(*args):
    return subprocess.run([sys.executable, "-m", "design", "propose", *map(str, args)],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def report(small_file, tmp_path_factory):
    d = tmp_path_factory.mktemp("out")
    out, js = d / "report", d / "p.json"
    r = _run("--catalogue", small_file, "--top", 2, "--out", out, "--json", js)
    return r, out, js


def test_table_and_files(report):
    r, out, js = report
    assert r.returncode == 0, r.stderr
    # the readable table: mm, g, Hz
    for col in ("D mm", "d_w mm", "Δ mm", "m g", "isola Hz", "start Hz", "binding limit"):
        assert col in r.stdout
    assert "Bench test for proposal 1" in r.stdout and "from rest" in r.stdout
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "proposals.json", "frc-1.png", "frc-2.png", "proposal-1.toml",
            "proposal-2.toml"} <= names
    assert not any(n.startswith(".") for n in names)  # no temporary files left


def test_a_proposed_rig_file_names_its_parts_materials_and_drift_agrees(tmp_path, capsys):
    """drift on a proposed rig file sees the room propose saw: the file names the parts'
    materials (it read nylon 6 for a fluorocarbon line: on the default catalogue's first
    proposal a drift of ±0.51 mm and slack lines, against propose's ±0.065 mm)."""
    from design.cli import main

    cat = tmp_path / "room.toml"
    cat.write_text(SMALL_ROOM)  # fluorocarbon (pvdf) lines in a ±1 K, ±2 %RH room
    out = tmp_path / "out"
    assert main(["propose", "--catalogue", str(cat), "--top", "1", "--out", str(out)]) == 0
    p = json.loads((out / "proposals.json").read_text())["proposals"][0]
    rig = load_rig(out / "proposal-1.toml")
    assert rig.materials.line == "pvdf" and rig.materials.container and rig.materials.tube
    d = tmp_path / "d.json"
    assert main(["drift", str(out / "proposal-1.toml"), "--catalogue", str(cat),
                 "--temperatures", "5", "--times", "3", "--json", str(d)]) == 0
    capsys.readouterr()
    worst = json.loads(d.read_text())["summary"]["worst"]
    assert p["delta_drift"] > 0
    assert worst["delta_drift"] == pytest.approx(p["delta_drift"], rel=1e-9)
    assert worst["delta_range"] == pytest.approx(p["environment"]["delta_range"], rel=1e-9)


def test_json_keys_and_provenance(report):
    _, out, js = report
    d = json.loads(js.read_text())
    assert "provenance" in d and d["provenance"]["inputs"]["catalogue_text"]
    assert len(d["proposals"]) == 2
    for p in d["proposals"]:
        for key in ("D", "d_w", "delta", "m", "mu", "Omega0", "gamma", "gamma_interval", "margin",
                    "isola_band_hz", "rig_file"):
            assert key in p
        # the rig file is ready for the other commands and is the proposal's rig
        rig = load_rig(p["rig_file"])
        # written with the digits of their inputs (design.rig.toml_number): within 1e-12
        a = rig.attachment
        for got, want in ((a.container_diameter, p["D"]), (a.stretch, p["delta"]),
                          (a.mass, p["m"]), (rig.shaker.mass, p["m_s"])):
            assert got == pytest.approx(want, rel=1e-12)
        bt = p["bench_test"]
        assert bt["initial_state"].startswith("rest")
        assert p["isola_band_hz"][0] <= bt["start_hz"] <= p["isola_band_hz"][1]


def test_report_markdown_and_figures(report):
    _, out, _ = report
    md = (out / "report.md").read_text()
    assert "![FRC of proposal 1](frc-1.png)" in md and "Bench test" in md
    png = (out / "frc-1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and b"provenance" not in png[:8]
    assert b"isola-rig" in png  # the provenance text chunk (design.io.save_figure)


def _tables(md: str):
    """Each table of a Markdown text as rendered (CommonMark + the tables extension):
    (header cells, [body rows' cells]) with the cells' inline text."""
    from markdown_it import MarkdownIt

    tokens = MarkdownIt("commonmark").enable("table").parse(md)
    tables, cur, row, cell = [], None, None, None
    for t in tokens:
        if t.type == "table_open":
            cur = {"head": None, "body": []}
        elif t.type == "tr_open":
            row = []
        elif t.type in ("th_open", "td_open"):
            cell = ""
        elif t.type == "inline" and cell is not None:
            cell = "".join(c.content for c in (t.children or []) if c.type in ("text", "code_inline"))
        elif t.type in ("th_close", "td_close"):
            row.append(cell)
            cell = None
        elif t.type == "tr_close":
            if cur["head"] is None:
                cur["head"] = row
            else:
                cur["body"].append(row)
        elif t.type == "table_close":
            tables.append(cur)
    return tables


def test_report_tables_are_valid_markdown(report):
    """Every table renders as a table, each row with its header's number of cells, no
    header cell empty, and the cell text survives (the pipes of |z|/l escaped)."""
    _, out, _ = report
    md = (out / "report.md").read_text()
    tables = _tables(md)
    lines = md.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith("|")
              and (i == 0 or not lines[i - 1].startswith("|"))]
    # every block of '|' lines in the source rendered as a table
    assert len(tables) == len(starts) >= 3  # proposals + one limits table per proposal
    # a renderer pads or cuts a row to its header's cells: count them in the source too,
    # split by the pipes that are not escaped, block by block
    import re

    def cells(line):
        return re.split(r"(?<!\\)\|", line.strip())[1:-1]

    for t, i in zip(tables, starts):
        block = []
        while i < len(lines) and lines[i].startswith("|"):
            block.append(cells(lines[i]))
            i += 1
        assert len(block) == len(t["body"]) + 2  # header, delimiter row, body
        assert all(len(c) == len(t["head"]) and all(x.strip() for x in c) for c in block), block
    limits = [t for t in tables if t["head"][0] == "limit"]
    assert len(limits) == 2
    assert ["travel |z|/l"] == [r[0] for r in limits[0]["body"] if "travel" in r[0]]
    assert all(r[2] in ("ok", "VIOLATED") and r[1].endswith("%") for r in limits[0]["body"])
    props = tables[0]
    assert props["head"][0] == "#" and [r[0] for r in props["body"]] == ["1", "2"]
    # intervals read as intervals (never a-b)
    iv = props["head"].index("γ-interval")
    assert all(" … " in r[iv] for r in props["body"])


def test_report_provenance(report):
    _, out, _ = report
    md = (out / "report.md").read_text()
    full = json.loads((out / "proposals.json").read_text())["provenance"]
    assert "## Provenance" in md
    block = md.split("## Provenance", 1)[1].split("```json", 1)[1].split("```", 1)[0]
    prov = json.loads(block)
    for k in ("versions", "git_commit", "seed", "command", "created_utc"):
        assert prov[k] == full[k], k
    inp = prov["inputs"]
    assert inp["catalogue_file"] == full["inputs"]["catalogue_file"]
    import hashlib
    assert inp["catalogue_sha256"] == hashlib.sha256(full["inputs"]["catalogue_text"].encode()).hexdigest()


def test_report_folder_can_be_moved(report, tmp_path):
    """Links (figures, rig files) and proposals.json's rig files are relative to the report:
    after moving the folder every one resolves."""
    import os

    from markdown_it import MarkdownIt

    _, out, _ = report
    moved = tmp_path / "elsewhere" / "my report"
    moved.parent.mkdir()
    os.rename(out, moved)
    try:
        md = (moved / "report.md").read_text()
        targets = []
        for t in MarkdownIt("commonmark").enable("table").parse(md):
            for c in t.children or []:
                if c.type == "link_open":
                    targets.append(c.attrs["href"])
                elif c.type == "image":
                    targets.append(c.attrs["src"])
        assert {"frc-1.png", "frc-2.png", "region.png", "proposal-1.toml", "proposal-2.toml"} <= set(targets)
        for href in targets:
            assert not os.path.isabs(href) and (moved / href).is_file(), href
        d = json.loads((moved / "proposals.json").read_text())
        for p in d["proposals"]:
            assert not os.path.isabs(p["rig_file"])
            rig = load_rig(moved / p["rig_file"])
            assert rig.attachment.container_diameter == pytest.approx(p["D"], rel=1e-12)
    finally:
        os.rename(moved, out)


@pytest.mark.slow
def test_rerun_replaces_the_report(small_file, report):
    r0, out, _ = report
    r = _run("--catalogue", small_file, "--top", 1, "--out", out)
    assert r.returncode == 0, r.stderr
    assert not (out / "proposal-2.toml").exists()  # the old report was replaced whole
    assert (out / "proposal-1.toml").exists()


# the CLI with save_figure held up: it marks a file, then waits for the test's signal
_HELD_FIGURE = """
import sys, time
from pathlib import Path
import design.io as io
real, marker = io.save_figure, Path(sys.argv[1])
def held(*a, **k):
    marker.write_text("writing")
    time.sleep(60)
    return real(*a, **k)
io.save_figure = held
from design.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.slow
def test_sigterm_while_the_report_is_written_leaves_nothing(small_file, tmp_path):
    import signal
    import time

    out, marker = tmp_path / "report", tmp_path / "marker"
    proc = subprocess.Popen([sys.executable, "-c", _HELD_FIGURE, str(marker), "propose",
                             "--catalogue", str(small_file), "--top", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not marker.exists():  # the rig files are in the staging folder, a figure is next
        assert proc.poll() is None and time.monotonic() - t0 < 120, proc.communicate()
        time.sleep(0.02)
    assert any(p.name.startswith(".report.") for p in tmp_path.iterdir())  # staging
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert err.strip().splitlines() == ["isola-rig propose: terminated"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["marker"]  # no report, no staging


def test_json_only_writes_rigs_beside_it(small_file, tmp_path):
    js = tmp_path / "only.json"
    r = _run("--catalogue", small_file, "--top", 1, "--json", js)
    assert r.returncode == 0, r.stderr
    d = json.loads(js.read_text())
    assert d["proposals"][0]["rig_file"] == str(tmp_path / "only.proposal-1.toml")
    load_rig(d["proposals"][0]["rig_file"])


@pytest.mark.parametrize("args,field", [
    (["--top", "0"], "--top"),
    (["--json", "/nonexistent/dir/p.json"], "--json"),
    (["--out", "/nonexistent/dir/report"], "--out"),
])
def test_bad_flags_one_line_exit_2(small_file, args, field):
    r = _run("--catalogue", small_file, *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in r.stderr


def test_out_refuses_a_foreign_folder(small_file, tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "thesis.tex").write_text("keep me")
    r = _run("--catalogue", small_file, "--out", d)
    assert r.returncode == 2 and "--out" in r.stderr
    assert [p.name for p in d.iterdir()] == ["thesis.tex"]


@pytest.mark.slow
@pytest.mark.drake
def test_top_proposal_verified_in_drake(small_file):
    """The optimiser's best design shows its inner detached curve in the Drake model, with
    the jumps where the bench test predicts them (quick verification: 0.2 Hz steps)."""
    import tomllib

    from design.study.catalogue import catalogue_from_dict, load_shaker
    from design.study.proposal import result_dict, run_verification
    from design.study.search import search

    res = search(load_shaker(), catalogue_from_dict(tomllib.loads(small_file.read_text())), top=1)
    d = result_dict(res)
    v = run_verification(res, echo=lambda s: None, quick=True)
    assert v["result"]["verdict"] is True, v["result"]["reasons"]
    predicted = {t["direction"]: t["jump_hz"] for t in d["proposals"][0]["bench_test"]["tests"]}
    for sw in v["result"]["sweeps"]:
        if sw["reveals_isola"] and sw["jumps"]:
            direction = "up" if sw["to_hz"] > sw["from_hz"] else "down"
            # the first jump of a sweep that started on the detached curve; 0.2 Hz steps
            # plus the harmonic-balance/multibody difference (0.1 Hz on the full check)
            assert sw["jumps"][0]["f_hz"] == pytest.approx(predicted[direction], abs=0.5)
