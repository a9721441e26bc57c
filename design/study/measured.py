"""Measured stepped-sine data: the CSV format, its reader and writer, and synthetic data.

The format (``docs/measured-data.md``): a CSV file with a header line; lines starting with
``#`` are comments (the project's own CSV files start with ``# `` provenance lines, see
:func:`design.io.write_csv`) and blank lines are skipped. Columns:

``sweep`` (required)
    a label per stepped sine; the rows of one sweep are contiguous and in the order
    measured, so the sweep's direction ("up" or "down") follows from its frequencies.
``f_hz`` (required)
    the drive frequency of the step, Hz, within :data:`F_HZ_RANGE` (0.001-1e5); within one
    sweep strictly monotonic.
``acc`` or ``acc_g`` (exactly one required)
    the amplitude of the first harmonic of the suspended mass's acceleration, m/s² (or in
    g, converted with g = 9.80665 m/s²), > 0. (For a bare-shaker test the head's.)
``force_n`` (optional)
    the measured force amplitude at that step, N, > 0.
``phase_deg`` (optional)
    the phase of the acceleration's first harmonic relative to the force, degrees:
    a(t) = |a| cos(ωt + φ) when the force is F cos(ωt).
``settled`` (optional)
    whether the step reached steady state: true/false (also 1/0, yes/no); default true.
``temperature_c`` (optional)
    the temperature at that step, °C (nylon's modulus drifts with it).

Every optional column, when present, must have a value in every row. Bad input is one
:class:`~design.errors.InputError` naming the file, the line and the column.

:func:`write_sweeps` writes the same format (atomically, with provenance comment lines), so
a simulated sweep (``isola-rig sweep --csv``) and a measured one are interchangeable;
:func:`simulate_measurement` makes realistic synthetic data with the stepped-sine engine
(:func:`design.multibody.sweep.sweep_rig`): log-normal noise on the amplitudes, outliers,
missing steps.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import InputError, check_input_file, read_text_file

G0 = 9.80665  # m/s² per g (standard gravity, exact by definition)

REQUIRED = ("sweep", "f_hz")
OPTIONAL = ("force_n", "phase_deg", "settled", "temperature_c")
COLUMNS = ("sweep", "f_hz", "acc", "acc_g") + OPTIONAL
_TRUE = {"true", "1", "yes"}
_FALSE = {"false", "0", "no"}


# ----------------------------------------------------------------------------------------
# Data
# ----------------------------------------------------------------------------------------

@dataclass
class Sweep:
    """One stepped sine, in the order measured (SI units)."""

    label: str
    f_hz: np.ndarray  # Hz, strictly monotonic
    acc: np.ndarray  # m/s², first-harmonic acceleration amplitude, > 0
    lines: np.ndarray | None = None  # file line number of each point (None: not from a file)
    force_n: np.ndarray | None = None  # N, measured force amplitude per step
    phase_deg: np.ndarray | None = None  # deg, acceleration vs force
    settled: np.ndarray | None = None  # bool per step; None: all settled
    temperature_c: np.ndarray | None = None  # °C
    source: str | None = None  # the file it was read from (its ``lines`` are that file's)

    def __post_init__(self):
        self.f_hz = np.asarray(self.f_hz, dtype=float)
        self.acc = np.asarray(self.acc, dtype=float)
        n = self.f_hz.size
        if self.settled is None:
            self.settled = np.ones(n, dtype=bool)
        self.settled = np.asarray(self.settled, dtype=bool)
        for name in ("force_n", "phase_deg", "temperature_c"):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, np.asarray(v, dtype=float))
        if self.lines is not None:
            self.lines = np.asarray(self.lines, dtype=int)
        for name in ("acc", "settled", "force_n", "phase_deg", "temperature_c", "lines"):
            v = getattr(self, name)
            if v is not None and v.shape != (n,):
                raise ValueError(f"sweep {self.label!r}: {name} has shape {v.shape}, f_hz ({n},)")

    @property
    def direction(self) -> str:
        """"up" or "down": the way the frequencies go (a sweep goes one way)."""
        return "up" if self.f_hz[-1] > self.f_hz[0] else "down"

    @property
    def n(self) -> int:
        return int(self.f_hz.size)

    def to_json(self) -> dict:
        out: dict[str, Any] = {"label": self.label, "direction": self.direction,
                               "f_hz": self.f_hz, "acc": self.acc, "settled": self.settled}
        for name in ("force_n", "phase_deg", "temperature_c", "lines"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out


@dataclass
class MeasuredData:
    """The sweeps of a file, in file order."""

    sweeps: list[Sweep]
    source: str | None = None  # the file read (None: made in memory)
    columns: tuple[str, ...] = ()  # the columns the file had
    comments: list[str] = field(default_factory=list)  # the '#' lines, without the '#'
    notes: dict = field(default_factory=dict)  # e.g. what simulate_measurement did

    @property
    def n_points(self) -> int:
        return sum(s.n for s in self.sweeps)

    @property
    def labels(self) -> list[str]:
        return [s.label for s in self.sweeps]

    def sweep(self, label: str) -> Sweep:
        for s in self.sweeps:
            if s.label == label:
                return s
        raise KeyError(label)

    def to_json(self) -> dict:
        return {"source": self.source, "columns": list(self.columns),
                "sweeps": [s.to_json() for s in self.sweeps], "notes": self.notes}


# ----------------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------------

@dataclass
class Table:
    """A CSV file's header and rows as text, with file line numbers (shared by the readers)."""

    header: list[str]
    header_line: int
    rows: list[tuple[int, list[str]]]
    comments: list[str]
    source: str


def read_table(path: str | Path, allowed: Sequence[str], *, field: str = "DATA",
               example: str = "sweep,f_hz,acc") -> Table:
    """Read a comma-separated file: '#' comment lines and blank lines skipped, a header of
    known, distinct column names, then rows with as many fields as the header."""
    path = Path(path)
    src = str(path)
    check_input_file(path, field)
    text = read_text_file(path, field)
    header: list[str] | None = None
    header_line = 0
    rows: list[tuple[int, list[str]]] = []
    comments: list[str] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            comments.append(stripped[1:].strip())
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        if header is None:
            header, header_line = cells, lineno
            _check_header(cells, lineno, allowed, src)
            continue
        if len(cells) != len(header):
            raise InputError(f"line {lineno}", line, f"has {len(cells)} fields; the header "
                             f"(line {header_line}) has {len(header)}: {','.join(header)}", src)
        rows.append((lineno, cells))
    if header is None:
        raise InputError(field, src, f"is empty: no header line (expected e.g. '{example}')")
    if not rows:
        raise InputError(field, src, f"has a header (line {header_line}) but no data rows")
    return Table(header=header, header_line=header_line, rows=rows, comments=comments, source=src)


def _check_header(cells: list[str], lineno: int, allowed: Sequence[str], src: str) -> None:
    seen: set[str] = set()
    for name in cells:
        if name not in allowed:
            hint = ("; columns are separated by commas" if (";" in name or "\t" in name)
                    else "")
            raise InputError(f"line {lineno}, column {name!r}", name,
                             f"unknown column; allowed: {', '.join(allowed)}{hint}", src)
        if name in seen:
            raise InputError(f"line {lineno}, column {name!r}", name, "appears twice", src)
        seen.add(name)


def cell_number(text: str, lineno: int, col: str, src: str, unit: str, *,
                positive: bool = False, minimum: float | None = None,
                maximum: float | None = None, what: str = "") -> float:
    """A finite number from a cell; errors name the line and the column."""
    where = f"line {lineno}, column {col}"
    if text == "":
        raise InputError(where, text, f"missing value; a number ({unit}) is required", src)
    try:
        v = float(text)
    except ValueError:
        raise InputError(where, text, f"must be a number ({unit})", src) from None
    if not math.isfinite(v):
        raise InputError(where, text, f"must be a finite number ({unit})", src)
    if positive and not v > 0:
        raise InputError(where, text, f"must be positive ({unit}){what}", src)
    if minimum is not None and v < minimum:
        raise InputError(where, text, f"must be at least {minimum:g} ({unit}){what}", src)
    if maximum is not None and v > maximum:
        raise InputError(where, text, f"must be at most {maximum:g} ({unit}){what}", src)
    return v


# Drive frequencies a data file may hold, Hz: a stepped sine on a shaker. Beyond these (a
# period of 17 minutes; 100 kHz, ultrasound, above any electrodynamic shaker) a number is a
# typing or unit slip, and the bare-shaker fit's |X|/F = acc/ω² under- or overflows
# (1e308 Hz ended in a math domain error). Against a rig the analysis's own drive range
# applies besides (:func:`check_drive_frequencies`).
F_HZ_RANGE = (1e-3, 1e5)
# Beyond these a cell is a unit or typing slip, not a measurement (found by a review: acc =
# 1e300 was fitted, pinned to the box's edge; temperature_c = 5000 °C and -273.15 °C read).
# acc and force_n: the magnitude a rig file's SI numbers may have, so that every file a
# simulation of a valid rig writes (sweep --csv) reads back.
ACC_MAX = 1e15  # m/s²
FORCE_MAX = 1e15  # N
T_RANGE_C = (-50.0, 100.0)  # °C, a laboratory's air (the room model holds within ±30 K)


def cell_frequency(text: str, lineno: int, col: str, src: str) -> float:
    """A drive frequency from a cell (Hz, within :data:`F_HZ_RANGE`)."""
    f = cell_number(text, lineno, col, src, "Hz", positive=True)
    lo, hi = F_HZ_RANGE
    if not lo <= f <= hi:
        raise InputError(f"line {lineno}, column {col}", text, f"must lie between {lo:g} and "
                         f"{hi:g} Hz (a stepped sine on a shaker)", src)
    return f


def _cell_bool(text: str, lineno: int, col: str, src: str) -> bool:
    t = text.lower()
    if t in _TRUE:
        return True
    if t in _FALSE:
        return False
    raise InputError(f"line {lineno}, column {col}", text,
                     "must be true or false (also 1/0, yes/no)", src)


_AMP = "; an amplitude is the magnitude of the first harmonic (its sign belongs in phase_deg)"


def _parse_row(lineno: int, cells: list[str], header: list[str], acc_col: str,
               src: str) -> dict:
    """One data row -> typed values (SI)."""
    d = dict(zip(header, cells))
    label = d["sweep"]
    if not label:
        raise InputError(f"line {lineno}, column sweep", label, "missing sweep label", src)
    out: dict[str, Any] = {"label": label, "line": lineno,
                           "f_hz": cell_frequency(d["f_hz"], lineno, "f_hz", src)}
    unit = "m/s²" if acc_col == "acc" else "g"
    a = cell_number(d[acc_col], lineno, acc_col, src, unit, positive=True, what=_AMP,
                    maximum=ACC_MAX if acc_col == "acc" else ACC_MAX / G0)
    out["acc"] = a if acc_col == "acc" else a * G0
    if "force_n" in d:
        out["force_n"] = cell_number(d["force_n"], lineno, "force_n", src, "N", positive=True,
                                     maximum=FORCE_MAX, what="; a force amplitude")
    if "phase_deg" in d:
        out["phase_deg"] = cell_number(d["phase_deg"], lineno, "phase_deg", src, "degrees")
    if "settled" in d:
        out["settled"] = _cell_bool(d["settled"], lineno, "settled", src)
    if "temperature_c" in d:
        out["temperature_c"] = cell_number(d["temperature_c"], lineno, "temperature_c", src,
                                           "°C", minimum=T_RANGE_C[0], maximum=T_RANGE_C[1],
                                           what="; a laboratory's temperature")
    return out


def _check_frequencies(label: str, f: list[float], lines: list[int], src: str) -> None:
    """Each frequency once, and one way (a sweep goes one way)."""
    seen: dict[float, int] = {}
    for k, (fk, ln) in enumerate(zip(f, lines)):
        if fk in seen:
            raise InputError(f"line {ln}, column f_hz", fk,
                             f"repeats line {seen[fk]} in sweep {label!r}: a sweep visits each "
                             "frequency once (give a second pass its own sweep label)", src)
        seen[fk] = ln
        if k >= 2 and (fk - f[k - 1]) * (f[1] - f[0]) < 0:
            way = "up" if f[1] > f[0] else "down"
            raise InputError(f"line {ln}, column f_hz", fk,
                             f"turns back: sweep {label!r} goes {way} from line {lines[0]} to "
                             f"line {lines[k - 1]} (a sweep goes one way; give the return pass "
                             "its own sweep label)", src)


def read_sweeps(path: str | Path) -> MeasuredData:
    """Read a measured-sweep CSV (the format of the module docstring) into SI arrays.

    Raises :class:`~design.errors.InputError` (one line naming the file, line and column)
    for a missing or empty file, an unknown, repeated or missing column, both ``acc`` and
    ``acc_g``, text or NaN in a number, a zero or negative amplitude or frequency, a
    frequency repeated within a sweep or a sweep that turns back, a sweep of one point, and
    the rows of one sweep split by another's.
    """
    t = read_table(path, COLUMNS)
    src, header = t.source, t.header
    for col in REQUIRED:
        if col not in header:
            raise InputError(f"line {t.header_line}, column {col}", None,
                             "missing; required columns are sweep, f_hz and acc (m/s²) or "
                             "acc_g (g)", src)
    if "acc" in header and "acc_g" in header:
        raise InputError(f"line {t.header_line}, columns acc and acc_g", "acc,acc_g",
                         "give one of them: the amplitude in m/s² (acc) or in g (acc_g)", src)
    if "acc" not in header and "acc_g" not in header:
        raise InputError(f"line {t.header_line}, column acc", None,
                         "missing; give acc (m/s²) or acc_g (g)", src)
    acc_col = "acc" if "acc" in header else "acc_g"
    groups: dict[str, list[dict]] = {}
    last = None
    for lineno, cells in t.rows:
        row = _parse_row(lineno, cells, header, acc_col, src)
        lab = row["label"]
        if lab != last and lab in groups:
            prev = groups[lab][-1]["line"]
            raise InputError(f"line {lineno}, column sweep", lab,
                             f"sweep {lab!r} (last row at line {prev}) resumes after sweep "
                             f"{last!r}: the rows of one sweep must be contiguous", src)
        groups.setdefault(lab, []).append(row)
        last = lab
    sweeps = [_sweep_from_rows(lab, rows, header, src) for lab, rows in groups.items()]
    return MeasuredData(sweeps=sweeps, source=src, columns=tuple(header), comments=t.comments)


def _sweep_from_rows(label: str, rows: list[dict], header: list[str], src: str) -> Sweep:
    f = [r["f_hz"] for r in rows]
    lines = [r["line"] for r in rows]
    if len(rows) < 2:
        raise InputError(f"line {lines[0]}, column sweep", label,
                         "is a sweep of one point; a sweep needs at least two frequencies "
                         "(its direction follows from them)", src)
    _check_frequencies(label, f, lines, src)
    opt = {name: [r[name] for r in rows] for name in OPTIONAL if name in header}
    return Sweep(label=label, f_hz=np.array(f), acc=np.array([r["acc"] for r in rows]),
                 lines=np.array(lines), source=src, **opt)


def read_sweep_files(paths) -> MeasuredData:
    """The sweeps of one or more measured-sweep files, in the order given (a lab that ran
    each stepped sine as its own ``sweep --csv`` has a file per sweep). One file is
    :func:`read_sweeps`; several are :func:`join_sweeps` of each."""
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    if not paths:
        raise InputError("DATA.csv", None, "missing; give one or more measured-sweep files")
    datas = [read_sweeps(p) for p in paths]
    return datas[0] if len(datas) == 1 else join_sweeps(datas)


def join_sweeps(datas: Sequence[MeasuredData]) -> MeasuredData:
    """The sweeps of several files as one data set: each sweep keeps its file (``source``,
    whose line numbers its points carry); a label in two files is an error (a sweep is
    known by its label in every result)."""
    seen: dict[str, str | None] = {}
    sweeps = []
    for d in datas:
        for sw in d.sweeps:
            if sw.label in seen:
                raise InputError("sweep", sw.label, f"is in both {seen[sw.label]} and "
                                 f"{d.source}: give each sweep its own label (sweep --label, or "
                                 "the file's sweep column)", d.source)
            seen[sw.label] = d.source
            sweeps.append(sw)
    return MeasuredData(sweeps, source=" + ".join(str(d.source) for d in datas),
                        columns=tuple(dict.fromkeys(c for d in datas for c in d.columns)),
                        comments=[c for d in datas for c in d.comments])


def check_drive_frequencies(rig, f_hz, lines, source: str | None) -> None:
    """Every frequency of a data file (``f_hz``, with the file's ``lines``: each -1 or None
    where not from a file; ``lines`` None for none) within the drive frequencies the analysis handles for ``rig``
    (:func:`design.formulas.drive_range`: 0.01 min(1, Ω0) to 10 max(1, Ω0) times f_s); the
    first outside is one :class:`~design.errors.InputError` naming its line."""
    from ..formulas import check_drive, drive_range
    from ..physics.params import rig_params

    rp = rig_params(rig)
    lo, hi = drive_range(rp.Omega0, rp.f_s_hz)
    f = np.asarray(f_hz, dtype=float)
    bad = np.flatnonzero(~((f >= lo) & (f <= hi)))
    if bad.size:
        k = int(bad[0])
        line = None if lines is None else lines[k]
        where = f"line {int(line)}, column f_hz" if line is not None and line >= 0 else "f_hz"
        check_drive(where, float(f[k]), rp.Omega0, rp.f_s_hz, source)


# ----------------------------------------------------------------------------------------
# Writing
# ----------------------------------------------------------------------------------------

def check_label(label: str, field: str = "sweep label") -> None:
    """A label the CSV can hold and the reader gives back unchanged."""
    if (not isinstance(label, str) or not label.strip() or label != label.strip()
            or any(ch in label for ch in ',"\n\r') or label.startswith("#")):
        raise InputError(field, label, "must be non-empty text without commas, quotes "
                         "or line breaks, not starting with '#' or a space")


def sweep_rows(sweeps: Sequence[Sweep]) -> tuple[list[str], list[list]]:
    """The header and rows of :func:`write_sweeps` (the columns every sweep has)."""
    if not sweeps:
        raise InputError("sweeps", [], "nothing to write: no sweep")
    opt = []
    for name in ("force_n", "phase_deg", "temperature_c"):
        have = [getattr(s, name) is not None for s in sweeps]
        if all(have):
            opt.append(name)
        elif any(have):
            raise InputError(name, [s.label for s, h in zip(sweeps, have) if not h],
                             "is given for some sweeps but not these; one file has one set of "
                             "columns")
    header = ["sweep", "f_hz", "acc"] + opt + ["settled"]
    rows = []
    for s in sweeps:
        check_label(s.label)
        if s.n < 2:
            raise InputError("sweep", s.label, "has fewer than two points; a sweep needs at "
                             "least two frequencies")
        for k in range(s.n):
            rows.append([s.label, float(s.f_hz[k]), float(s.acc[k])]
                        + [float(getattr(s, name)[k]) for name in opt]
                        + ["true" if s.settled[k] else "false"])
    return header, rows


def simulated_law(data: MeasuredData) -> str | None:
    """The lines' force law of the model that simulated ``data``, when its provenance says
    (``sweep --model lumped`` and :func:`simulate_measurement` on "lumped": "cubic", Eq. (1),
    unless a force law is recorded; on "drake": "exact", the multibody model's lines); None
    for measured data or a file that does not say."""
    import json

    found = [data.notes] if data.notes else []
    for c in data.comments:
        c = c.strip()
        if c.startswith("{"):
            try:
                obj = json.loads(c)
            except ValueError:
                continue
            if isinstance(obj, dict):
                inputs = obj.get("inputs")  # a provenance line; else the object itself
                found.append(inputs if isinstance(inputs, dict) else obj)
    for d in found:
        model = d.get("model")
        if model == "lumped":
            law = d.get("force", "cubic")
            return law if law in ("cubic", "exact") else None
        if model == "drake":
            return "exact"
    return None


def write_sweeps(path: str | Path, sweeps: MeasuredData | Sequence[Sweep], prov: dict) -> None:
    """Write sweeps as one measured-sweep CSV, atomically, the provenance as '#' lines.

    Floats are written with ``repr`` (they read back bit-identical). The optional columns
    written are those every sweep has; ``settled`` is always written.
    """
    from ..io import write_csv

    items = sweeps.sweeps if isinstance(sweeps, MeasuredData) else list(sweeps)
    header, rows = sweep_rows(items)
    write_csv(path, header, rows, prov)


def wrap_degrees(phi):
    """Angles in degrees wrapped to (-180, 180]."""
    w = -((180.0 - np.asarray(phi, dtype=float)) % 360.0) + 180.0
    return float(w) if np.ndim(w) == 0 else w


def sweep_from_result(res, label: str = "sweep", force=None) -> Sweep:
    """A simulated stepped sine (:class:`design.multibody.sweep.SweepResult`) as a Sweep.

    ``phase_deg`` is the step's ``acc_phase`` relative to the drive phase φ0 (``res.phase``),
    so a(t) = |a| cos(ωt + φ) for the force F cos(ωt); ``force_n`` = ``force`` at every step
    (a number, or one value per step).
    """
    st = res.steps
    f = np.array([s.f_hz for s in st])
    phase = wrap_degrees(np.degrees(np.array([s.acc_phase for s in st]) - res.phase))
    return Sweep(label=label, f_hz=f, acc=np.array([s.acc for s in st]),
                 phase_deg=np.atleast_1d(phase),
                 settled=np.array([bool(s.settled) for s in st]),
                 force_n=None if force is None else np.broadcast_to(
                     np.asarray(force, dtype=float), f.shape).copy())


# ----------------------------------------------------------------------------------------
# Synthetic measurements
# ----------------------------------------------------------------------------------------

def _sweep_specs(sweeps: Iterable) -> list[tuple[float, float, float, Any]]:
    out = []
    for k, spec in enumerate(sweeps):
        spec = tuple(spec)
        if len(spec) not in (3, 4):
            raise InputError(f"sweeps[{k}]", spec, "must be (from_hz, to_hz, step_hz[, start])")
        start = spec[3] if len(spec) == 4 else "rest"
        if isinstance(start, str) and start not in ("rest", "ramp", "previous"):
            raise InputError(f"sweeps[{k}].start", start,
                             'must be "rest", "ramp", "previous" or a state vector')
        if k == 0 and isinstance(start, str) and start == "previous":
            raise InputError("sweeps[0].start", start, "the first sweep has no previous one")
        out.append((float(spec[0]), float(spec[1]), float(spec[2]), start))
    if not out:
        raise InputError("sweeps", [], "give at least one (from_hz, to_hz, step_hz[, start])")
    return out


def _perturb(clean: list[Sweep], rng: np.random.Generator, noise: float,
             phase_noise_deg: float, outliers: int, outlier_factor: float,
             missing: int) -> tuple[list[Sweep], dict]:
    """Noise, outliers and missing steps on clean sweeps (a new list; the notes say where)."""
    index = [(i, k) for i, s in enumerate(clean) for k in range(s.n)]
    if outliers > len(index):
        raise InputError("outliers", outliers, f"must be at most the {len(index)} points")
    picked = rng.choice(len(index), size=outliers, replace=False) if outliers else []
    out_set = {index[j] for j in picked}
    drop: set[tuple[int, int]] = set()
    if missing:
        spare = [ik for ik in index if ik not in out_set]
        for j in rng.permutation(len(spare)):
            i, k = spare[j]
            if len(drop) >= missing:
                break
            if clean[i].n - sum(1 for d in drop if d[0] == i) > 2:
                drop.add((i, k))
        if len(drop) < missing:
            raise InputError("missing", missing, "leaves a sweep with fewer than two points")
    notes = {"noise": noise, "phase_noise_deg": phase_noise_deg, "outlier_factor": outlier_factor,
             "outliers": [], "missing": []}
    result = []
    for i, s in enumerate(clean):
        acc = s.acc * np.exp(noise * rng.standard_normal(s.n))
        phase = None
        if s.phase_deg is not None:
            phase = wrap_degrees(s.phase_deg + phase_noise_deg * rng.standard_normal(s.n))
        for k in range(s.n):
            if (i, k) in out_set:
                acc[k] *= outlier_factor if rng.random() < 0.5 else 1.0 / outlier_factor
                notes["outliers"].append([s.label, float(s.f_hz[k])])
            if (i, k) in drop:
                notes["missing"].append([s.label, float(s.f_hz[k])])
        keep = np.array([(i, k) not in drop for k in range(s.n)])
        result.append(Sweep(label=s.label, f_hz=s.f_hz[keep], acc=acc[keep],
                            phase_deg=None if phase is None else np.atleast_1d(phase)[keep],
                            settled=s.settled[keep],
                            force_n=None if s.force_n is None else s.force_n[keep]))
    return result, notes


def set_force(sim, force: float) -> None:
    """Set the drive amplitude F (N) of a period simulator for the next steps: the lumped
    Eq. (1) (its coefficients) or the Drake model's RK4 loop (its drive table); Drake's RK3
    Simulator has F inside its diagram and cannot."""
    import dataclasses

    if hasattr(sim, "eq"):
        sim.eq = dataclasses.replace(sim.eq, F=float(force))
    elif hasattr(sim, "F") and getattr(sim, "integrator_name", "rk4") == "rk4":
        sim.F = float(force)
    else:
        raise InputError("force_variation", force, "this simulator cannot change its force "
                         "between steps (Drake's runge_kutta3 integrator); use rk4 or lumped")


def _run_sweep_with_force(rig, sim, f0, f1, step, start, rng, variation, kw):
    """One stepped sine whose force amplitude changes from step to step: F_k = F e^{v z_k},
    z_k standard normal (the amplifier's output into the shaker's changing impedance);
    returns (result, forces per step)."""
    from ..multibody.sweep import sweep_rig
    from ..simulation.stepped import step_frequencies

    n = step_frequencies(f0, f1, step).size
    F = rig.shaker.force * np.exp(variation * rng.standard_normal(n))
    set_force(sim, F[0])

    def next_force(i, _step):
        if i + 1 < n:
            set_force(sim, F[i + 1])

    res = sweep_rig(rig, f0, f1, step, start=start, sim=sim, progress=False, on_step=next_force,
                    **kw)
    return res, F[:len(res.steps)]


def simulate_measurement(rig, sweeps, *, model: str = "lumped", noise: float = 0.02,
                         seed: int = 0, outliers: int = 0, outlier_factor: float = 3.0,
                         missing: int = 0, labels: Sequence[str] | None = None,
                         phase_noise_deg: float | None = None, opts=None,
                         force_variation: float = 0.0,
                         path: str | Path | None = None, **sim_kw) -> MeasuredData:
    """Synthetic stepped-sine data of ``rig`` from the stepped-sine engine, as if measured.

    ``sweeps``: (from_hz, to_hz, step_hz[, start]) per stepped sine, start "rest" (default),
    "ramp", "previous" (from the previous sweep's final state, the shaker left running) or
    a state vector. Each is run by :func:`design.multibody.sweep.sweep_rig` on ``model``
    ("lumped": Eq. (1) by scipy, fast; "drake": the multibody model; ``sim_kw`` go to
    :func:`~design.multibody.sweep.make_simulator`). Then, with ``numpy.random`` seeded by
    ``seed``:

    * noise: each amplitude times exp(noise·N(0,1)) (log-normal, multiplicative; 0.02 ≈ 2 %),
      each phase plus ``phase_noise_deg``·N(0,1) degrees (default: degrees(noise), the
      phase error of a complex relative error of size ``noise``);
    * ``outliers`` points (at random) multiplied or divided by ``outlier_factor``;
    * ``missing`` steps (at random, not outliers) dropped, each sweep keeping two or more.

    ``force_n`` is the rig's force amplitude at every step, or with ``force_variation`` v > 0
    the step's own F e^{v z} (z standard normal per step, seeded by ``seed``; the simulator
    is driven with it); ``settled`` the engine's verdict.
    ``notes`` records the seed, the simulated sweeps and which points were made outliers or
    dropped. With ``path`` the data are also written there (:func:`write_sweeps`).
    """
    from ..io import provenance
    from ..multibody.sweep import make_simulator, sweep_rig

    specs = _sweep_specs(sweeps)
    if labels is None:
        labels = [f"s{k + 1}" for k in range(len(specs))]
    if len(labels) != len(specs):
        raise InputError("labels", list(labels), f"must give one label per sweep ({len(specs)})")
    for name, v in (("noise", noise), ("outlier_factor", outlier_factor)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise InputError(name, v, "must be a finite number >= 0")
    pn = math.degrees(noise) if phase_noise_deg is None else float(phase_noise_deg)
    if not (isinstance(force_variation, (int, float)) and math.isfinite(force_variation)
            and 0 <= force_variation < 0.5):
        raise InputError("force_variation", force_variation, "must be a number from 0 to 0.5")
    kw = {} if opts is None else {"opts": opts}
    frng = np.random.default_rng([int(seed), 1])
    clean, prev = [], None
    for (f0, f1, step, start), lab in zip(specs, labels):
        phase = 0.0
        if isinstance(start, str) and start == "previous":
            start, phase = prev.final_state, prev.phase
        sim = make_simulator(rig, model, phase=phase, **sim_kw)
        if force_variation > 0:
            res, forces = _run_sweep_with_force(rig, sim, f0, f1, step, start, frng,
                                                float(force_variation), kw)
        else:
            res = sweep_rig(rig, f0, f1, step, start=start, sim=sim, progress=False, **kw)
            forces = rig.shaker.force
        if len(res.steps) < 2:
            raise InputError("sweeps", (f0, f1, step), "gave fewer than two steps"
                             + (f" (stopped: {res.stopped['reason']})" if res.stopped else ""))
        clean.append(sweep_from_result(res, lab, forces))
        prev = res
    rng = np.random.default_rng(seed)
    out, notes = _perturb(clean, rng, float(noise), pn, int(outliers), float(outlier_factor),
                          int(missing))
    notes |= {"seed": seed, "model": model,
              "force": sim_kw.get("force", "cubic") if model == "lumped" else "exact",
              "sweeps": [[f0, f1, st, s if isinstance(s, str) else "state"]
                         for f0, f1, st, s in specs]}
    data = MeasuredData(sweeps=out, source=None if path is None else str(path),
                        columns=("sweep", "f_hz", "acc", "force_n", "phase_deg", "settled"),
                        notes=notes)
    if path is not None:
        write_sweeps(path, data, provenance({"rig": rig.to_dict(), **notes}, seed))
    return data


__all__ = ["G0", "Sweep", "MeasuredData", "read_sweeps", "write_sweeps", "sweep_rows",
           "sweep_from_result", "simulate_measurement", "check_label", "read_table", "cell_number",
           "cell_frequency", "wrap_degrees"]
