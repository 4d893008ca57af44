"""The compiled DOP853 (optcycle.integrate): its tableau, analytic cases, events, dense output and work cap,
and, on the shipped problem's cycles, agreement with scipy's solve_ivp(method="DOP853") at the same tolerances."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp as scipy_solve_ivp

from optcycle import integrate, simulator
from optcycle.cycle import Cycle
from optcycle.integrate import DOP853, WorkLimit
from optcycle.result import load_result
from optcycle.rk8 import A, B, C
from optcycle.simulator import PhaseError, Simulator

from handcalc import liftoff_time

RESULT = Path(__file__).resolve().parents[1] / "results" / "paper" / "cycle.json"
TOL = dict(rtol=1e-12, atol=1e-13)


def _fields(rhs, guard=None, n=2, n_p=1):
    """CasADi functions ``f(t, y, p)`` (and ``g(t, y, p)``) from Python expressions."""
    t, y, p = ca.SX.sym("t"), ca.SX.sym("y", n), ca.SX.sym("p", n_p)
    f = ca.Function("f", [t, y, p], [ca.vertcat(*rhs(t, y, p))])
    g = ca.Function("g", [t, y, p], [ca.vertcat(*guard(t, y, p))]) if guard else None
    return f, g


@pytest.fixture(scope="module")
def oscillator():
    """y'' = -w^2 y, guard y (w = p)."""
    return DOP853(*_fields(lambda t, y, p: (y[1], -p[0] ** 2 * y[0]), lambda t, y, p: (y[0],)))


@pytest.fixture(scope="module")
def ballistic():
    """A thrown ball: height y0, velocity y1, y'' = -g (p = g), guard the height. Its solution is a
    quadratic, which the 8th-order steps and the 7th-order dense output reproduce to rounding."""
    return DOP853(*_fields(lambda t, y, p: (y[1], -p[0]), lambda t, y, p: (y[0],)))


# --- the tableau -------------------------------------------------------------------------------------

def test_tableau_is_scipys_dop853():
    """The numbers written into optcycle.integrate and optcycle.rk8 are scipy's (Hairer's DOP853), bit for bit."""
    coef = pytest.importorskip("scipy.integrate._ivp.dop853_coefficients")    # a test-time check only
    full = np.zeros((16, 16))
    for i, row in enumerate(list(A) + [dict(enumerate(B))] + list(integrate.A_EXTRA)):
        for j, v in row.items():
            full[i, j] = v
    np.testing.assert_array_equal(full, coef.A)
    np.testing.assert_array_equal(np.r_[C, 1.0, integrate.C_EXTRA], coef.C)
    for mine, theirs in ((integrate.E5, coef.E5), (integrate.E3, coef.E3)):
        np.testing.assert_array_equal([mine.get(j, 0.0) for j in range(13)], theirs)
    np.testing.assert_array_equal([[d.get(j, 0.0) for j in range(16)] for d in integrate.D], coef.D)


# --- analytic cases ----------------------------------------------------------------------------------

@pytest.mark.parametrize("lam", [-1.0, 1.0, -20.0])
def test_exponential(lam):
    """y' = lam y at rtol 1e-12: the end value and the dense output relative to exp(lam t) within 1e-11,
    and the same as scipy's to 1e-13."""
    I = DOP853(*_fields(lambda t, y, p: (p[0] * y[0],), n=1))
    T = 5.0 if lam > -10 else 1.0
    tol = dict(rtol=1e-12, atol=1e-300)                  # relative control throughout the decay
    sol = I.solve(0.0, T, [1.0], [lam], **tol)
    assert sol.success and sol.status == 0 and sol.t[-1] == T
    assert sol.y[0, -1] == pytest.approx(math.exp(lam * T), rel=1e-11)
    ts = np.linspace(0.0, T, 777)
    np.testing.assert_allclose(sol.sol(ts)[0], np.exp(lam * ts), rtol=1e-11, atol=1e-13)
    ref = scipy_solve_ivp(lambda t, y: lam * y, (0.0, T), [1.0], method="DOP853", dense_output=True, **tol)
    assert sol.y[0, -1] == pytest.approx(ref.y[0, -1], rel=1e-13)
    np.testing.assert_allclose(sol.sol(ts), ref.sol(ts), rtol=1e-13, atol=1e-15)
    assert len(sol.t) == len(ref.t)                       # the same step sequence


def test_harmonic_oscillator(oscillator):
    """Ten periods at rtol 1e-12: within 1e-11 of (cos wt, -sin wt), also between steps; scipy's to 1e-13."""
    w, T = 2.0, 10 * math.pi
    sol = oscillator.solve(0.0, T, [1.0, 0.0], [w], events=False, **TOL)
    assert sol.success
    unit = np.array([[1.0], [1.0 / w]])                   # (y, y'/w): both of amplitude 1
    np.testing.assert_allclose(sol.y[:, -1:] * unit, [[math.cos(w * T)], [-math.sin(w * T)]], rtol=0, atol=1e-11)
    ts = np.linspace(0.0, T, 1001)
    np.testing.assert_allclose(sol.sol(ts) * unit, [np.cos(w * ts), -np.sin(w * ts)], rtol=0, atol=1e-11)
    ref = scipy_solve_ivp(lambda t, y: [y[1], -w * w * y[0]], (0.0, T), [1.0, 0.0], method="DOP853",
                          dense_output=True, **TOL)
    np.testing.assert_allclose(sol.sol(ts), ref.sol(ts), rtol=0, atol=1e-13)
    assert abs(len(sol.t) - len(ref.t)) <= 2              # the same control (step sizes differ by the rounding
                                                          # of the error estimate, a difference of nearly equal sums)


def test_event_on_exact_root(ballistic):
    """The landing of a thrown ball, a quadratic the method reproduces exactly: located to 1e-14 s."""
    g, h0, v0 = 9.81, 0.7, 3.1
    sol = ballistic.solve(0.0, 10.0, [h0, v0], [g], **TOL)
    t_star = (v0 + math.sqrt(v0 ** 2 + 2 * g * h0)) / g
    assert sol.status == 1 and sol.message == "A termination event occurred."
    assert sol.t_events[0].shape == (1,) and abs(sol.t_events[0][0] - t_star) < 1e-14
    assert sol.t[-1] == sol.t_events[0][0]
    np.testing.assert_allclose(sol.y_events[0][0], [0.0, v0 - g * t_star], rtol=0, atol=1e-13)
    np.testing.assert_array_equal(sol.y[:, -1], sol.y_events[0][0])


def test_event_on_known_root(oscillator):
    """cos t falls through zero at pi/2 (1e-13 s at rtol 1e-12); the upward crossing of sin t at t0 is
    ignored, its downward one at pi ends the solve; both as scipy's direction=-1, terminal=True, and where
    scipy puts them (the root polished to rounding; the rest is the solution's own error, 1e-12 relative)."""
    def event(t, y):
        return y[0]
    event.terminal, event.direction = True, -1
    for y0, root in (([1.0, 0.0], math.pi / 2), ([0.0, 1.0], math.pi)):    # g = cos t; g = sin t, rising at t0
        sol = oscillator.solve(0.0, 10.0, y0, [1.0], **TOL)
        ref = scipy_solve_ivp(lambda t, y: [y[1], -y[0]], (0.0, 10.0), y0, method="DOP853", events=event, **TOL)
        assert sol.t_events[0].size == 1
        assert abs(sol.t_events[0][0] - root) < (1e-13 if root < 2 else 5e-13)
        assert abs(sol.t_events[0][0] - ref.t_events[0][0]) < 1e-14
        np.testing.assert_allclose(sol.y_events[0][0], ref.y_events[0][0], rtol=0, atol=1e-14)


def test_first_of_several_guards_ends_the_solve():
    """A vector guard: every component terminal; the earliest root is the event, the others stay empty."""
    I = DOP853(*_fields(lambda t, y, p: (y[1], -y[0]), lambda t, y, p: (y[0] - 0.5, y[0])))
    sol = I.solve(0.0, 10.0, [1.0, 0.0], [0.0], **TOL)
    assert abs(sol.t_events[0][0] - math.pi / 3) < 2e-12
    assert sol.t_events[1].size == 0 and sol.y_events[1].shape == (0, 2)


# --- options, limits, dense output ----------------------------------------------------------------------

def test_max_step_is_respected(oscillator):
    sol = oscillator.solve(0.0, 3.0, [1.0, 0.0], [1.0], max_step=0.01, events=False, **TOL)
    assert np.diff(sol.t).max() <= 0.01 * (1 + 1e-12)
    assert sol.nsteps >= 300


def test_work_cap_raises(oscillator):
    with pytest.raises(WorkLimit, match="more than 100 right-hand-side evaluations"):
        oscillator.solve(0.0, 100.0, [1.0, 0.0], [1.0], max_rhs=100, events=False, **TOL)


def test_blow_up_fails_like_scipy():
    """y' = y^2 from 1 blows up at t = 1: the step falls below the spacing of floats, as in scipy."""
    I = DOP853(*_fields(lambda t, y, p: (y[0] ** 2,), n=1, n_p=0))
    sol = I.solve(0.0, 2.0, [1.0], (), **TOL)
    ref = scipy_solve_ivp(lambda t, y: y ** 2, (0.0, 2.0), [1.0], method="DOP853", **TOL)
    assert not sol.success and not ref.success
    assert sol.message == ref.message
    assert sol.t[-1] == pytest.approx(1.0, abs=1e-6)


def test_dense_output_shapes_and_breakpoints(oscillator):
    """Scalar and array evaluation agree; a step boundary belongs to the earlier step (scipy's OdeSolution);
    a pickled solution evaluates the same without the compiled function; an empty interval keeps y0."""
    sol = oscillator.solve(0.0, 2.0, [1.0, 0.0], [1.0], events=False, **TOL)
    d = sol.sol
    ts = np.r_[sol.t, 0.5 * (sol.t[1:] + sol.t[:-1])]
    arr = d(ts)
    assert arr.shape == (2, ts.size) and d(0.3).shape == (2,) and d(np.array([0.3])).shape == (2, 1)
    np.testing.assert_allclose(np.array([d(t) for t in ts]).T, arr, rtol=0, atol=1e-15)
    np.testing.assert_allclose(arr[:, :sol.t.size], sol.y, rtol=0, atol=1e-15)
    again = pickle.loads(pickle.dumps(d))
    np.testing.assert_allclose(again(ts), arr, rtol=0, atol=1e-15)
    np.testing.assert_allclose(again(0.3), d(0.3), rtol=0, atol=1e-15)
    empty = oscillator.solve(1.0, 1.0, [0.2, 0.1], [1.0], **TOL)
    assert empty.success and empty.nsteps == 0
    np.testing.assert_array_equal(empty.sol(1.0), [0.2, 0.1])
    with pytest.raises(ValueError, match="backwards"):
        oscillator.solve(1.0, 0.0, [0.2, 0.1], [1.0])


# --- the simulator: the new engine against scipy ---------------------------------------------------------

def _pair(cycle: Cycle, **kw) -> tuple[Simulator, Simulator]:
    ref, new = Simulator(cycle, **kw), Simulator(cycle, **kw)
    ref.integrator = "scipy"
    assert new.integrator == simulator.INTEGRATOR == "dop853"
    return ref, new


def _assert_same_cycle(a, b, state=1e-10, event=1e-11, rel=1e-9) -> None:
    """Section state, event times, plate return and every checked quantity of two records agree."""
    np.testing.assert_allclose(b.s1, a.s1, rtol=0, atol=state)
    assert a.events.keys() == b.events.keys() == {"t_nmin", "t_liftoff", "t_flight"}
    for k, v in a.events.items():
        assert abs(b.events[k] - v) < event, k
    assert abs(b.dt3 - a.dt3) < event and abs(b.dx3 - a.dx3) < state
    assert a.quantities.keys() == b.quantities.keys()
    for k, v in a.quantities.items():
        # relative, with an absolute floor for quantities that are round-off (a lift-off gap of 1e-14 m/s^2)
        assert abs(b.quantities[k] - v) <= rel * abs(v) + 1e-12, (k, v, b.quantities[k])
    assert a.violations == b.violations


@pytest.fixture(scope="module")
def paper_pair(paper_cycle):
    return _pair(paper_cycle)


@pytest.fixture(scope="module")
def rigid_pair(rigid_cycle):
    return _pair(rigid_cycle)


PAPER_STARTS = [(0.0, 0.0, 0.0), (0.0853, 0.5, 0.01), (0.03, 0.1, 0.0), (-0.2, -0.3, 0.0)]
RIGID_STARTS = [(0.005, 3.49, 0.0), (0.0052, 3.488, 0.1), (-0.05, 0.0, 0.0), (0.03, 2.0, 0.0)]


@pytest.mark.parametrize("s0", PAPER_STARTS)
def test_paper_cycles_agree_with_scipy(s0, paper_pair, paper_plate, paper_problem):
    ref, new = paper_pair
    a, b = (sim.cycle_map(s0, paper_plate, strict=False) for sim in paper_pair)
    _assert_same_cycle(a, b)
    t_lo = liftoff_time(paper_problem.object.g, paper_plate.dt2, paper_plate.dy2)
    assert abs(b.t_liftoff - t_lo) < 1e-11                     # and the closed form (paper model)
    ts = np.linspace(0.0, b.t_flight, 57)
    np.testing.assert_allclose(b.dense["flight"](ts), a.dense["flight"](ts), rtol=0, atol=1e-10)


@pytest.mark.parametrize("s0", RIGID_STARTS)
def test_rigid_cycles_agree_with_scipy(s0, rigid_pair, paper_plate):
    """The rigid model's events depend on the state (saltation): the event times agree all the same."""
    a, b = (sim.cycle_map(s0, paper_plate, strict=False) for sim in rigid_pair)
    _assert_same_cycle(a, b)
    t = np.linspace(0.0, min(a.t_liftoff, b.t_liftoff), 33)
    np.testing.assert_allclose(b.contact_state("hop", t), a.contact_state("hop", t), rtol=0, atol=1e-10)


@pytest.fixture(scope="module")
def shipped():
    r = load_result(RESULT)
    return r, Cycle(r.problem, r.model)


@pytest.mark.parametrize("tol", [{}, {"rtol": 1e-9, "atol": 1e-11}], ids=["verification", "monte-carlo"])
def test_feedback_runs_agree_with_scipy(tol, shipped):
    """The shipped feedback design from a perturbed start, cycle by cycle (also at the Monte-Carlo's tolerances)."""
    r, cycle = shipped
    ref, new = _pair(cycle, **tol)
    s0 = r.s_star_rel() + np.array([0.03, -0.2, 0.002])
    runs = [sim.run(s0, r.plate_params(), 8, feedback=r.feedback_law()) for sim in (ref, new)]
    assert runs[0].stopped is None and runs[1].stopped is None
    np.testing.assert_allclose(runs[1].states, runs[0].states, rtol=0, atol=1e-10)
    for a, b in zip(runs[0].records, runs[1].records):
        assert a.plate == b.plate or np.allclose(a.plate.vector(), b.plate.vector(), rtol=0, atol=1e-12)
        _assert_same_cycle(a, b)


def test_work_cap_stops_the_cycle(paper_cycle, paper_plate, monkeypatch):
    """Both engines end a phase past MAX_RHS with the same PhaseError."""
    monkeypatch.setattr(simulator, "MAX_RHS", 100)
    for sim in _pair(paper_cycle):
        with pytest.raises(PhaseError, match=r"^roll: more than 100 right-hand-side evaluations"):
            sim.cycle_map([0.0, 0.0, 0.0], paper_plate)
