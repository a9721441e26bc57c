"""design.study.montecarlo: tolerance laws, seeded draws, binomial intervals, executors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from design.errors import InputError
from design.rig import MODELS_DIR, paper_rig
from design.study.montecarlo import (
    clopper_pearson_interval,
    draw_samples,
    load_tolerances,
    make_tolerance,
    parse_tolerance_flag,
    wilson_interval,
)

RIG = paper_rig("table3")


# ---------------------------------------------------------------- binomial intervals

def test_clopper_pearson_closed_forms_at_zero_and_n():
    # k = 0: upper end solves (1-p)^n = α/2; k = n: lower end solves p^n = α/2 (exact)
    n, a = 10, 0.05
    assert clopper_pearson_interval(0, n, 0.95) == (0.0, pytest.approx(1 - (a / 2) ** (1 / n), rel=1e-12))
    lo, hi = clopper_pearson_interval(n, n, 0.95)
    assert hi == 1.0 and lo == pytest.approx((a / 2) ** (1 / n), rel=1e-12)


@pytest.mark.parametrize("k,n", [(0, 20), (3, 20), (10, 20), (19, 20), (371, 1000)])
def test_wilson_ends_invert_the_score_test(k, n):
    # Wilson's ends are the p with |k/n - p| = z sqrt(p (1-p) / n) (score-test inversion)
    z = norm.ppf(0.975)
    for p in wilson_interval(k, n, 0.95):
        assert abs(k / n - p) == pytest.approx(z * math.sqrt(p * (1 - p) / n), abs=1e-12)


def test_wilson_and_clopper_pearson_coverage_is_as_documented():
    # exact coverage (binomial pmf summed over the k whose interval holds p), n = 60, on a
    # grid of p: Clopper–Pearson's is >= nominal for every p (it is exact/conservative by
    # construction); Wilson's oscillates around nominal with a mean close to it (Brown, Cai
    # & DasGupta 2001, Fig. 4). 0.5 % on the mean: the mean here is 95.25 %.
    from scipy.stats import binom

    n = 60
    ks = np.arange(n + 1)
    W = np.array([wilson_interval(k, n) for k in ks])
    C = np.array([clopper_pearson_interval(k, n) for k in ks])
    ps = np.linspace(0.02, 0.98, 97)
    cov = lambda I, p: binom.pmf(ks, n, p)[(I[:, 0] <= p) & (p <= I[:, 1])].sum()  # noqa: E731
    cw = np.array([cov(W, p) for p in ps])
    cc = np.array([cov(C, p) for p in ps])
    assert cc.min() >= 0.95 - 1e-12
    assert abs(cw.mean() - 0.95) < 0.005


# ---------------------------------------------------------------- tolerance laws

def test_draws_are_reproducible_and_follow_their_laws():
    tols = [make_tolerance(RIG, "stretch", "normal", width=0.02e-3),
            make_tolerance(RIG, "attachment.mass", "uniform", rel_width=0.05)]
    X = draw_samples(tols, 20000, seed=3)
    assert np.array_equal(X, draw_samples(tols, 20000, seed=3))
    assert not np.array_equal(X, draw_samples(tols, 20000, seed=4))
    # sample moments of 20000 draws: std error of the mean 0.7 % of the std; 5 % margins
    assert X[:, 0].mean() == pytest.approx(0.3e-3, abs=0.05 * 0.02e-3)
    assert X[:, 0].std() == pytest.approx(0.02e-3, rel=0.05)
    m = RIG.attachment.mass
    assert X[:, 1].min() >= m * 0.95 and X[:, 1].max() <= m * 1.05
    assert X[:, 1].std() == pytest.approx(0.05 * m / math.sqrt(3), rel=0.05)


def test_tolerance_file_and_flags(tmp_path):
    f = tmp_path / "tol.toml"
    f.write_text('[stretch]\ndistribution = "normal"\nstd = 0.03e-3\n\n'
                 '[attachment.mass]\ndistribution = "uniform"\nrel_half_width = 0.02\n')
    tols = load_tolerances(f, RIG)
    assert [t.param for t in tols] == ["attachment.stretch", "attachment.mass"]
    assert tols[0].width == 0.03e-3 and tols[0].distribution == "normal"
    assert tols[1].width == pytest.approx(0.02 * 0.006, rel=1e-12)
    t = parse_tolerance_flag(RIG, "line_diameter=5%", "uniform")
    assert t.param == "attachment.line_diameter" and t.width == pytest.approx(0.05 * 0.3e-3)
    assert parse_tolerance_flag(RIG, "force=0.1", "normal").width == 0.1


@pytest.mark.parametrize("text,match", [
    ("mass=0.1", "ambiguous"),
    ("damping=1%", "ambiguous"),
    ("tube_length=1%", "geometry"),
    ("stretch", "NAME=WIDTH"),
    ("stretch=abc", "number"),
    ("stretch=-1", "positive"),
])
def test_bad_tolerance_flags_are_one_clear_error(text, match):
    with pytest.raises(InputError, match=match):
        parse_tolerance_flag(RIG, text, "normal")


def test_bad_tolerance_files(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[stretch]\ndistribution = "lognormal"\nstd = 1e-5\n')
    with pytest.raises(InputError, match="distribution"):
        load_tolerances(f, RIG)
    f.write_text('[stretch]\ndistribution = "normal"\nhalf_width = 1e-5\n')
    with pytest.raises(InputError, match="unknown keys"):
        load_tolerances(f, RIG)
    with pytest.raises(InputError, match="once"):
        draw_samples([make_tolerance(RIG, "stretch", "normal", width=1e-5)] * 2, 5, 0)


# ---------------------------------------------------------------- the study, on every executor

from design.study.executors import open_executor  # noqa: E402
from design.study.montecarlo import monte_carlo  # noqa: E402

TOLS = [make_tolerance(RIG, "stretch", "normal", width=0.05e-3),
        make_tolerance(RIG, "attachment.mass", "uniform", rel_width=0.02),
        make_tolerance(RIG, "line_diameter", "normal", rel_width=0.01)]
N = 48


@pytest.fixture(scope="module")
def serial():
    return monte_carlo(RIG, TOLS, N, seed=11, chunk_size=7)


def _same(a, b):
    assert np.array_equal(a.samples, b.samples)
    assert np.array_equal(a.margins, b.margins, equal_nan=True)
    assert (a.n_exist, a.n_invalid, a.ci) == (b.n_exist, b.n_invalid, b.ci)
    assert a.bands_hz == b.bands_hz


def test_same_seed_same_result_on_a_process_pool(serial):
    with open_executor(workers=2) as ex:
        pooled = monte_carlo(RIG, TOLS, N, seed=11, executor=ex, chunk_size=5)
    _same(serial, pooled)
    # another seed draws other samples, and estimates the same probability within the
    # binomial scatter of two estimates of N samples each (4 standard deviations)
    other = monte_carlo(RIG, TOLS, N, seed=12, chunk_size=7)
    assert not np.array_equal(other.samples, serial.samples)
    p = 0.5 * (other.probability + serial.probability)
    assert abs(other.probability - serial.probability) <= 4 * np.sqrt(2 * p * (1 - p) / N) + 1e-12


@pytest.mark.parametrize("processes", [False, True])
def test_same_seed_same_result_on_a_local_dask_cluster(serial, processes):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=processes,
                                  dashboard_address=None) as cluster:
        with open_executor(dask=cluster.scheduler_address) as ex:
            on_dask = monte_carlo(RIG, TOLS, N, seed=11, executor=ex, chunk_size=16)
    _same(serial, on_dask)


def test_probability_agrees_with_the_tolerance_interval():
    # Only Δ toleranced, normal with σ = 0.05 mm: the isola exists for 0 < Δ < Δ_hi (the
    # interval of design.study.tolerance; Δ <= 0 is no valid rig), so
    # P = Φ((Δ_hi - Δ0)/σ) - Φ(-Δ0/σ). The exact P must lie in the 99.9 % Wilson interval
    # of 600 samples (a wrong P by more than ~0.03 would fall outside).
    from design.study.tolerance import tolerance_interval

    sigma = 0.05e-3
    hi = tolerance_interval(RIG, "stretch", points=41).interval[1]
    p_exact = norm.cdf((hi - 0.3e-3) / sigma) - norm.cdf(-0.3e-3 / sigma)
    with open_executor(workers=2) as ex:
        mc = monte_carlo(RIG, [make_tolerance(RIG, "stretch", "normal", width=sigma)], 600,
                         seed=5, executor=ex, confidence=0.999)
    assert mc.ci[0] <= p_exact <= mc.ci[1]
    assert mc.n_invalid == 0  # Δ0 = 6σ: a negative draw is a 1e-9 event


def test_invalid_samples_count_as_no_isola():
    # σ = Δ0: about 16 % of the draws have Δ <= 0 (no valid rig); they have no isola
    mc = monte_carlo(RIG, [make_tolerance(RIG, "stretch", "normal", rel_width=1.0)], 200, seed=2)
    n_neg = int(np.sum(mc.samples[:, 0] <= 0))
    assert mc.n_invalid == n_neg > 0
    assert np.all(np.isnan(mc.margins[mc.samples[:, 0] <= 0]))
    assert mc.n_exist == int(np.sum(mc.margins > 0))
    assert mc.n_exist <= mc.n - mc.n_invalid


def test_cli_monte_carlo(tmp_path, capsys):
    import json

    from design.cli import main

    tol = tmp_path / "tol.toml"
    tol.write_text('[stretch]\ndistribution = "normal"\nstd = 0.05e-3\n')
    out = tmp_path / "mc.json"
    argv = ["tolerance", str(MODELS_DIR / "table3.toml"), "--points", "21", "--monte-carlo", "40",
            "--seed", "3", "--tolerances", str(tol), "--uniform", "attachment.mass=2%",
            "--workers", "1", "--json", str(out)]
    assert main(argv) == 0
    d = json.loads(out.read_text())
    mc = d["monte_carlo"]
    assert mc["n"] == 40 and mc["seed"] == 3 and d["provenance"]["seed"] == 3
    assert mc["ci"][0] <= mc["probability"] <= mc["ci"][1]
    assert [t["param"] for t in mc["tolerances"]] == ["attachment.stretch", "attachment.mass"]
    assert "P(isola exists)" in capsys.readouterr().out
    # the same seed, rerun on a process pool: the same numbers
    out2 = tmp_path / "mc2.json"
    assert main(argv[:-4] + ["--workers", "2", "--json", str(out2)]) == 0
    assert json.loads(out2.read_text())["monte_carlo"] == mc


@pytest.mark.slow
@pytest.mark.drake
def test_verify_runs_the_drake_check_on_every_sample():
    # two samples near the Table 3 rig (Δ within ±1 µm): each gets the quick Drake check
    # (~15 s each), whose verdict for this rig is "verified" (design.study.verify)
    tol = [make_tolerance(RIG, "stretch", "uniform", width=1e-6)]
    with open_executor(workers=2) as ex:
        mc = monte_carlo(RIG, tol, 2, seed=0, verify=True, executor=ex, chunk_size=1)
    assert mc.n_exist == 2
    assert mc.n_verified == 2 and mc.probability_verified == 1.0
    assert mc.ci_verified == wilson_interval(2, 2)


def test_cli_on_dask_gives_the_serial_numbers(tmp_path):
    import json

    from design.cli import main

    distributed = pytest.importorskip("distributed")
    base = ["tolerance", str(MODELS_DIR / "table3.toml"), "--points", "21", "--monte-carlo", "24",
            "--seed", "9", "--normal", "stretch=0.05e-3"]
    a, b = tmp_path / "serial.json", tmp_path / "dask.json"
    assert main(base + ["--workers", "1", "--json", str(a)]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        assert main(base + ["--dask", cluster.scheduler_address, "--json", str(b)]) == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["monte_carlo"] == db["monte_carlo"]
    assert da["interval"] == db["interval"]  # the scan ran on Dask too


def test_quantiles_over_invalid_samples_warn_nothing():
    """Invalid rigs rank below every sample (-inf); a quantile that falls among them, or
    between them and a valid one, is None, without numpy's invalid-value warning on stderr."""
    import warnings

    from design.study.montecarlo import _quantiles

    m = np.array([np.nan] * 3 + [0.1, 0.2, 0.3, 0.4, 0.5] * 4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = _quantiles(m)
    ranked = np.sort(np.where(np.isnan(m), -np.inf, m))
    assert q["p05"] is None  # among the invalid samples (-inf + 0.1 (-inf + inf): NaN)
    assert q["p50"] == float(np.percentile(ranked[3:], 100 * (0.5 * 22 - 3) / 19)) == 0.3
    assert q["p95"] == 0.5
