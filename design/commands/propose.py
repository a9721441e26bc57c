"""`isola-rig propose`: buildable rigs from a shaker and a parts catalogue, with the bench test."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from . import _common as c
from ..errors import InputError
from ..io import probe_folder

HELP = "propose buildable rigs (D, d_w, stretch, m) whose inner detached curve survives the tolerances"
DESCRIPTION = HELP + """

Searches every combination of the catalogue's containers, lines, patch stacks and
suspended masses (tube + accelerometer + rings) for the wrapped-wire attachment of the
paper (Section 4), keeps the designs within every limit (line tension, travel, shaker
stroke and force, wobble modes, isola inside the test band, a visible jump) and ranks
them by the worst-case isola margin over the build tolerances and the room's environment
box (the catalogue's [environment]: ±2 K, ±10 %RH, a 3 h test 1 h after assembly by
default; natural-log distance of gamma to the nearer end of its inner gamma-interval;
> 0 keeps the isola). A design whose lines go slack anywhere in the box is rejected; if
nothing survives, propose says how still the room would have to be. Each proposal
comes with its stepped-sine test (start frequency, direction, from rest) and a rig file
for the other commands. Defaults: the paper's shaker (Table 3) and a catalogue of common
parts (design/data/shaker.toml, design/data/catalogue.toml: copy and edit them).

Units: the table shows mm, g and Hz; JSON and rig files are SI (m, kg, Pa, N, Hz).
JSON: proposals[] with D, d_w, delta, m (SI), mu, Omega0, gamma, zeta_s, zeta,
gamma_interval, margin (nominal), worst_case_margin, margin_environment (worst over
tolerances and room), delta_drift (m, largest change of the effective stretch over the
box), environment, isola_band_hz, bench_test,
utilisation, binding, rig_file; search (counts, limits that turned designs away).
Rig files are written into --out DIR, or beside the --json file.

--verify verifies every proposal shown (--top N, default 3) in the Drake model (Drake's
modes, orbits by shooting, stepped sines; design.study.verify), one design per task on a
process pool (--workers) or a Dask cluster (--dask tcp://host:port). The table, the JSON
(proposals[].verification; verification: ranks, verified, not_verified, note) and the
report give each proposal's verdict and its reasons. Each design's result is checkpointed
as it comes back (beside --json or --out: FILE.checkpoint/, or --checkpoint DIR); killed
and run again with the same command, only the missing designs are verified.

examples:
  isola-rig propose
  isola-rig propose --top 5 --out proposal-report --json proposals.json
  isola-rig propose --shaker my_shaker.toml --catalogue my_parts.toml --verify
  isola-rig propose --top 4 --verify --dask tcp://scheduler:8786 --json proposals.json"""


def add_arguments(p):
    p.add_argument("--shaker", metavar="FILE", help="shaker file (TOML; default: the paper's Tira S 514)")
    p.add_argument("--catalogue", metavar="FILE",
                   help="parts catalogue, tolerances and limits (TOML; default: common parts)")
    p.add_argument("--top", type=int, default=3, help="how many proposals (1-50, default 3)")
    p.add_argument("--verify", action="store_true",
                   help="verify every proposal shown (--top N) in the Drake multibody model, "
                        "in parallel (minutes per design)")
    p.add_argument("--out", metavar="DIR", help="write a report (Markdown + PNGs + rig files) to DIR")
    p.add_argument("--json", metavar="FILE", help="write the proposals as JSON (SI units)")
    p.add_argument("--exhaustive", action="store_true",
                   help="evaluate every combination instead of branch and bound (a check; slow)")
    c.add_study_options(p, "the Drake verifications (--verify)")


def check_out_dir(path: str) -> Path:
    """--out DIR: its parent must exist; an existing DIR must be an earlier report."""
    d = Path(path)
    parent = d.parent if str(d.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("--out", path, "its parent folder does not exist")
    probe_folder(parent, "--out", path)  # the report is staged beside it
    if d.exists():
        if not d.is_dir():
            raise InputError("--out", path, "is a file; give a folder name")
        if any(d.iterdir()) and not (d / "report.md").is_file():
            raise InputError("--out", path, "exists and is not an isola-rig report folder; "
                             "give a new folder name")
    return d


def _brief_provenance(prov: dict) -> dict:
    """The provenance with the input files' texts replaced by their SHA-256 (the full texts
    are in the JSON), for the rig files and the report, so that they stay readable."""
    small = {k: v for k, v in prov.items() if k != "inputs"}
    inp = prov.get("inputs") or {}
    small["inputs"] = {k: v for k, v in inp.items() if not k.endswith("_text")}
    for k in ("shaker_text", "catalogue_text"):
        if k in inp:
            small["inputs"][k.replace("_text", "_sha256")] = hashlib.sha256(inp[k].encode()).hexdigest()
    return small


def _rig_text(toml: str, prov: dict, parts: dict) -> str:
    small = _brief_provenance(prov)
    head = ["# Proposed by `isola-rig propose` (SI units). Parts: " +
            "; ".join(f"{k}: {v}" for k, v in parts.items()),
            "# The container's mass is included in shaker.mass.",
            "# provenance: " + json.dumps(small, separators=(",", ":"), ensure_ascii=False)]
    return "\n".join(head) + "\n" + toml


def _write_rigs(folder: Path, stem: str, result: dict, prov: dict, shown: Path | None = None) -> None:
    """Write the proposals' rig files into ``folder``; each ``rig_file`` names its file as
    ``shown / name`` (default ``folder / name``; ``Path()``: the bare name, relative to a
    report in the same folder)."""
    from ..io import atomic_write_text

    for p in result["proposals"]:
        name = f"{stem}{p['rig_name']}.toml"
        atomic_write_text(folder / name, _rig_text(p["rig_toml"], prov, p["parts"]))
        p["rig_file"] = str((folder if shown is None else shown) / name)


def write_report(out_dir: Path, res, result: dict, prov: dict) -> None:
    """Build the report in a temporary folder beside DIR, then move it into place.

    The report, its figures, rig files and ``proposals.json`` name each other by paths
    relative to the folder (the folder can be moved or zipped); afterwards the proposals'
    ``rig_file`` in ``result`` name the files in ``out_dir`` (for a JSON written elsewhere).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_write_text, save_figure, write_json
    from ..physics.params import rig_params
    from ..report.markdown import frc_figure, report_markdown
    from ..report.region import proposals_figure
    from ..study.proposal import design_rig

    out_dir = out_dir.resolve()
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; a report folder is not
    try:
        _write_rigs(tmp, "", result, prov, shown=Path())
        figures = {}
        for p, ev in zip(result["proposals"], res.best):
            fr = ev.inner.frc if ev.inner is not None else None
            if fr is None:
                continue
            rp = rig_params(design_rig(ev, res, p["rig_name"]))
            fig = frc_figure(fr, rp, p, title=f"Proposal {p['rank']}: {p['parts']['container']}, "
                                              f"{p['parts']['line']}, Δ = {p['delta'] * 1e3:.3g} mm, "
                                              f"m = {p['m'] * 1e3:.3g} g")
            name = f"frc-{p['rank']}.png"
            save_figure(fig, tmp / name, prov)
            plt.close(fig)
            figures[f"frc-{p['rank']}"] = name
        fig = proposals_figure(result)
        if fig is not None:
            save_figure(fig, tmp / "region.png", prov)
            plt.close(fig)
            figures["region"] = "region.png"
        write_json(tmp / "proposals.json", result, prov)
        # the Markdown last: its presence marks a complete report
        atomic_write_text(tmp / "report.md", report_markdown(result, figures, _brief_provenance(prov)))
        if out_dir.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=out_dir.parent))
            os.replace(out_dir, old / out_dir.name)
            os.replace(tmp, out_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for p in result["proposals"]:
        p["rig_file"] = str(out_dir / p["rig_file"])


def _verify(args, res, result, ex, root):
    """Verify every proposal shown; their verdicts into ``result``. The checkpoint store."""
    from ..report.markdown import verification_lines
    from ..study.verify_proposals import verify_proposals

    n = len(result["proposals"])
    c.echo("")
    c.echo(f"Verifying {'proposal 1' if n == 1 else f'proposals 1-{n}'} in the Drake multibody "
           "model ...")

    def said(rank, v):
        c.echo(f"  proposal {rank}: {v['summary']}")

    ver = verify_proposals(res, quick=False, executor=ex, checkpoint=root,
                           progress=c.progress_line(args, "propose --verify", "designs"),
                           on_result=said)
    if ver.resumed:
        c.echo(f"  ({ver.resumed} of {n} designs from the checkpoint {ver.checkpoint.folder})")
    for p, v in zip(result["proposals"], ver.results):
        p["verification"] = v
    result["verification"] = ver.to_json()
    for line in verification_lines(result):
        c.echo(line)
    return ver.checkpoint


def _check(args):
    from ..study.executors import check_workers

    if args.top is None or not 1 <= args.top <= 50:
        raise InputError("--top", args.top, "must be an integer from 1 to 50")
    if not args.verify:
        c.check_unused(args, ("workers", "dask", "checkpoint", "progress"), "--verify",
                       "it says where and how the Drake checks run")
    check_workers(args.workers)
    c.check_outputs(args, "json")
    c.check_progress(args)
    out_dir = check_out_dir(args.out) if args.out else None
    root, owned = c.study_checkpoint_root(args, args.json or args.out) if args.verify else (None, False)
    return out_dir, root, owned


def run(args) -> int:
    import contextlib
    import time

    from ..report.markdown import table_lines
    from ..study.catalogue import load_catalogue, load_shaker
    from ..study.executors import DRAKE_PRELOAD, STUDY_PRELOAD, open_executor
    from ..study.proposal import result_dict
    from ..study.search import search

    t0 = time.perf_counter()
    out_dir, root, owned = _check(args)
    shaker = load_shaker(args.shaker)
    cat = load_catalogue(args.catalogue)
    store = None
    try:
        with contextlib.ExitStack() as stack:
            ex = None
            if args.verify:  # connect first: an unreachable scheduler costs no search
                stack.enter_context(c.terminate_as_interrupt())
                ex = stack.enter_context(open_executor(workers=args.workers, dask=args.dask,
                                                      preload=STUDY_PRELOAD + DRAKE_PRELOAD))
            res = search(shaker, cat, top=args.top, exhaustive=args.exhaustive,
                         progress=lambda s: c.echo(f"  {s}"))
            result = result_dict(res)
            for line in table_lines(result, counts=False):  # the search's progress printed them
                c.echo(line)
            if result["proposals"] and args.verify:
                store = _verify(args, res, result, ex, root)
    except KeyboardInterrupt as exc:
        if root is None:
            raise
        return c.interrupted("propose", exc, root)
    _write(args, out_dir, res, result)
    c.finish_checkpoint(store, owned)
    c.echo(f"({time.perf_counter() - t0:.1f} s)")
    return 0 if result["proposals"] else 1


def _write(args, out_dir, res, result) -> None:
    from ..io import provenance, write_json
    from ..study.catalogue import DEFAULT_CATALOGUE, DEFAULT_SHAKER

    shaker_file = Path(args.shaker) if args.shaker else DEFAULT_SHAKER
    cat_file = Path(args.catalogue) if args.catalogue else DEFAULT_CATALOGUE
    inputs = {"shaker_file": str(shaker_file), "shaker_text": shaker_file.read_text(),
              "catalogue_file": str(cat_file), "catalogue_text": cat_file.read_text(),
              "top": args.top, "exhaustive": args.exhaustive, "verify": args.verify}
    prov = provenance(inputs)
    if out_dir is not None:
        write_report(out_dir, res, result, prov)
        c.echo(f"report: {out_dir / 'report.md'}")
    if args.json:
        jpath = Path(args.json)
        if out_dir is None:
            _write_rigs(jpath.parent if str(jpath.parent) else Path("."), f"{jpath.stem}.", result, prov)
        write_json(jpath, result, prov)
        c.echo(f"JSON: {args.json}")
    if out_dir is None and not args.json:
        c.echo("(rig files: add --out DIR or --json FILE)")
