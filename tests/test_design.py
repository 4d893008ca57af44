"""Designing cycles: the NLP's claims, checked by the independent simulator."""

import math

import numpy as np
import pytest

from optcycle.analysis import fd_jacobian
from optcycle.optimize.solve import Designer, DesignError
from optcycle.optimize.starts import StartError, periodic_orbit, random_plate
from optcycle.feedback import FeedbackLaw
from optcycle.problem import load_problem
from optcycle.simulator import PhaseError

from conftest import classic
from handcalc import ballistic_landing_time, liftoff_time

TARGETS = [5.0, 10.0, 20.0]


@pytest.fixture(scope="module")
def paper():
    return classic(load_problem())


@pytest.fixture(scope="module")
def feedback_designer(paper):
    return Designer.build(paper)


@pytest.fixture(scope="module")
def open_designer(paper):
    return Designer.build(paper, open_loop=True)


@pytest.fixture(scope="module")
def feedback_designs(feedback_designer):
    return {deg: feedback_designer.design(deg) for deg in TARGETS}


@pytest.fixture(scope="module")
def open_designs(open_designer):
    return {deg: open_designer.design(deg) for deg in TARGETS}


@pytest.mark.parametrize("deg", TARGETS)
def test_feedback_design_is_verified(feedback_designs, deg):
    r = feedback_designs[deg]
    v = r.verification
    assert r.fixed_point["theta"] == pytest.approx(math.radians(deg), abs=1e-9)
    assert r.spectral_radius < 0.5
    assert v.passed, v.failures
    assert v.fixed_point_residual < 1e-8
    assert v.monodromy_agreement < 1e-5
    assert v.converged and v.observed_rate < 0.5
    fd = np.array([z.value() for z in v.fd_multipliers])
    assert max(abs(fd)) < 0.5
    # plate within its bounds and limits; a real cycle: zero drift
    for k in ("dt1", "dx1", "dt2", "dx2", "dy2"):
        lo, hi = r.problem.bounds[k]
        assert lo - 1e-9 <= r.plate[k] <= hi + 1e-9
    assert abs(v.drift) < 1e-8
    assert v.max_friction_ratio <= r.object["mu"]
    assert v.min_clearance >= -1e-9


@pytest.mark.parametrize("deg", TARGETS)
def test_open_loop_design_reaches_the_cos_bound(open_designs, deg):
    r = open_designs[deg]
    v = r.verification
    bound = abs(math.cos(math.radians(deg)))
    assert r.bound["abs_cos_theta"] == pytest.approx(bound, abs=1e-12)
    assert bound - 1e-9 <= r.spectral_radius <= bound + 1e-3
    assert v.passed, v.failures
    assert v.converged
    mults = r.multiplier_array()
    neutral = mults[np.argmin(abs(mults - 1))]
    assert neutral == pytest.approx(1.0, abs=1e-12)          # position: exactly neutral
    M = np.array(r.monodromy)
    assert np.all(M[:2, 2] == 0.0) and M[2, 2] == 1.0          # X enters nothing: structurally
    assert np.linalg.det(M[:2, :2]) == pytest.approx(math.cos(math.radians(deg)) ** 2, abs=1e-8)


def test_result_has_the_documented_keys(feedback_designs):
    d = feedback_designs[5.0].to_dict()
    expected = {"model", "object", "plate", "feedback", "fixed_point", "target", "events", "multipliers",
                "spectral_radius", "monodromy", "solver", "verification"}
    assert expected <= set(d)
    assert set(d["object"]) >= {"m", "r", "rc", "I", "g", "mu"}
    assert set(d["plate"]) >= {"dt1", "dx1", "dt2", "dx2", "dy2", "alpha", "y1"}
    assert set(d["feedback"]) >= {"parameters", "state", "K"} and d["feedback"]["state"] == ["theta", "dtheta", "X"]
    assert np.array(d["feedback"]["K"]).shape == (2, 3)
    assert set(d["events"]) == {"t_nmin", "t_liftoff", "t_flight", "dt3"}
    assert len(d["multipliers"]) == 3 and set(d["multipliers"][0]) == {"re", "im"}
    assert set(d["solver"]) >= {"status", "iterations", "start", "objective"}
    assert "wall_s" not in d["solver"]                        # deterministic files: no wall-clock times
    assert set(d["verification"]) >= {"passed", "fixed_point_residual", "fd_multipliers", "fd_monodromy", "converged",
                                      "min_normal_force", "max_friction_ratio", "slip_window_s", "min_clearance"}


def test_events_agree_with_the_simulator_and_the_closed_forms(feedback_designs, feedback_designer):
    """The designed cycle's event times are the simulator's, and (paper model: they depend on the plate alone) the
    closed-form lift-off and ballistic landing of its hop; dt3 brings the plate back at rest as the disk lands."""
    r = feedback_designs[10.0]
    rec = feedback_designer.sim.cycle_map(r.s_star_rel(), r.plate_params())
    assert rec.t_liftoff == pytest.approx(r.events["t_liftoff"], abs=1e-9)
    assert rec.t_flight == pytest.approx(r.events["t_flight"], abs=1e-8)
    g, p = r.problem.object.g, r.plate_params()
    t_lo = liftoff_time(g, p.dt2, p.dy2)
    t_fl = ballistic_landing_time(g, t_lo, p.dt2, p.dy2)
    assert r.events["t_liftoff"] == pytest.approx(t_lo, abs=1e-8)
    assert r.events["t_flight"] == pytest.approx(t_fl, abs=1e-8)
    assert r.events["dt3"] == pytest.approx(t_lo + t_fl - p.dt2, abs=1e-8)


@pytest.fixture(scope="module")
def random_orbits(paper, feedback_designer):
    """20 random feasible starting points after a plain fixed-point solve: random plate parameters
    inside the bounds, made periodic at the target by Newton on the simulator (``dtheta*``,
    ``dx1``, ``dx2``), physics valid."""
    rng = np.random.default_rng(3)
    orbits = []
    base = feedback_designer.nlp.cycle.plate(paper.plate.values())
    for _ in range(200):
        try:
            p, s, rec = periodic_orbit(feedback_designer.sim, paper, random_plate(paper, rng, base), paper.target.theta)
        except StartError:
            continue
        if not rec.violations:
            orbits.append((p, s))
        if len(orbits) == 20:
            break
    assert len(orbits) == 20
    return orbits


@pytest.mark.slow
def test_minimising_beats_random_feasible_starts(paper, feedback_designer, feedback_designs, random_orbits):
    """Random gains inside the gain bounds on random orbits: none beats the designed radius."""
    rng = np.random.default_rng(4)
    kmax = paper.feedback.max_correction / np.array(paper.design.scales.vector())
    radii = []
    for p, s in random_orbits:
        law = FeedbackLaw(("dx1", "dx2"), rng.uniform(-1, 1, (2, 3)) * kmax, s, p)
        try:
            radii.append(max(abs(np.linalg.eigvals(fd_jacobian(feedback_designer.sim, s, p, law)))))
        except PhaseError:
            radii.append(np.inf)              # the closed loop leaves the phases: no better
    assert feedback_designs[5.0].spectral_radius <= min(radii)


@pytest.mark.slow
def test_minimising_beats_random_open_loop_starts(open_designer, open_designs, random_orbits):
    radii = [max(abs(np.linalg.eigvals(fd_jacobian(open_designer.sim, s, p)[:2, :2]))) for p, s in random_orbits]
    assert open_designs[5.0].spectral_radius <= min(radii)


def test_unreachable_target_is_a_design_error(feedback_designer):
    with pytest.raises(DesignError, match=r"nearest admissible target: theta = 80 deg"):
        feedback_designer.design(89)


@pytest.mark.slow
def test_rigid_feedback_design_is_verified():
    pb = classic(load_problem("problems/rigid.yaml"))
    r = Designer.build(pb).design()
    assert r.model == "rigid"
    assert r.spectral_radius < 0.5
    assert r.verification.passed, r.verification.failures
    assert r.verification.monodromy_agreement < 1e-5


@pytest.mark.slow
def test_rigid_open_loop_reports_the_determinant_bound():
    """docs/model.md section 5: open loop, rigid, rho >= sqrt|det A|; a stable cycle may not exist."""
    pb = classic(load_problem("problems/rigid.yaml"))
    r = Designer.build(pb, open_loop=True).design()
    fd = np.array(r.verification.fd_monodromy)                  # the simulator's finite differences: another method
    bound = math.sqrt(abs(np.linalg.det(fd[:2, :2])))
    assert r.bound["sqrt_abs_det"] == pytest.approx(bound, rel=1e-5)
    assert r.spectral_radius >= bound - 1e-9
    assert r.spectral_radius == pytest.approx(bound, abs=2e-3)   # the design reaches its bound


@pytest.mark.parametrize("objective", ["smoothed", "bound"])
def test_other_objectives_design_verified_cycles(paper, objective):
    pb = paper.with_changes(design={**paper.design.model_dump(), "objective": objective})
    r = Designer.build(pb).design()
    assert r.objective == objective and r.solver["objective"] == objective
    assert r.verification.passed, r.verification.failures
    if objective == "bound":
        assert r.spectral_radius <= pb.design.rho_max
        assert r.spectral_radius > pb.design.rho_floor      # a constraint, not minimised
    else:
        assert r.spectral_radius < 0.5


def test_verification_checks_the_plate_limits(paper, feedback_designs, feedback_designer):
    """The verdict checks the plate's speed, acceleration and strokes itself, not trusting the NLP."""
    from optcycle.verification import Design, verify

    r = feedback_designs[5.0]
    d = Design(r.plate_params(), r.s_star_rel(), r.feedback_law(), np.array(r.monodromy), 3)
    assert verify(paper, feedback_designer.sim, d, cycles=3).passed
    tight = paper.with_changes(limits={**paper.limits.model_dump(), "speed": 1.0, "stroke": 0.01})
    v = verify(tight, feedback_designer.sim, d, cycles=3)
    assert not v.passed
    assert any("plate hop peak speed" in f and "(limits.speed)" in f for f in v.failures), v.failures
    assert any("plate return stroke" in f and "(limits.stroke)" in f for f in v.failures), v.failures


@pytest.mark.slow
def test_a_target_the_direct_solve_misses_is_reached_through_the_homotopy(paper):
    """With IPOPT held to 100 iterations, the solve at 35 deg straight from the 4.9 deg orbit fails; the
    homotopy in theta (warm-started steps) reaches 35 deg, and the simulator finds the same cycle: its fixed
    point and its multipliers (the +2 deg perturbed start itself is outside the basin this far up)."""
    from optcycle.optimize.homotopy import homotopy
    from optcycle.optimize.starts import orbit_start

    pb = paper.with_changes(design={**paper.design.model_dump(), "max_iter": 100, "multistarts": 1})
    des = Designer.build(pb)
    theta = math.radians(35.0)
    start, theta0 = orbit_start(des.sim, des.nlp.tr, theta, des.nlp.cycle.plate(pb.plate.values()), "the plate")
    assert abs(math.degrees(theta0) - 4.89) < 0.01
    assert not des.nlp.solve(start, theta).success
    steps = []
    sol, how = homotopy(des.nlp, start, theta0, theta, steps.append)
    assert sol.success and "homotopy in theta from 4.89 deg" in how and len(steps) >= 5
    assert sol.values["s"][0] == pytest.approx(theta, abs=1e-9)
    v = des.result(sol, how, 35.0, 30).verification
    assert v.fixed_point_residual < 1e-8 and v.monodromy_agreement < 1e-5, v.failures


@pytest.mark.slow
def test_refinement_doubles_the_steps_until_the_simulator_agrees(paper):
    """At 40 deg the NLP's 4-step Runge-Kutta leaves a fixed-point residual above 1e-9 in the simulator: the
    design is re-solved with 8 steps and then agrees to well within the verification's 1e-8. The design is the
    refined designer's; the designer itself keeps its own steps (its next target starts on them)."""
    des = Designer.build(paper)
    r = des.design(40.0)
    assert "refined to 8/8 steps" in r.solver["start"]
    assert r.problem.discretisation.roll.steps == 8 and r.problem.discretisation.hop.steps == 8
    assert des.problem.discretisation.roll.steps == paper.discretisation.roll.steps == 4
    assert [k[0][2] for k in des.finer] == [8]
    assert r.verification.passed and r.verification.fixed_point_residual < 1e-9
