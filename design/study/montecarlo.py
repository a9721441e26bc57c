"""Monte Carlo: the probability that a rig has its isola, given the tolerances of its inputs.

Each toleranced input is drawn independently around its present value, by a normal law
(``std``) or a uniform one (``half_width``), in SI units or relative to the value
(``rel_std``, ``rel_half_width``). All draws are made up front from one seeded
:func:`numpy.random.default_rng`, one column per tolerance in the order given; the
samples are then evaluated in chunks through an executor (serial, process pool, Dask),
so the same seed gives the same numbers on any of them.

A sample has the isola when its margin (:func:`design.physics.isola.margin`) is positive.
A sample whose inputs make no valid rig (a normal law can draw Δ ≤ 0) has none; such
samples are counted separately. The probability comes with a binomial confidence
interval: Wilson's score interval (default) or Clopper–Pearson's exact one.

Optionally each valid sample is verified in Drake with
``design.study.verify.verify_rig(rig, quick=True)``; this is slow (shooting and two short
stepped-sine virtual experiments per sample: 3-5 s of one core for the Table 3 rig on this
machine), so such a study sends one sample per task by default.

A long study loses nothing: with ``checkpoint=DIR`` every chunk's results are stored as
they come back (:class:`design.checkpoint.StudyCheckpoint`), keyed by everything that
decides them (the rig, the tolerances, the drawn samples themselves, hence N and the seed,
the verification, the code's version and commit; not the chunk size, which changes no
result), and the same call after a kill computes only the samples that are missing. The
result is computed from the stored values in either case, so it is the same bit for bit.

Tolerance file (TOML, SI units), one table per input, named as for ``--param``::

    [stretch]
    distribution = "normal"
    std = 0.05e-3              # m

    [attachment.mass]          # a dotted name: the table "mass" inside "attachment"
    distribution = "uniform"
    rel_half_width = 0.02      # ±2 % of the present value
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..checkpoint import StudyCheckpoint, array_digest, code_version, inputs_key
from ..errors import InputError, did_you_mean, finite_number, read_toml
from ..physics.params import rig_params
from ..rig import Rig
from .executors import map_chunks
from .inputs import model_inputs, resolve_input, rig_with, short_name, unit
from .progress import ProgressLine
from .verify import verify_rig

DISTRIBUTIONS = {"normal": ("std", "rel_std"), "uniform": ("half_width", "rel_half_width")}
CI_METHODS = ("wilson", "clopper-pearson")
# samples a study draws at most: a sample's margin takes about 1.5 ms (10^6: half an hour
# on one core), its quick Drake verification seconds (10^3: hours); 10^12 samples asked for
# 7 TiB of draws (a MemoryError), 10^9 would have run for weeks
MAX_SAMPLES = 1_000_000
MAX_VERIFIED_SAMPLES = 1000


@dataclass(frozen=True)
class Tolerance:
    """One toleranced input: a normal (width = std) or uniform (width = half-width) law, SI."""

    param: str  # canonical input name
    distribution: str  # "normal" | "uniform"
    width: float  # std (normal) or half-width (uniform), SI units of the input
    nominal: float  # the present value, SI

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.distribution == "normal":
            return self.nominal + self.width * rng.standard_normal(n)
        return self.nominal + self.width * rng.uniform(-1.0, 1.0, n)

    def describe(self, rig: Rig) -> str:
        """E.g. ``stretch normal std 0.05 mm`` (display units)."""
        _, disp, scale = unit(self.param)
        w = "std" if self.distribution == "normal" else "±"
        return f"{short_name(rig, self.param)} {self.distribution} {w} {self.width * scale:.4g} {disp}"


def make_tolerance(rig: Rig, name: str, distribution: str, *, width: float | None = None,
                   rel_width: float | None = None, source: str | None = None) -> Tolerance:
    """A validated :class:`Tolerance` of input ``name`` (absolute or relative width)."""
    field_ = f"{name}" if source is None else f"[{name}]"
    param = resolve_input(rig, name, flag=field_)
    if distribution not in DISTRIBUTIONS:
        raise InputError(f"{field_}.distribution", distribution,
                         f"must be one of {', '.join(DISTRIBUTIONS)}", source)
    nominal = model_inputs(rig)[param]
    if (width is None) == (rel_width is None):
        a, r = DISTRIBUTIONS[distribution]
        raise InputError(field_, {"width": width, "rel_width": rel_width},
                         f"give exactly one of {a} (SI) or {r} (fraction of the value)", source)
    if width is None:
        w = finite_number(f"{field_}.relative width", rel_width, nonnegative=True, source=source)
        width = w * abs(nominal)
    else:
        width = finite_number(f"{field_}.width", width, nonnegative=True, source=source)
    return Tolerance(param=param, distribution=distribution, width=float(width),
                     nominal=float(nominal))


def _flatten(table: dict, prefix: str = "") -> dict[str, dict]:
    out = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if not isinstance(v, dict):
            raise InputError(name, v, "must be a table with distribution and std/half_width")
        if "distribution" in v:
            out[name] = v
        else:
            out.update(_flatten(v, name + "."))
    return out


def load_tolerances(path: str | Path, rig: Rig) -> list[Tolerance]:
    """Tolerances from a TOML file (format in the module docstring), in file order."""
    data, src = read_toml(path, "--tolerances")
    out = []
    for name, spec in _flatten(data).items():
        dist = spec.get("distribution")
        keys = DISTRIBUTIONS.get(dist) if isinstance(dist, str) else None
        if keys is None:
            raise InputError(f"[{name}].distribution", dist,
                             f"must be one of {', '.join(DISTRIBUTIONS)}", src)
        extra = set(spec) - {"distribution", *keys}
        if extra:
            hint = did_you_mean(sorted(extra)[0], keys)
            raise InputError(f"[{name}]", sorted(extra), f"unknown keys{hint}; a {dist} law takes "
                             f"{keys[0]} (SI) or {keys[1]} (fraction)", src)
        out.append(make_tolerance(rig, name, dist, width=spec.get(keys[0]),
                                  rel_width=spec.get(keys[1]), source=src))
    if not out:
        raise InputError("--tolerances", src, "names no toleranced input")
    return out


def parse_tolerance_flag(rig: Rig, text: str, distribution: str) -> Tolerance:
    """``NAME=WIDTH`` (SI) or ``NAME=P%`` (percent of the value) from --normal / --uniform."""
    flag = f"--{distribution}"
    if not isinstance(text, str) or "=" not in text:
        raise InputError(flag, text, "must be NAME=WIDTH (SI units) or NAME=P% (of the value)")
    name, w = (t.strip() for t in text.split("=", 1))
    try:
        if w.endswith("%"):
            return make_tolerance(rig, name, distribution, rel_width=float(w[:-1]) / 100.0)
        return make_tolerance(rig, name, distribution, width=float(w))
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise InputError(flag, text, str(exc)) from None
        raise InputError(flag, text, "the width must be a number (SI) or a percentage") from None


def draw_samples(tolerances: Sequence[Tolerance], n: int, seed: int | None) -> np.ndarray:
    """(n, len(tolerances)) samples, all drawn up front from ``default_rng(seed)``."""
    names = [t.param for t in tolerances]
    if len(set(names)) != len(names):
        dup = sorted({x for x in names if names.count(x) > 1})
        raise InputError("tolerances", dup, "each input may be toleranced once")
    rng = np.random.default_rng(seed)
    cols = [t.draw(rng, n) for t in tolerances]
    return np.column_stack(cols) if cols else np.empty((n, 0))


def quick_verify(rig: Rig) -> bool:
    """The Drake verdict of one sample: ``verify_rig(rig, quick=True).verdict`` (its sweeps
    print no progress lines: the study's own line says how far it is)."""
    return bool(verify_rig(rig, quick=True, progress=False).verdict)


def evaluate_samples(X, rig: Rig, params: Sequence[str], verify=False) -> list[dict]:
    """Margin, band and (optionally) the Drake verdict of each sample row of ``X``.

    ``verify``: False, True (:func:`quick_verify`) or a picklable callable ``rig -> bool``.
    The unit of work sent to executors: module-level, arguments picklable.
    """
    from .tolerance import isola_of_rigs

    out: list[dict] = []
    rigs, where = [], []  # the valid samples, their isolas evaluated in one batch
    for row in np.atleast_2d(np.asarray(X, dtype=float)):
        try:
            r = rig_with(rig, dict(zip(params, row)))
        except InputError:
            out.append({"valid": False, "margin": None, "band_hz": None, "verified": None})
            continue
        rigs.append(r)
        where.append(len(out))
        out.append({})
    for k, r, res in zip(where, rigs, isola_of_rigs(rigs)):
        band = res["band_hz"]
        out[k] = {"valid": True, "margin": res["margin"],
                  "band_hz": None if band is None else list(band), "verified": None}
        if verify:
            out[k]["verified"] = bool((quick_verify if verify is True else verify)(r))
    return out


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson's score interval of a binomial proportion k/n."""
    from scipy.stats import norm

    if n <= 0:
        return (0.0, 1.0)
    z = norm.ppf(0.5 + 0.5 * confidence)
    ph = k / n
    den = 1 + z * z / n
    centre = (ph + z * z / (2 * n)) / den
    half = z * math.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / den
    return max(0.0, float(centre - half)), min(1.0, float(centre + half))


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper–Pearson's exact (conservative) interval of a binomial proportion k/n."""
    from scipy.stats import beta

    if n <= 0:
        return (0.0, 1.0)
    a = 1 - confidence
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def proportion_interval(k: int, n: int, method: str = "wilson",
                        confidence: float = 0.95) -> tuple[float, float]:
    if method == "wilson":
        return wilson_interval(k, n, confidence)
    if method == "clopper-pearson":
        return clopper_pearson_interval(k, n, confidence)
    raise InputError("--ci", method, f"must be one of {', '.join(CI_METHODS)}")


@dataclass
class MonteCarloResult:
    """The probability that the isola exists under the tolerances, with its interval."""

    n: int
    seed: int | None
    tolerances: list[Tolerance]
    samples: np.ndarray = field(repr=False)  # (n, k) inputs, SI
    margins: np.ndarray = field(repr=False)  # (n,) margin, NaN for invalid rigs
    n_invalid: int
    n_exist: int
    probability: float
    ci: tuple[float, float]
    ci_method: str
    confidence: float
    n_verified: int | None = None  # samples that Drake verified (None: not asked)
    probability_verified: float | None = None
    ci_verified: tuple[float, float] | None = None
    bands_hz: list = field(repr=False, default_factory=list)
    resumed: int = 0  # samples taken from the checkpoint (not part of the JSON)
    checkpoint: StudyCheckpoint | None = field(repr=False, default=None)

    def to_json(self, rig: Rig | None = None) -> dict[str, Any]:
        return {
            "n": self.n, "seed": self.seed,
            "tolerances": [{"param": t.param, "distribution": t.distribution,
                            ("std" if t.distribution == "normal" else "half_width"): t.width,
                            "nominal": t.nominal} for t in self.tolerances],
            "n_invalid": self.n_invalid, "n_exist": self.n_exist,
            "probability": self.probability, "ci": list(self.ci), "ci_method": self.ci_method,
            "confidence": self.confidence,
            "n_verified": self.n_verified, "probability_verified": self.probability_verified,
            "ci_verified": None if self.ci_verified is None else list(self.ci_verified),
            "margin_quantiles": _quantiles(self.margins),
        }


def _quantiles(m: np.ndarray) -> dict[str, float | None]:
    # invalid rigs have no isola: rank them below every valid sample
    v = np.where(np.isnan(m), -np.inf, m)
    qs = {"p05": 5, "p25": 25, "p50": 50, "p75": 75, "p95": 95}
    out = {}
    for k, q in qs.items():
        # a quantile that interpolates with an invalid sample's -inf is NaN (inf - inf),
        # which is None, as -inf is: no margin there (numpy's warning about it is no news)
        with np.errstate(invalid="ignore"):
            x = float(np.percentile(v, q)) if v.size else math.nan
        out[k] = x if math.isfinite(x) else None
    return out


def _verify_setting(verify) -> Any:
    """What the checkpoint key records of the verification."""
    if verify is True:
        return {"verify_rig": {"quick": True}}
    if not verify:
        return None
    return {"callable": f"{getattr(verify, '__module__', '?')}."
                        f"{getattr(verify, '__qualname__', type(verify).__qualname__)}",
            "repr": repr(verify)}


def montecarlo_key(rig: Rig, tolerances: Sequence[Tolerance], X: np.ndarray, seed, verify) -> str:
    """The checkpoint key: everything that decides the samples' results (not the chunking,
    nor the interval method, which is computed afterwards from all of them)."""
    return inputs_key({"study": "montecarlo", "code": code_version(), "rig": rig.to_dict(),
                       "tolerances": [t.__dict__ for t in tolerances], "n": int(X.shape[0]),
                       "seed": seed, "samples_sha256": array_digest(X),
                       "verify": _verify_setting(verify)})


class _Tally:
    """Running counts over the samples done, for the progress line."""

    def __init__(self, ci: str, confidence: float, verify: bool):
        self.ci, self.confidence, self.verify = ci, confidence, verify
        self.n = self.exist = self.verified = 0

    def add(self, recs) -> None:
        for r in recs:
            self.exist += bool(r["margin"] is not None and r["margin"] > 0)
            self.verified += bool(r["verified"])
            self.n += 1

    def text(self) -> str:
        n, k, v = self.n, self.exist, self.verified
        lo, hi = proportion_interval(k, n, self.ci, self.confidence)
        out = (f"P = {k / n:.3g} ({self.confidence:.0%} {self.ci} {lo:.3g}-{hi:.3g})" if n
               else "P = -")
        if self.verify and n:
            vlo, vhi = proportion_interval(v, n, self.ci, self.confidence)
            out += f", verified in Drake {v / n:.3g} ({vlo:.3g}-{vhi:.3g})"
        return out


def check_samples(n, verify=False) -> int:
    """--monte-carlo N: an integer from 1 to :data:`MAX_SAMPLES` (:data:`MAX_VERIFIED_SAMPLES`
    when every sample is verified in Drake)."""
    cap = MAX_VERIFIED_SAMPLES if verify else MAX_SAMPLES
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= cap:
        raise InputError("--monte-carlo", n, f"must be an integer from 1 to {cap} (samples"
                         + (" verified in Drake, seconds each)" if verify else
                            f"; with --verify at most {MAX_VERIFIED_SAMPLES})"))
    return int(n)


def _validate(n, confidence, ci, tolerances, chunk_size, verify=False) -> None:
    check_samples(n, verify)
    if not 0 < confidence < 1:
        raise InputError("--confidence", confidence, "must lie strictly between 0 and 1")
    if ci not in CI_METHODS:
        raise InputError("--ci", ci, f"must be one of {', '.join(CI_METHODS)}")
    if not tolerances:
        raise InputError("tolerances", [], "give at least one toleranced input")
    if chunk_size is not None and (isinstance(chunk_size, bool) or int(chunk_size) != chunk_size
                                   or chunk_size < 1):
        raise InputError("--chunk-size", chunk_size, "must be a positive integer")


def monte_carlo(rig: Rig, tolerances: Sequence[Tolerance], n: int, seed: int | None = 0, *,
                verify=False, executor=None, chunk_size: int | None = None,
                ci: str = "wilson", confidence: float = 0.95,
                progress=None, checkpoint: str | Path | None = None) -> MonteCarloResult:
    """Probability that the rig has its inner detached curve under the tolerances.

    Parameters
    ----------
    rig : Rig
    tolerances : list of Tolerance
        From :func:`load_tolerances`, :func:`parse_tolerance_flag` or :func:`make_tolerance`.
    n : int
        Number of samples.
    seed : int or None
        Seed of :func:`numpy.random.default_rng` (recorded in the result). With None the
        draws differ from run to run, and so does the checkpoint key: nothing is resumed.
    verify : bool or callable
        Also verify every valid sample in Drake (:func:`quick_verify`), or with a picklable
        ``rig -> bool`` of the caller's.
    executor : concurrent.futures.Executor, optional
        Where the chunks run (:func:`design.study.executors.open_executor`).
    chunk_size : int, optional
        Samples per chunk sent to the executor (default 64; 1 with ``verify``). Changes
        neither the result nor the checkpoint key.
    ci : "wilson" | "clopper-pearson"
    confidence : float
        Confidence level of the interval, in (0, 1).
    progress : :class:`~design.study.progress.ProgressLine` or callable, optional
        A ProgressLine gets the running estimate (probability and interval so far); a plain
        callable is called ``(done, total)`` as chunks come back.
    checkpoint : folder, optional
        Where the study's checkpoint folder goes (:class:`design.checkpoint.StudyCheckpoint`);
        resumed from when the key matches. Left in place: the caller removes it
        (``result.checkpoint.remove()``) once the result is safely written.
    """
    _validate(n, confidence, ci, tolerances, chunk_size, bool(verify))
    X = draw_samples(tolerances, int(n), seed)
    params = [t.param for t in tolerances]
    if chunk_size is None:
        chunk_size = 1 if verify else 64
    store = None
    done: dict[int, Any] = {}
    if checkpoint is not None:
        store = StudyCheckpoint(checkpoint, "montecarlo", montecarlo_key(rig, tolerances, X, seed, verify),
                                int(n), describe={"rig": rig.name, "n": int(n), "seed": seed,
                                                  "tolerances": [t.describe(rig) for t in tolerances],
                                                  "verify": bool(verify)})
        done = store.load()
    tally = _Tally(ci, confidence, bool(verify))
    tally.add(done.values())

    def save(a, recs):
        recs = store.save(a, recs) if store is not None else recs
        tally.add(recs)
        return recs

    line = progress if isinstance(progress, ProgressLine) else None
    if line is not None:
        line.begin(int(n), len(done), tally.text)
    try:
        recs = map_chunks(evaluate_samples, X, rig, params, verify, executor=executor,
                          chunk_size=chunk_size, progress=progress, done=done, save=save)
    finally:
        if line is not None:
            line.end()
    out = _result(recs, X, int(n), seed, tolerances, ci, confidence, verify)
    out.resumed, out.checkpoint = len(done), store
    return out


def _result(recs, X, n, seed, tolerances, ci, confidence, verify) -> MonteCarloResult:
    margins = np.array([np.nan if r["margin"] is None else r["margin"] for r in recs])
    n_invalid = int(sum(not r["valid"] for r in recs))
    n_exist = int(np.sum(margins > 0))  # NaN compares False: invalid samples have no isola
    out = MonteCarloResult(n=n, seed=seed, tolerances=list(tolerances), samples=X,
                           margins=margins, n_invalid=n_invalid, n_exist=n_exist,
                           probability=n_exist / n, ci=proportion_interval(n_exist, n, ci, confidence),
                           ci_method=ci, confidence=confidence,
                           bands_hz=[r["band_hz"] for r in recs])
    if verify:
        nv = int(sum(bool(r["verified"]) for r in recs))
        out.n_verified = nv
        out.probability_verified = nv / n
        out.ci_verified = proportion_interval(nv, n, ci, confidence)
    return out
