"""Fixed points, monodromy (AD vs finite differences), multipliers and the structural facts of
docs/model.md section 5: the neutral position mode and det M = cos^2(theta*) in the paper model,
event-time sensitivities (saltation) in the rigid model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from optcycle.analysis import analyze, multipliers
from optcycle.cycle import Cycle

from handcalc import roll_friction_ratio_upright


def _split(mults: np.ndarray) -> tuple[complex, np.ndarray]:
    """The position multiplier (the one closest to 1) and the two (theta, dtheta) ones."""
    i = int(np.argmin(np.abs(mults - 1)))
    return mults[i], np.delete(mults, i)


# --- the paper's own plate motion ----------------------------------------------------------------

def test_paper_fixed_point(paper_analysis):
    """docs/model.md section 7: theta* = 4.89 deg, a real fixed point of the simulator's map."""
    fp = paper_analysis.fixed_point
    assert math.degrees(fp.s[0]) == pytest.approx(4.89, abs=0.01)
    assert fp.residual < 1e-10
    np.testing.assert_allclose(fp.record.s1[:2], fp.s[:2], rtol=0, atol=1e-10)


def test_paper_multipliers(paper_analysis):
    """Multipliers near -14.4 and -0.069 (unstable), and the neutral position mode."""
    pos, (big, small) = _split(paper_analysis.multipliers)
    assert abs(big.imag) < 1e-12 and abs(small.imag) < 1e-12
    assert big.real == pytest.approx(-14.4, rel=0.01)
    assert small.real == pytest.approx(-0.069, rel=0.01)
    assert pos == pytest.approx(1.0, abs=1e-9)


def test_paper_drift(paper_analysis):
    """A (theta, dtheta) fixed point is not a periodic orbit: X drifts about 0.23 m per cycle."""
    assert paper_analysis.fixed_point.drift == pytest.approx(0.23, abs=0.01)


def test_paper_ad_matches_fd(paper_analysis):
    """CasADi's monodromy (with event times) agrees with central differences of the simulator."""
    a = paper_analysis
    assert a.agreement < 1e-5
    assert np.linalg.norm(a.M_ad - a.M_fd) / np.linalg.norm(a.M_fd) < 1e-5
    np.testing.assert_allclose(np.sort_complex(a.multipliers), np.sort_complex(a.fd_multipliers), rtol=1e-5)


def test_position_mode_is_neutral(paper_analysis):
    """Translation invariance: dX_{k+1}/dX_k = 1 and X does not feed back into (theta, dtheta)."""
    for M in (paper_analysis.M_ad, paper_analysis.M_fd):
        np.testing.assert_allclose(M[:, 2], [0.0, 0.0, 1.0], rtol=0, atol=1e-9)


def test_paper_det_is_cos_squared(paper_analysis):
    """Area preservation + Eq. 37: det of the (theta, dtheta) block = cos^2(theta*); rho >= |cos theta*|."""
    a = paper_analysis
    c2 = math.cos(a.fixed_point.s[0]) ** 2
    assert np.linalg.det(a.M_ad[:2, :2]) == pytest.approx(c2, abs=1e-8)
    assert np.linalg.det(a.M_fd[:2, :2]) == pytest.approx(c2, abs=1e-6)
    assert a.det_bound == pytest.approx(math.sqrt(c2), abs=1e-8)
    _, modes = _split(a.multipliers)
    assert np.max(np.abs(modes)) >= math.sqrt(c2)


def test_paper_event_times_do_not_depend_on_state(paper_analysis):
    """Paper model: N = m (g + Ys'') and a ballistic centre: no saltation, d tau/ds = 0 (1e-12)."""
    assert paper_analysis.dtau_ds.shape[1] == 3
    assert np.max(np.abs(paper_analysis.dtau_ds)) < 1e-12


def test_roll_friction_ratio_closed_form(paper_analysis, paper_problem, paper_plate):
    """The roll's peak |f|/N vs the upright closed form (1 - r (r - rc)/(I/m + r^2)) 5.77 dx1/dt1^2 / g (3 %)."""
    obj, p = paper_problem.object, paper_plate
    expected = roll_friction_ratio_upright(obj.m, obj.r, obj.rc, obj.inertia, obj.g, p.dt1, p.dx1)
    got = paper_analysis.fixed_point.record.roll_friction_ratio
    assert got == pytest.approx(expected, rel=0.03)
    assert got > obj.mu                       # the article's roll slips on a mu = 0.8 plate


# --- other open-loop fixed points of the paper model ---------------------------------------------------

OTHER_PLATES = [
    pytest.param({"dx1": 0.02, "dt1": 0.12}, (0.032, 0.14, 0.0), id="dx1=0.02,dt1=0.12"),
    pytest.param({"dx1": -0.03}, (-0.229, -0.31, 0.0), id="dx1=-0.03"),
]


@pytest.mark.parametrize("changes, guess", OTHER_PLATES)
def test_det_identity_at_other_fixed_points(changes, guess, paper_problem):
    """det M(theta, dtheta) = cos^2(theta*) whatever the plate does (open loop, paper model)."""
    plate = paper_problem.plate.model_dump() | changes
    a = analyze(paper_problem.with_changes(plate=plate), guess=guess)
    th = a.fixed_point.s[0]
    assert a.fixed_point.residual < 1e-10
    assert abs(math.degrees(th) - 4.89) > 1.0                    # really another fixed point
    assert a.agreement < 1e-5
    assert np.linalg.det(a.M_ad[:2, :2]) == pytest.approx(math.cos(th) ** 2, abs=1e-8)
    assert _split(a.multipliers)[0] == pytest.approx(1.0, abs=1e-9)


# --- saltation on the rigid model ---------------------------------------------------------------------

def frozen_time_map(cycle: Cycle, s, p, t_lo: float, t_fl: float) -> np.ndarray:
    """The cycle map with lift-off and landing times held fixed (no event location)."""
    def contact(segment, q0, T):
        pv = p.vector()
        return solve_ivp(lambda t, q: np.asarray(cycle.ode[segment](q, t, pv)).ravel(), (0, T), q0,
                         method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
    q_lo = contact("hop", contact("roll", np.asarray(s[:2], float), p["dt1"]), t_lo)
    y_lo = np.asarray(cycle.liftoff_state(s, q_lo, t_lo, p)).ravel()
    y_land = solve_ivp(lambda t, y: np.asarray(cycle.flight(y)).ravel(), (0, t_fl), y_lo,
                       method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
    return np.asarray(cycle.section_after(y_land)).ravel()


def frozen_time_jacobian(cycle: Cycle, a) -> np.ndarray:
    rec, s = a.fixed_point.record, a.fixed_point.s
    steps = np.array([1e-6, 1e-5, 1e-5])
    M = np.zeros((3, 3))
    for j in range(3):
        e = np.eye(3)[j] * steps[j]
        hi = frozen_time_map(cycle, s + e, a.plate, rec.t_liftoff, rec.t_flight)
        lo = frozen_time_map(cycle, s - e, a.plate, rec.t_liftoff, rec.t_flight)
        M[:, j] = (hi - lo) / (2 * steps[j])
    return M


def _max_rel(A, B):
    return float(np.max(np.abs(A - B)[:, :2] / np.abs(B)[:, :2]))


def test_rigid_fixed_point_and_ad_fd_agreement(rigid_analysis):
    """Rigid model at the shipped plate motion: a fixed point, and AD agrees with FD to 1e-5."""
    a = rigid_analysis
    assert a.model == "rigid"
    assert a.fixed_point.residual < 1e-10
    assert a.agreement < 1e-5
    assert _split(a.multipliers)[0] == pytest.approx(1.0, abs=1e-9)


def test_rigid_event_times_depend_on_state(rigid_analysis):
    """Rigid model: N depends on (theta, dtheta) and C is not ballistic, so d tau/ds != 0."""
    assert np.max(np.abs(rigid_analysis.dtau_ds)) > 1e-6
    assert np.max(np.abs(rigid_analysis.dtau_ds[-1])) > 1e-6    # the landing time (last event) moves


def test_rigid_saltation_is_needed(rigid_analysis, rigid_cycle):
    """Freezing the event times changes the rigid Jacobian beyond FD noise; AD with saltation does not."""
    a = rigid_analysis
    M_frozen = frozen_time_jacobian(rigid_cycle, a)
    err_frozen, err_ad = _max_rel(M_frozen, a.M_fd), _max_rel(a.M_ad, a.M_fd)
    assert err_ad < 1e-6
    assert err_frozen > 1e-6
    assert err_frozen > 30 * err_ad


def test_paper_frozen_times_change_nothing(paper_analysis, paper_cycle):
    """Paper model: event times do not move with the state, so the frozen-time Jacobian is the Jacobian."""
    a = paper_analysis
    assert _max_rel(frozen_time_jacobian(paper_cycle, a), a.M_fd) < 1e-6


def test_multipliers_sorted_by_modulus():
    """``multipliers`` lists eigenvalues by decreasing modulus."""
    M = np.diag([0.5, -3.0, 1.0])
    np.testing.assert_array_equal(multipliers(M), [-3.0, 1.0, 0.5])
