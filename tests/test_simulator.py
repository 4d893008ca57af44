"""The event-located simulator: event times against closed forms, physics checks, phase errors,
event feedback and translation invariance."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.optimize import brentq

from optcycle.feedback import FeedbackLaw
from optcycle.simulator import PhaseError

from handcalc import ballistic_landing_time, liftoff_time, p_acc, paper_hop


@pytest.fixture(scope="module")
def fixed_record(paper_analysis):
    """The paper's cycle from its (theta, dtheta) fixed point."""
    return paper_analysis.fixed_point.record


# --- event location ----------------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["first", "fixed"])
def test_liftoff_is_root_of_normal_force(which, paper_first_cycle, fixed_record, paper_problem, paper_plate):
    """Paper model: lift-off where N = m (g + Ys'') = 0, whatever the disk's state (1e-9 s)."""
    rec = paper_first_cycle if which == "first" else fixed_record
    t_lo = liftoff_time(paper_problem.object.g, paper_plate.dt2, paper_plate.dy2)
    assert abs(rec.t_liftoff - t_lo) < 1e-9
    assert t_lo == pytest.approx(0.0152, abs=5e-5)             # docs/model.md section 7: 0.0152 s into the hop
    assert paper_plate.dt2 / 2 < t_lo < paper_plate.dt2


@pytest.mark.parametrize("which", ["first", "fixed"])
def test_landing_is_closed_form_ballistic(which, paper_first_cycle, fixed_record, paper_problem, paper_plate):
    """Paper model: landing when the ballistic centre is back at y1 + r (1e-9 s); dt3 from both times."""
    rec = paper_first_cycle if which == "first" else fixed_record
    p, g = paper_plate, paper_problem.object.g
    t_lo = liftoff_time(g, p.dt2, p.dy2)
    t_fl = ballistic_landing_time(g, t_lo, p.dt2, p.dy2)
    assert abs(rec.t_flight - t_fl) < 1e-9
    assert t_fl == pytest.approx(0.639, abs=5e-4)              # docs/model.md section 7: a flight of about 0.639 s
    assert rec.dt3 == pytest.approx(t_lo + t_fl - p.dt2, abs=1e-9)
    assert rec.dt3 > 0


# --- physics checks reported -------------------------------------------------------------------------

def _slip_window_by_hand(rec, problem, p) -> float:
    """Integrate the article's Eqs. 7 and 18 by hand and locate mu N = |f| before lift-off."""
    obj = problem.object
    m, r, g, mu = obj.m, obj.r, obj.g, obj.mu
    hop, t_lo, hop_thdd = paper_hop(rec.s0[:2], obj, p)

    def margin(t):                      # mu N - |f|, N = m (g + Ys''), f = m (Xs'' + r theta'')
        th = hop.sol(t)[0]
        return mu * m * (g + p_acc(t, p.dt2, p.dy2)) - abs(m * (p_acc(t, p.dt2, p.dx2) + r * hop_thdd(t, th)))

    ts = np.linspace(0, t_lo, 20001)
    h = np.array([margin(t) for t in ts[:-1]] + [-1.0])        # N = 0 exactly at lift-off, f != 0
    i = np.nonzero(h >= 0)[0][-1]
    return t_lo - brentq(margin, ts[i], ts[i + 1], xtol=1e-15)


def test_slip_flagged_with_window_of_tens_of_microseconds(fixed_record, paper_problem, paper_plate):
    """mu = 0.8: the paper's cycle slips; the slip window before lift-off matches a hand computation."""
    rec = fixed_record
    assert paper_problem.object.mu == 0.8
    assert rec.max_friction_ratio > 0.8
    assert [c.name for c in rec.checks if not c.ok] == ["friction", "landing"] or \
        [c.name for c in rec.checks if not c.ok] == ["friction"], rec.violations
    assert any(v.startswith("max |f|/N") and "(object.mu)" in v for v in rec.violations), rec.violations
    assert 1e-6 < rec.slip_window_s < 1e-4
    assert rec.slip_window_s == pytest.approx(_slip_window_by_hand(rec, paper_problem, paper_plate), abs=1e-9)


def test_contact_and_clearance_checks(fixed_record, paper_problem):
    """N >= 0 in contact, the disk stays above the plate in flight; no false re-contact at lift-off."""
    rec = fixed_record
    assert rec.min_normal_force >= 0
    assert rec.min_clearance >= 0
    assert {c.name: c.ok for c in rec.checks if c.name in ("clearance", "liftoff_gap_accel", "normal_force")} == \
        {"clearance": True, "liftoff_gap_accel": True, "normal_force": True}
    # paper model: at lift-off the plate decelerates at exactly g, like the ballistic centre
    assert abs(rec.liftoff_gap_accel) < 1e-9 * paper_problem.object.g
    assert rec.apex == pytest.approx(0.51, abs=0.01)            # docs/model.md section 7: about 0.5 m


# --- phase errors ------------------------------------------------------------------------------------

def test_gentle_hop_stops_the_run(paper_sim, paper_plate):
    """A hop that never decelerates faster than g cannot lift off: the run stops and says why."""
    gentle = paper_plate.replace(dy2=1e-4)                      # peak 5.77 dy2/dt2^2 = 0.64 m/s^2 < g
    with pytest.raises(PhaseError, match="hop"):
        paper_sim.cycle_map([0.0, 0.0, 0.0], gentle)
    run = paper_sim.run([0.0, 0.0, 0.0], gentle, cycles=3)
    assert run.records == []
    assert run.stopped is not None
    assert run.stopped.startswith("cycle 1: hop")
    assert "lift-off" in run.stopped


# --- event feedback ----------------------------------------------------------------------------------

def test_zero_gain_feedback_is_open_loop(paper_sim, paper_plate, paper_analysis):
    """FeedbackLaw with K = 0 reproduces the open-loop run exactly."""
    s0 = paper_analysis.fixed_point.s + [2e-3, 0.0, 0.0]       # the cycle is unstable: stay near s*
    law = FeedbackLaw(("dx1", "dx2"), np.zeros((2, 3)), np.array([0.05, 0.2, 0.0]), paper_plate)
    open_loop = paper_sim.run(s0, paper_plate, cycles=2)
    closed = paper_sim.run(s0, paper_plate, cycles=2, feedback=law)
    assert open_loop.stopped is None and closed.stopped is None
    np.testing.assert_array_equal(closed.states, open_loop.states)


def test_feedback_law_corrects_named_parameters(paper_plate):
    """p_k = p* + K (s_k - s*) on the named parameters only."""
    K = np.array([[0.1, 0.01, -0.5], [0.02, 0.0, 0.3]])
    s_star = np.array([0.05, 0.2, 0.1])
    law = FeedbackLaw(("dx1", "dy2"), K, s_star, paper_plate)
    s = s_star + np.array([0.01, -0.2, 0.004])
    pk = law.plate(s)
    # by hand: dx1 += 0.1 * 0.01 + 0.01 * (-0.2) - 0.5 * 0.004 = -0.003, dy2 += 0.02 * 0.01 + 0.3 * 0.004 = 0.0014
    assert pk.dx1 == pytest.approx(paper_plate.dx1 - 0.003, abs=1e-15)
    assert pk.dy2 == pytest.approx(paper_plate.dy2 + 0.0014, abs=1e-15)
    for name in ("dt1", "dt2", "dx2", "alpha"):
        assert getattr(pk, name) == getattr(paper_plate, name)
    assert law.plate(s_star) == paper_plate


# --- translation invariance --------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["paper", "rigid"])
def test_translation_invariance(model, paper_sim, rigid_sim, rigid_analysis, paper_plate):
    """A flat featureless plate: shifting X by dX shifts the next cycle's X by dX, nothing else (1e-12)."""
    sim = paper_sim if model == "paper" else rigid_sim
    s0 = np.array([0.03, 0.1, 0.0]) if model == "paper" else rigid_analysis.fixed_point.s.copy()
    a = sim.cycle_map(s0, paper_plate)
    for dX in (0.37, -1.25):
        b = sim.cycle_map(s0 + [0.0, 0.0, dX], paper_plate)
        assert abs((b.s1[2] - b.s0[2]) - (a.s1[2] - a.s0[2])) < 1e-12
        np.testing.assert_allclose(b.s1[:2], a.s1[:2], rtol=0, atol=1e-12)
        assert b.t_liftoff == pytest.approx(a.t_liftoff, abs=1e-12)
        assert b.t_flight == pytest.approx(a.t_flight, abs=1e-12)
