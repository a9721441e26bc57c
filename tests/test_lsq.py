"""The least-squares machinery of the fits (design.study.lsq) on objectives with known answers.

A stepped-sine fit's cost steps where a predicted jump crosses a measured frequency; the
toy objective here has one such step, placed so that the smooth part's minimum lies beyond
it, as the sweep fits' often does. Its profiles are known in closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from design.study.lsq import Solver, intervals

T95 = 1.959963984540054 ** 2  # Δχ² of a 95 % interval with a known variance


class WalledValley:
    """Residuals ((a - 1)/0.1, (a - b)/0.1) plus 10 where b > a - 0.05: the smooth minimum
    (1, 1) is beyond the step, so the fit x̂ = (1, 0.95) lies against it.

    Profiles (Δχ² over the other refitted): for a, b = a - 0.05 and Δχ² = ((a - 1)/0.1)², ends
    1 ∓ 0.1 √3.84; for b, above x̂ Δχ² = ((b - 0.95)/0.1)², below it a = (1 + b)/2 once
    b ≤ 0.9 and Δχ² = (1 - b)²/0.02 - 0.25, so the lower end is 1 - √(0.02 (3.84 + 0.25)).
    """

    w = np.ones(3)

    def residuals(self, x):
        a, b = x
        return np.array([(a - 1) / 0.1, (a - b) / 0.1, 10.0 if b > a - 0.05 else 0.0])

    def used(self, x):
        return np.ones(3, bool)


def test_a_profile_against_a_step_refits_the_others_off_the_plateau():
    """From x̂ = (1, 0.95), moving a down puts b = 0.95 beyond the step (Δχ² + 100, a plateau
    where the gradient is zero): a refit from there stayed and the interval of a shrank to
    [0.890, 1.000]; the scan of b around its linear prediction finds the valley again."""
    sol = Solver(WalledValley(), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0, loss="linear")
    x_hat = np.array([1.0, 0.95])  # the constrained minimum, on the step's edge
    jac = np.array([[10.0, 0.0], [10.0, -10.0], [0.0, 0.0]])  # of the smooth part
    iv = intervals(sol, x_hat, jac, profile=True, s2=1.0)
    h = 0.1 * math.sqrt(T95)
    (alo, ahi), (blo, bhi) = iv["profile"]
    # the ends are refined to 3 % of their distance from x̂
    assert alo == pytest.approx(1 - h, abs=0.03 * h) and ahi == pytest.approx(1 + h, abs=0.03 * h)
    assert bhi == pytest.approx(0.95 + h, abs=0.03 * h)
    want = 1 - math.sqrt(0.02 * (T95 + 0.25))
    assert blo == pytest.approx(want, abs=0.03 * (0.95 - want))


def test_a_scan_of_the_others_spreads_round_its_centre_within_the_box():
    sol = Solver(WalledValley(), lb=[0.0, 0.0, -1.0], ub=[2.0, 2.0, 1.0], f_scale=1.0,
                 loss="linear")
    pts = np.array(sol.scan_free([1.0, 1.9, 0.0], [1], np.array([0.4]), n=4))
    assert pts[:, 0].tolist() == [1.0] * 4 and pts[:, 2].tolist() == [0.0] * 4
    assert pts[:, 1] == pytest.approx([1.5625, 1.6875, 1.8125, 1.9375])  # cell centres in [1.5, 2]
    many = np.array(sol.scan_free([1.0, 1.0, 0.0], [1, 2], np.array([0.5, np.inf]), n=12))
    assert len(many) == 16 and np.all(many[:, 0] == 1.0)
    assert np.all((0.5 <= many[:, 1]) & (many[:, 1] <= 1.5))
    assert np.all((-1.0 <= many[:, 2]) & (many[:, 2] <= 1.0))  # an unseen input: its whole box


class CliffedValley(WalledValley):
    """WalledValley whose step (of height ``H`` in Δχ²) also stands where a < 0.85: the
    lower end of a's interval is the cliff."""

    def __init__(self, H):
        self.H = H

    def residuals(self, x):
        a, b = x
        return np.array([(a - 1) / 0.1, (a - b) / 0.1,
                         math.sqrt(self.H) if (b > a - 0.05 or a < 0.85) else 0.0])


@pytest.mark.parametrize("H", [100.0, 1000.0])
def test_a_cliff_ends_the_interval_where_it_stands_whatever_the_steps_height(H):
    """Bisecting on the cliff meets plateaus of one height on both sides of the true end; a
    memory of the plateau levels whose scan failed (the first version) skipped the scans
    inside and put the end at 0.865 (H = 100) or 0.902 (H = 1000)."""
    sol = Solver(CliffedValley(H), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0, loss="linear")
    jac = np.array([[10.0, 0.0], [10.0, -10.0], [0.0, 0.0]])
    lo = intervals(sol, np.array([1.0, 0.95]), jac, profile=True, s2=1.0)["profile"][0][0]
    assert lo == pytest.approx(0.85, abs=0.03 * 0.15)


def test_a_component_the_jacobian_does_not_see_is_scanned_over_its_whole_box():
    """A zero Jacobian column: pinv gives it a zero variance, which made a scan of zero
    width (every point the centre) and a lower end of a at 0.930 against 0.804."""
    sol = Solver(WalledValley(), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0, loss="linear")
    from design.study.lsq import _profile_end

    cov = np.array([[0.005, 0.0], [0.0, 0.0]])
    x_hat = np.array([1.0, 0.95])
    lo = _profile_end(sol, x_hat, 0, -1, 1.0, sol.cost(x_hat), T95, cov)
    h = 0.1 * math.sqrt(T95)
    assert lo == pytest.approx(1 - h, abs=0.03 * h)
    pts = np.array(sol.scan_free([1.0, 3.0], [1], np.array([0.4]), n=4))
    assert np.all((1.6 <= pts[:, 1]) & (pts[:, 1] <= 2.0))  # a centre beyond the box is clipped


class ThreeWalled(WalledValley):
    """WalledValley with a third parameter c tied to a by the residual (c - a)/0.2; x̂ =
    (1, 0.95, 1). Profiles: a ∈ 1 ∓ 0.196 and b's upper end 0.95 + 0.196, as with two;
    c's upper end 1.438 (a = b + 0.05 follows c along the step)."""

    w = np.ones(4)

    def residuals(self, x):
        a, b, c = x
        return np.append(super().residuals((a, b)), (c - a) / 0.2)


def test_with_three_parameters_a_refit_held_at_a_step_is_continued_one_at_a_time():
    """With two others refitted, one held at the step's edge stopped the other: a's lower
    end came out at 0.902 and b's upper at 1.027 (against 0.804 and 1.146). One-component
    refits, then a joint one, free it. c's lower end, where a and b must move together along
    the step, came out at 0.608 against 0.562 until the refits could start from the
    others' linear prediction x̂_j + (C_ji / C_ii) d, which moves them together (0.5628)."""
    sol = Solver(ThreeWalled(), lb=[0.0] * 3, ub=[2.0] * 3, f_scale=1.0, loss="linear")
    jac = np.array([[10.0, 0, 0], [10, -10, 0], [0, 0, 0], [-5, 0, 5]])
    (alo, ahi), (_, bhi), (clo, chi) = intervals(sol, np.array([1.0, 0.95, 1.0]), jac,
                                                 profile=True, s2=1.0)["profile"]
    h = 0.1 * math.sqrt(T95)
    assert alo == pytest.approx(1 - h, abs=0.03 * h) and ahi == pytest.approx(1 + h, abs=0.03 * h)
    assert bhi == pytest.approx(0.95 + h, abs=0.03 * h)
    assert chi == pytest.approx(1.438, abs=0.03 * 0.438)
    assert clo == pytest.approx(0.562, abs=0.03 * 0.438)


class MovingSlot:
    """Residuals ((a - 1)/0.1, (b - 1.1)/10) plus 10 outside the slot |b - s(a)| ≤ ``half``,
    s(a) = 1 + ``rate`` (a - 1): the valley of b moves with a, and the Jacobian (of the
    smooth part) does not see it (its prediction keeps b where it was); x̂ = (1, 1 + half),
    at the slot's upper edge (just inside it). The profile of a is ((a - 1)/0.1)² (to 0.005): its ends are
    1 ∓ 0.1 √3.84."""

    w = np.ones(3)

    def __init__(self, rate, half):
        self.rate, self.half = rate, half

    def residuals(self, x):
        a, b = x
        return np.array([(a - 1) / 0.1, (b - 1.1) / 10,
                         10.0 if abs(b - (1 + self.rate * (a - 1))) > self.half else 0.0])

    def used(self, x):
        return np.ones(3, bool)


@pytest.mark.parametrize("rate, half", [(3.0, 0.02), (0.8, 0.005)])
def test_a_valley_that_moves_with_the_profiled_input_is_followed(rate, half):
    """A refit of b from the last inside point lands beyond a slot 0.01 wide, and neither the
    linear prediction nor a scan over b's box finds it: the ends were [1.000, 1.019] (rate
    0.8). Now a plateau point is tried again from nearer inside points, from the secant of
    the last two inside points' b and from the scans near the last one. Left: at rate 1.5
    the upper end comes out at 1.105 of 1.196 (a slot half a percent of the box wide, faster
    than the scans' offsets resolve)."""
    sol = Solver(MovingSlot(rate, half), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0,
                 loss="linear")
    jac = np.array([[10.0, 0.0], [0.0, 0.1], [0.0, 0.0]])
    x_hat = np.array([1.0, 1.0 + half * (1 - 1e-9)])  # inside the slot despite rounding
    assert sol.cost(x_hat) < 1
    iv = intervals(sol, x_hat, jac, profile=True, s2=1.0)
    h = 0.1 * math.sqrt(T95)
    alo, ahi = iv["profile"][0]
    assert iv["restarts"] == 0
    assert alo == pytest.approx(1 - h, abs=0.03 * h) and ahi == pytest.approx(1 + h, abs=0.03 * h)


class AxisStep(WalledValley):
    """Residuals ((a - 1)/0.1, (a - b)/0.1) plus 10 where b > 0.95: the smooth minimum (1, 1) is
    beyond a step parallel to a; the constrained minimum is (0.975, 0.95), cost 0.0625."""

    def residuals(self, x):
        a, b = x
        return np.array([(a - 1) / 0.1, (a - b) / 0.1, 10.0 if b > 0.95 else 0.0])


JAC = np.array([[10.0, 0.0], [10.0, -10.0], [0.0, 0.0]])  # of the smooth part


def test_a_fit_that_stopped_just_across_a_step_is_polished_back():
    """From (1, 0.955), 0.005 beyond the step, a local fit goes to the smooth minimum (1, 1)
    on the plateau (Δχ² + 100) and stays: its gradient does not see the step. The polish's
    scans near the point find the valley, and its refit ends at the constrained minimum."""
    sol = Solver(AxisStep(), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0, loss="linear")
    x0, c0, _ = sol.local(np.array([1.0, 0.955]))
    assert x0 == pytest.approx([1.0, 1.0], abs=1e-6) and c0 == pytest.approx(50.0)
    x, _, moves = sol.polish(x0, JAC, s2=1.0)
    assert moves >= 1 and x == pytest.approx([0.975, 0.95], abs=0.005)
    assert sol.cost(x) == pytest.approx(0.0625, abs=0.005)
    assert sol.polish(x, JAC, s2=1.0)[2] == 0  # at the minimum: no move


def test_a_profile_below_the_fit_starts_the_intervals_again_from_there():
    """Given an x̂ just beyond the step, on the plateau, the profile's refits find costs 100
    below it in Δχ²: the intervals are those of the true minimum, with out["x"] that minimum
    and one restart. (Left: a minimum along a step whose edge runs diagonally, e.g.
    WalledValley's, from a point on that edge: neither a local fit nor the polish, which
    moves one input at a time, slides along it.)"""
    sol = Solver(AxisStep(), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0, loss="linear")
    seen = []  # the caller's hook for the state that follows the fit
    good = intervals(sol, np.array([0.975, 0.95]), JAC, profile=True, s2=1.0,
                     moved=lambda y: seen.append(y) or y)
    assert not seen
    bad = intervals(sol, np.array([1.0, 0.96]), JAC, profile=True, s2=1.0,
                    moved=lambda y: seen.append(y) or y)
    assert good["restarts"] == 0 and bad["restarts"] == 1
    assert len(seen) == 1 and seen[0] == pytest.approx(bad["x"])
    assert bad["x"] == pytest.approx([0.975, 0.95], abs=0.005)
    for (a0, a1), (b0, b1) in zip(good["profile"], bad["profile"]):
        assert b0 == pytest.approx(a0, rel=0.01) and b1 == pytest.approx(a1, rel=0.01)


def test_the_intervals_jacobian_takes_the_side_that_does_not_cross_a_step():
    """At (1, 0.95) the step (b > a - 0.05) is 1e-6 above b: the forward difference in b
    crosses it (10/1e-6), the backward one does not; a box narrower than the difference step
    uses its farther bound."""
    sol = Solver(WalledValley(), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0, loss="linear")
    J = sol.jacobian(np.array([1.0, 0.95]))
    assert J == pytest.approx(np.array([[10.0, 0.0], [10.0, -10.0], [0.0, 0.0]]), abs=1e-4)
    narrow = Solver(WalledValley(), lb=[0.0, 0.9], ub=[2.0, 0.9 + 1e-7], f_scale=1.0,
                    loss="linear")
    assert narrow.jacobian(np.array([1.0, 0.9 + 5e-8]))[:2] == pytest.approx(J[:2], abs=1e-4)


def test_an_end_at_the_estimate_stops_early_and_is_named():
    """A cliff at x̂ itself (a < 1): every point below is outside, the bisection toward x̂
    stops at 1/64 of the first step instead of spending its whole budget, and the end is
    listed in ``at_estimate`` with a note."""
    from design.study.lsq import at_estimate_notes

    sol = Solver(CliffedValley(100.0), lb=[0.0, 0.0], ub=[2.0, 2.0], f_scale=1.0,
                 loss="linear")
    sol.obj.residuals = lambda x, f=sol.obj.residuals: f(x) + np.array(
        [0.0, 0.0, 10.0 * (x[0] < 1.0 - 1e-12)])
    iv = intervals(sol, np.array([1.0, 0.95]), JAC, profile=True, s2=1.0)
    lo, hi = iv["profile"][0]
    h = 0.1 * math.sqrt(T95)
    assert abs(lo - 1.0) < 0.02 * h and hi == pytest.approx(1 + h, abs=0.03 * h)
    assert (0, "below") in iv["at_estimate"] and (0, "above") not in iv["at_estimate"]
    assert "rises past the threshold at once below" in at_estimate_notes(iv, ["a", "b"])[0]
