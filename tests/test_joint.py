"""The joint robust NLP (optcycle.optimize.joint) against the sequential design it starts from: its exact jitter
derivatives against the simulator's central differences, its covariances against the closed-form Lyapunov
solution, a certified and better design, repeatable, and elastic where a limit cannot hold the spread."""

import math

import numpy as np
import pytest

from optcycle.optimize import robust
from optcycle.optimize.gains import SIGMAS, lyapunov
from optcycle.optimize.prediction import predicted
from optcycle.optimize.joint import JointNLP
from optcycle.optimize.jointpoints import SLACK0
from optcycle.optimize.solve import Designer

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def started(paper_problem):
    """The sequential design at the paper's target (plate NLP, then the gain NLP) and the joint NLP's start."""
    d = Designer.build(paper_problem)
    theta = math.radians(paper_problem.target.theta_deg)
    sol, how = d.solve(theta)
    sol, how, d = d._refine(sol, how, theta)
    sol, (K, Ki), how, _ = d._gains(sol, how, theta)
    nlp = d.nlp
    gp = robust.gain_problem(nlp, sol)
    states = [np.asarray(sol.values["s" if j == 0 else f"sc{j}.s"], float) for j in range(len(nlp.scenarios))]
    qs = [np.array([nlp.copy_plate(sol, j)[k] for k in nlp.fb_params]) for j in range(len(nlp.scenarios))]
    J = JointNLP(d.problem, nlp.model)
    x0, rows, _, _ = J.start(sol.plate, states, qs, K, Ki)
    return dict(J=J, x0=x0, rows=rows, gp=gp, K=K, Ki=Ki, theta=theta, plate=sol.plate, designer=d, sequential=sol)


@pytest.fixture(scope="module")
def solved(started):
    s = started
    return s["J"].solve(s["x0"], s["theta"], s["rows"])


_SHOT_NLPS: dict = {}
"""The shot NLPs of the paper's problem by shot count, built once for this file's tests (as one designer keeps them)."""


def _shot_nlp(J, shots: int) -> JointNLP:
    if shots not in _SHOT_NLPS:
        _SHOT_NLPS[shots] = JointNLP(J.problem, J.model, shots=shots)
    return _SHOT_NLPS[shots]


def _cost(J, x, s):
    return float(J.outputs.call({"x": x, "par": J.parameters(s["theta"], s["rows"])})["J"])


def test_the_nlps_jitter_derivative_is_the_simulators(started):
    J, gp = started["J"], started["gp"]
    ev = J.outputs.call({"x": started["x0"], "par": J.parameters(started["theta"], started["rows"])})
    for j, c in enumerate(gp.copies):
        exact = np.asarray(ev[f"Bjit{j}"])
        assert exact.shape == c.B_jit.shape == (3, 2)
        assert np.allclose(exact, c.B_jit, rtol=1e-4, atol=1e-6 * np.max(np.abs(c.B_jit)))


def test_the_start_holds_every_constraint_and_its_covariances_are_the_gain_nlps(started):
    J, s = started["J"], started
    par = J.parameters(s["theta"], s["rows"])
    g = np.asarray(J.outputs.call({"x": s["x0"], "par": par})["g"]).ravel()
    # the gain NLP certifies |z| < rho_max; the Schur-Cohn certificate's reflection bound 1 - design.margin is a
    # hair stricter, so a loop right at rho_max starts a little outside it
    assert [v for v in J.violated(g, tol=1e-7) if "certificate" not in v] == []
    assert J.violated(g, tol=1e-4) == []
    pred = predicted(s["gp"], s["K"], s["Ki"])
    values = J.vars.unpack(s["x0"])
    for j in range(len(J.scenarios)):
        pre = "" if j == 0 else f"sc{j}."
        P00 = float(values[f"{pre}P00"][0]) * J.T[0] ** 2
        assert math.degrees(math.sqrt(P00)) == pytest.approx(pred["sd_theta_deg"][j], rel=1e-3)


def test_the_joint_design_is_certified_and_spreads_less(started, solved):
    J = started["J"]
    assert solved.status == "Solve_Succeeded"
    assert _cost(J, solved.x, started) < 0.9 * _cost(J, started["x0"], started)
    ev = J.outputs.call({"x": solved.x, "par": J.parameters(started["theta"], started["rows"])})
    values = J.vars.unpack(solved.x)
    rho = started["J"].problem.design.rho_max
    for j in range(len(J.scenarios)):
        pre = "" if j == 0 else f"sc{j}."
        Acl, W = np.asarray(ev[f"Acl{j}"]), np.asarray(ev[f"W{j}"])
        assert np.max(np.abs(np.linalg.eigvals(Acl))) < rho
        P = lyapunov(Acl, W)                         # the variables are the true covariance, not a bound
        assert float(values[f"{pre}P00"][0]) * J.T[0] ** 2 == pytest.approx(P[0, 0], rel=1e-6)
        assert float(values[f"{pre}P22"][0]) * J.T[2] ** 2 == pytest.approx(P[2, 2], rel=1e-6)


def test_the_same_start_gives_the_same_gains(started, solved):
    again = started["J"].solve(started["x0"], started["theta"], started["rows"])
    K1, Ki1 = started["J"].gains_of(solved.values)
    K2, Ki2 = started["J"].gains_of(again.values)
    assert np.max(np.abs(K1 - K2)) <= 1e-9 * max(1.0, np.max(np.abs(K1)))
    assert np.max(np.abs(Ki1 - Ki2)) <= 1e-9 * max(1.0, np.max(np.abs(Ki1)))


def test_a_limit_too_tight_for_the_spread_is_held_elastically_and_named(started, paper_problem):
    """Landings admitted up to 0.5 deg beyond the target: no copy's landing angle fits its mean + 3 sd under it
    (every copy's predicted sd(theta) is above 0.17 deg, asserted), yet the joint NLP has a feasible point (elastic:
    every constraint holds with the slacks) and names the rows that give way, and nothing else."""
    from types import SimpleNamespace

    J = started["J"]
    tight = J.problem.with_changes(limits={**J.problem.limits.model_dump(),
                                           "max_landing_deg": J.problem.target.theta_deg + 0.5})
    Jt = J.view(tight)
    with pytest.raises(ValueError, match="in discretisation"):
        J.view(J.problem.with_changes(discretisation={"roll": {"nodes": 2, "steps": 2}, "hop": {"nodes": 1, "steps": 2}}))
    values = J.vars.unpack(started["x0"])
    states = [np.asarray(values["s" if j == 0 else f"sc{j}.s"]) for j in range(len(J.scenarios))]
    qs = [np.array([started["plate"][k] for k in J.fb_params])] + [np.asarray(values[f"sc{j}.q"])
                                                                   for j in range(1, len(J.scenarios))]
    x0, rows, gp, _ = Jt.start(started["plate"], states, qs, started["K"], started["Ki"])
    assert min(predicted(gp, started["K"], started["Ki"])["sd_theta_deg"]) > 0.5 / SIGMAS
    g = np.asarray(Jt.outputs.call({"x": x0, "par": Jt.parameters(started["theta"], rows)})["g"]).ravel()
    assert [v for v in Jt.violated(g, tol=1e-7) if "certificate" not in v] == []
    broke = {k: v for k, v in Jt.slacks(SimpleNamespace(values=Jt.vars.unpack(x0))).items() if v > 2 * SLACK0}
    assert {k.split("/")[1] for k in broke} == {"landing_deg"}
    assert len(broke) == len(J.scenarios)
    assert SIGMAS == 3.0


def test_a_robust_plates_copy_runs_on_its_own_corrected_parameters():
    """The plate NLP holds no gains (K is None) yet gives each copy its own corrected parameters ``sc<j>.q``: a
    copy's plate is those, not the nominal one (the gain NLP linearises every copy on its own orbit)."""
    from types import SimpleNamespace

    from optcycle.optimize.nlp import CycleNLP
    from optcycle.problem import load_problem

    pb = load_problem("problems/paper.yaml")
    from optcycle.cycle import Cycle
    plate = Cycle(pb, "paper", pb.object).plate(pb.plate.values())
    sol = SimpleNamespace(plate=plate, values={"sc1.q": np.array([0.011, 0.022])})
    nlp = SimpleNamespace(K=None, fb_params=("dx1", "dy2"))
    p1 = CycleNLP.copy_plate(nlp, sol, 1)
    assert (p1["dx1"], p1["dy2"]) == (0.011, 0.022)
    assert p1["dt1"] == plate["dt1"]
    assert CycleNLP.copy_plate(nlp, sol, 0) is plate


def test_no_robust_plate_falls_back_to_the_joint_nlp_from_the_nominal_design(started, monkeypatch):
    """Where the robust plate NLP finds no cycle but a nominal one exists, the design is not 'infeasible': the
    joint NLP starts from the nominal design (every copy at the target with its own corrections) and returns
    the most robust cycle it can hold, verified."""
    from optcycle.optimize.homotopy import DesignError

    real = Designer.solve

    def robust_fails(self, theta, warm=None, fallback=True):
        if len(self.nlp.scenarios) > 1:
            raise DesignError("no robust plate (forced by the test)")
        return real(self, theta, warm, fallback)

    monkeypatch.setattr(Designer, "solve", robust_fails)
    d = started["designer"]                           # its NLPs already built (the fixture's)
    d.monte_carlo, d.joint = False, started["J"]
    result, sol = d.design_with_solution()
    assert "no robust plate (no robust plate (forced by the test))" in result.solver["start"]
    assert "plate and gains together by the joint NLP (Solve_Succeeded" in result.solver["start"]
    assert result.solver["status"] == "Solve_Succeeded"
    assert result.verification.passed
    assert len(result.feedback.integral.K_i) == 2
    # the rescued point is not a warm start of the plate NLP: the next solve starts cold instead of failing
    assert sol.x.size != d.nlp.lbx.size


def test_a_joint_nlp_that_does_not_solve_from_the_sequential_design_starts_from_the_nominal_one(started,
                                                                                               monkeypatch):
    """Where the joint NLP does not solve from the sequential design (forced: its first rounds fail), the
    design does not keep the sequential one: the joint NLP starts again from the nominal design, solves, and the
    result says both, verified."""
    real, calls = Designer._joint_rounds, []

    def first_fails(self, J, x0, rows, gp, theta):
        calls.append(1)
        if len(calls) == 1:
            return None, None, "forced by the test"
        return real(self, J, x0, rows, gp, theta)

    monkeypatch.setattr(Designer, "_joint_rounds", first_fails)
    d = started["designer"]
    d.monte_carlo, d.joint = False, started["J"]
    result, _ = d.design_with_solution()
    start = result.solver["start"]
    assert "; the joint NLP did not solve from the sequential design (forced by the test); then the nominal " \
           "design: " in start
    assert ": from the nominal design, every copy at the target with its own corrections" in start
    assert start.index("gains by the H2 NLP on") < start.index("forced by the test")      # the sequential text kept
    assert "plate and gains together by the joint NLP (Solve_Succeeded" in start
    assert len(calls) == 2 and result.solver["status"] == "Solve_Succeeded" and result.verification.passed


def test_where_the_joint_nlp_solves_from_neither_design_the_sequential_one_is_kept(started, monkeypatch):
    """Where the joint NLP solves neither from the sequential design nor from the nominal one (forced), the design
    is the sequential one (the robust plate, every copy at the target, and its gains), not the nominal design with
    gains: a heavy disk's nominal design kept that way lost 18 of 20 runs and slipped on 49 % of cycles."""
    tried = []
    monkeypatch.setattr(Designer, "_joint_rounds", lambda self, J, x0, rows, gp, theta: tried.append(1) or (
        None, None, "forced"))
    d, seq, gains = started["designer"], started["sequential"], (started["K"], started["Ki"])
    d.joint = started["J"]
    sol, nlp, kept, how = d._or_from_nominal(seq, gains, "the sequential text", "the joint NLP did not solve from "
                                             "the sequential design (forced)", started["theta"])
    assert tried == [1]                                  # the joint NLP from the nominal design was tried
    assert sol is seq and nlp is d.nlp and kept is gains
    assert how == "the sequential text; the joint NLP did not solve from the sequential design (forced): kept the " \
                  "sequential design"


def test_a_map_step_continues_the_neighbours_joint_design(started, solved):
    """A range map's next target starts from the neighbour's joint design (gains included), not from a cold
    sequential design: the joint NLP's rounds from there solve, the result is verified, and it is itself the
    next warm start (with the plate NLP's point beside it for a fallback)."""
    d = started["designer"]
    d.monte_carlo = False
    d.joint = started["J"]
    result, sol = d.design_with_solution(7.5, warm=solved, fallback=False)
    assert result.solver["start"].startswith("warm start from the neighbour's joint design; plate and gains "
                                             "together by the joint NLP (Solve_Succeeded")
    assert result.verification.passed
    assert math.degrees(result.fixed_point["theta"]) == pytest.approx(7.5, abs=1e-9)
    assert sol.x.size == started["J"].lbx.size and sol.plate_solution is None


def test_the_shot_corner_cycles_start_on_the_simulators_run_and_the_symbolic_law_is_the_controllers(started):
    """The joint NLP with each corner's first cycles shot (optcycle.optimize.transients), at its start from the
    sequential design: the shot cycles' shooting gaps and landings hold on the independent simulator's run from
    the nominal fixed point under the start gains, so the NLP's symbolic law (plate from K, K_i, the measured
    state and the integrators) is the controller's arithmetic, cycle after cycle."""
    from optcycle.optimize.transients import SCHEDULE

    J = started["J"]
    Js = _shot_nlp(J, SCHEDULE[0])
    states, qs = J.orbits_of(J.vars.unpack(started["x0"]), started["plate"])
    x0, rows, _, _ = Js.start(started["plate"], states, qs, started["K"], started["Ki"])
    g = np.asarray(Js.outputs.call({"x": x0, "par": Js.parameters(started["theta"], rows, 1.0)})["g"]).ravel()
    shot = [f for f in Js.families if ".tr" in f.name and f.name.rsplit(".", 1)[-1] in ("shooting", "landing")]
    assert len(shot) == 2 * SCHEDULE[0] * (len(J.scenarios) - 1)
    worst = max(float(np.max(np.abs(g[f.start:f.stop]))) for f in shot)
    assert worst < 1e-7
    assert [v for v in Js.violated(g, tol=1e-7) if ".tr" in v] == []


def test_at_approach_0_each_corners_shot_run_stays_on_its_own_cycle(started):
    """The shot runs' homotopy (transients.shoot, ``approach``): started from each copy's own fixed point with its
    steady integrator state, the law gives the copy's own corrected plate, so every shot landing is the copy's
    fixed point (its integrators do not move: integral action holds each copy at the target) and nothing is
    violated; half-way, the run's first landing is away from it."""
    from optcycle.optimize.transients import SCHEDULE

    J = started["J"]
    Js = _shot_nlp(J, SCHEDULE[0])
    states, qs = J.orbits_of(J.vars.unpack(started["x0"]), started["plate"])
    for a in (0.0, 0.5):
        x0, rows, _, _ = Js.start(started["plate"], states, qs, started["K"], started["Ki"], approach=a)
        par = Js.parameters(started["theta"], rows, 1.0, approach=a)
        g = np.asarray(Js.outputs.call({"x": x0, "par": par})["g"]).ravel()
        assert [v for v in Js.violated(g, tol=1e-7) if ".tr" in v] == []
        values = Js.vars.unpack(x0)
        away = max(float(np.max(np.abs(np.asarray(values[f"sc{j}.tr{k}.s"]) - states[j]) / Js.T[:3]))
                   for j in range(1, len(J.scenarios)) for k in range(SCHEDULE[0]))
        assert (away < 1e-6) if a == 0.0 else (away > 1e-2), (a, away)


def test_where_every_corner_survives_the_joint_design_is_kept(started, solved):
    """The shipped target: every corner's noise-free run from the nominal cycle survives under the joint design's
    law, so no shot cycles are added and the design is the joint NLP's own."""
    d = started["designer"]
    J = started["J"]
    assert d._falling_corners(J, solved) == []
    kept = d._corner_safe(J, solved, None, "text", started["theta"])
    assert kept[0] is solved and kept[1] is J and kept[3] == "text"


def test_a_joint_design_less_exact_than_the_verification_asks_is_refined_on_finer_steps(started, solved,
                                                                                          monkeypatch):
    """The joint design's fixed point, where the simulator finds it less exact than the verification's tolerance
    (here set just below its residual), is solved again by the joint NLP on twice the Runge-Kutta steps, from the
    design: the residual falls, the text says so, and the design is the refined designer's, whose problem and NLPs
    are the finer ones; the designer refined from is unchanged (the next target starts on its own grid), and a warm
    start from the refined design continues on the refined designer."""
    import dataclasses

    import optcycle.optimize.solve as solve
    from optcycle.optimize.nlp import grid_key

    d = dataclasses.replace(started["designer"], joint=started["J"], finer={})
    problem, nlp = d.problem, d.nlp
    s = np.asarray(solved.values["s"], float)
    before = float(np.max(np.abs(d.sim.cycle_map(s, solved.plate).s1 - s)))
    monkeypatch.setattr(solve, "RESIDUAL_TOL", before)                    # refine while above 1/10 of it
    sol, J, how, f = d._refine_joint(solved, started["J"], "joint", started["theta"])
    steps = started["J"].problem.discretisation
    assert f is not d and J is f.joint and J is not started["J"] and f.problem is J.problem is f.nlp.problem
    assert d.problem is problem and d.nlp is nlp and d.joint is started["J"]
    assert (J.problem.discretisation.roll.steps, J.problem.discretisation.hop.steps) == (2 * steps.roll.steps,
                                                                                         2 * steps.hop.steps)
    assert f"; refined to {2 * steps.roll.steps}/{2 * steps.hop.steps} steps (fixed-point residual was " in how
    s = np.asarray(sol.values["s"], float)
    after = float(np.max(np.abs(d.sim.cycle_map(s, sol.plate).s1 - s)))
    assert sol.success and after < before / 4
    assert sol.grid == grid_key(f.problem) != grid_key(d.problem)
    assert d._at(sol) is f and d._at(solved) is d and d._at(None) is d


@pytest.mark.parametrize("falls_until, six_solves", [(3, True), (6, True), (6, False)])
def test_a_corner_that_still_falls_with_3_shot_cycles_is_shot_6(started, solved, monkeypatch, falls_until,
                                                                six_solves):
    """The shot-cycle schedule (transients.SCHEDULE, 3 then 6): where a corner still falls with 3 cycles shot the
    joint NLP is built again with 6, from the joint design; the design returned is the last count's that solved
    (the 3-cycle one where 6 does not solve), and the text says every count tried. The NLP solves are stubbed
    (each returns its own start, "solved"); the shot NLPs, their starts and the predictions are real.
    ``falls_until``: the shot count from which no corner falls."""
    from types import SimpleNamespace

    from optcycle.optimize.transients import SCHEDULE

    assert SCHEDULE == (3, 6)
    d = started["designer"]
    J = started["J"]
    built, approaches = [], []

    def falling(self, J_, sol):
        return [] if J_.shots >= falls_until else ["rc+10%,I-10%"]

    def rounds(self, J_, x, rows, gp, theta, shot=0.0, mix=None, approach=1.0):
        built.append((J_.shots, shot))
        approaches.append((J_.shots, shot, approach))
        if J_.shots == 6 and not six_solves:
            return None, gp, 7, False, 1, SimpleNamespace(status="Maximum_Iterations_Exceeded")
        sol = SimpleNamespace(x=x, values=J_.vars.unpack(x), status="Solve_Succeeded", shot=None)
        return sol, gp, 5, True, 1, sol

    monkeypatch.setattr(Designer, "_falling_corners", falling)
    monkeypatch.setattr(Designer, "_rounds", rounds)
    monkeypatch.setattr(d, "joint_shot", _SHOT_NLPS)
    sol, Js, gains, text = d._corner_safe(J, solved, None, "joint", started["theta"])
    counts = [n for n, _ in built]
    assert counts[0] == 3 and (6 in counts) == (falls_until > 3)
    assert approaches[:2] == [(3, 0.1, 0.5), (3, 0.1, 1.0)]      # the runs' start moved to the nominal cycle first
    assert "their first 3 cycles shot (share" in text
    if falls_until == 3:
        assert Js.shots == 3 and "6 cycles" not in text and "every corner's run survives" in text
    elif six_solves:
        assert Js.shots == 6 and "; then their first 6 cycles shot (share 0.1" in text
        assert "every corner's run survives" in text and sol.shot == 0.1
    else:
        assert Js.shots == 3 and "; then their first 6 cycles shot did not solve (IPOPT reached its iteration " \
            "limit)" in text and sol.shot == 1.0       # the 3-cycle design at the ramp's end, its corner falling
    assert np.all(np.isfinite(gains[0])) and gains[0].shape == started["K"].shape



@pytest.mark.parametrize("out_of_reach", [False, True])
def test_the_joint_nlp_is_not_tried_where_a_mode_is_out_of_reach_of_the_feedback(started, monkeypatch, out_of_reach):
    """Where the gain NLP names a mode no gain on the feedback parameters moves (robust.unreachable: rigid 0 deg
    with dx1, dy2, where the joint NLP then spent 600 s failing in three trust regions and from the nominal design),
    the joint NLP is not tried and the text says why; otherwise it is. The stages are stubbed around the gate."""
    from optcycle.optimize.robust import _unreachable_text

    d, seq = started["designer"], started["sequential"]
    said = "copies nominal, sc1: " + _unreachable_text(1.0 + 0j, ("dx1", "dy2"), ["dx2"])
    calls = []

    class Stop(Exception):
        pass

    def result(self, final, how, *args, **kwargs):
        calls.append(("result", how))
        assert kwargs["unreachable"] == ([said] if out_of_reach else [])      # kept as the result's record
        raise Stop

    monkeypatch.setattr(Designer, "solve", lambda self, theta, warm=None, fallback=True: (seq, "start"))
    monkeypatch.setattr(Designer, "_refine", lambda self, sol, how, theta, *a: (sol, how, self))
    monkeypatch.setattr(Designer, "_gains", lambda self, sol, how, theta: (
        sol, (started["K"], started["Ki"]), how + ("; " + said if out_of_reach else ""),
        [said] if out_of_reach else []))
    monkeypatch.setattr(Designer, "_joint", lambda self, sol, gains, how, theta: calls.append(("joint", how)) or (
        sol, self.nlp, gains, how))
    monkeypatch.setattr(Designer, "result", result)
    with pytest.raises(Stop):
        d.design_with_solution()
    if out_of_reach:
        assert [c[0] for c in calls] == ["result"] and calls[0][1].endswith(
            f"{said}; the joint NLP not tried: its certificate needs every copy's modes below design.rho_max, and no "
            "gain on the feedback parameters moves the one named")
    else:
        assert [c[0] for c in calls] == ["joint", "result"]
