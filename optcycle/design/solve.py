"""Design a cycle end to end: initial guess, NLP (with a homotopy in the target when needed),
verification, result.

Initial guess: the open-loop fixed point of the problem's own plate parameters, found by Newton on
the simulator, and its simulated orbit for the shooting nodes; for feedback designs a discrete
LQR gain on the scaled ``(A, B)`` of that orbit. The NLP is first solved at the target directly;
if IPOPT fails there, the target inclination is approached from the guess's own inclination by
warm-started solves (steps halved on failure), so an unreachable target ends with the nearest
target that was reached.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..analysis import AnalysisError, fd_jacobian, find_fixed_point
from ..cycle import FeedbackLaw, Plate
from ..problem import PLATE_PARAMS, STATE_NAMES, Problem
from ..result import Result, complex_list
from ..simulate import PhaseError, Simulator
from ..verify import RESIDUAL_TOL, Design, verify
from .guess import free_parameters, random_plate
from .nlp import CycleNLP, Solution, Start

STEP = math.radians(2.5)
MAX_REFINEMENTS = 2
SCREEN = 10
"""Random plate parameters screened per multistart."""
WEAK = 0.1
MIN_STEP = math.radians(0.05)
GUESS_ANGLES_DEG = (5.0, 0.0, 10.0, 15.0, 20.0, -5.0)


class DesignError(RuntimeError):
    """No stable cycle found: the solver failed or the target cannot be reached.

    ``progress`` (0..1) says how far a homotopy got towards the target (to report the best try)."""

    def __init__(self, message: str, progress: float = 0.0) -> None:
        super().__init__(message)
        self.progress = progress


@dataclass
class Designer:
    """A built NLP and simulator for one problem, reusable across targets (warm starts)."""

    problem: Problem
    nlp: CycleNLP
    sim: Simulator
    last: Solution | None = None
    say: Callable[[str], None] | None = None      # progress messages (starts, homotopy steps)

    def _say(self, msg: str) -> None:
        if self.say is not None:
            self.say(msg)

    @classmethod
    def build(cls, problem: Problem, model: str | None = None, open_loop: bool | None = None) -> "Designer":
        if len(free_parameters(problem)) == 0:
            raise DesignError("no plate parameter has design bounds: add `bounds:` to the problem file")
        nlp = CycleNLP(problem, model, open_loop)
        return cls(problem, nlp, Simulator(nlp.cycle))

    # --- starts -----------------------------------------------------------------------------
    def guess(self, theta_target: float, p: Plate | None = None, label: str = "the problem's plate parameters",
              angles_deg: tuple[float, ...] = GUESS_ANGLES_DEG) -> tuple[Start, float]:
        """A start from plate parameters ``p`` (default the problem's): their open-loop fixed point
        near the target (Newton on the simulator) and its orbit, or else one simulated cycle from the
        target. Returns the start and its own inclination."""
        p = p or Plate(*self.problem.plate.values())
        X = self.problem.target.X
        errors = []
        for th in [theta_target] + [math.radians(a) for a in angles_deg]:
            try:
                fp = find_fixed_point(self.sim, p, (th, 0.0, X))
                break
            except AnalysisError as exc:
                errors.append(str(exc))
        else:
            # no fixed point: one simulated cycle from the target as the multiple-shooting start
            s = np.array([theta_target, 0.0, X])
            try:
                rec = self.sim.cycle_map(s, p, strict=False)
            except PhaseError as exc:
                raise DesignError(f"no starting orbit: {label} have no open-loop fixed point near the tried "
                                  f"inclinations ({errors[0]}), and a cycle from the target fails ({exc})") from None
            return Start(p, s, self.nlp.tr.initial_w(rec), how=f"one simulated cycle of {label} from the target"), \
                float(theta_target)
        return Start(p, fp.s, self.nlp.tr.initial_w(fp.record), how=f"open-loop fixed point of {label}"), \
            float(fp.s[0])

    def starts(self, theta: float):
        """Starting points in the order tried (multistart, seeded, so reproducible).

        First the problem's own plate parameters (with feedback: the gain does the stabilising).
        Then random plate parameters inside the bounds: many are screened by the mismatch of one
        simulated cycle from the target, the closest are made starts (their fixed point, or that
        cycle), and these are tried periodic ones first, the least unstable first. Open loop, where
        the design must find a stable plate motion itself, the problem's own start is ranked with them.
        """
        n = self.problem.design.multistarts - 1
        own = None
        try:
            own = self.guess(theta)
        except DesignError:
            pass
        if own is not None and not (self.nlp.open_loop and n > 0):
            yield own
            own = None
        if n <= 0:
            return
        rng = np.random.default_rng(0)
        screened = []
        for i in range(SCREEN * n):
            p = random_plate(self.problem, rng)
            screened.append((self._mismatch(p, theta), i, p))
        ranked = [] if own is None else [((0, self._radius(own[0])), own)]
        for d, i, p in sorted(screened, key=lambda r: r[:2])[:2 * n]:
            if not math.isfinite(d):
                break
            try:
                start = self.guess(theta, p, f"random plate parameters #{i + 1} (seed 0)", angles_deg=())
            except DesignError:
                continue
            periodic = start[0].how.startswith("open-loop fixed point")
            ranked.append(((0, self._radius(start[0])) if periodic else (1, d), start))
        for _, start in sorted(ranked, key=lambda r: r[0])[:n + (own is not None)]:
            yield start

    def _mismatch(self, p: Plate, theta: float) -> float:
        """Scaled distance between the start and the end of one simulated cycle from the target."""
        s = np.array([theta, 0.0, self.problem.target.X])
        try:
            s1 = self.sim.cycle_map(s, p, strict=False).s1
        except PhaseError:
            return math.inf
        return float(np.linalg.norm(((s1 - s) / np.array(self.problem.design.scales.vector()))[:2]))

    def _radius(self, start: Start) -> float:
        """Open-loop spectral radius of the (theta, dtheta) modes at a start (simulator, FD)."""
        try:
            M = fd_jacobian(self.sim, start.s, start.plate)
        except PhaseError:
            return math.inf
        return float(np.max(np.abs(np.linalg.eigvals(M[:2, :2]))))

    # --- solve ------------------------------------------------------------------------------
    def solve(self, theta: float, X: float, warm: Solution | None = None) -> tuple[Solution, str]:
        """Solve at ``(theta, X)``; returns the solution and how it was started."""
        if warm is not None:
            sol = self.nlp.solve(warm.x, (theta, X), lam=(warm.lam_x, warm.lam_g))
            if sol.success:
                return sol, "warm start"
        failures: list[DesignError] = []
        for k, (start, theta0) in enumerate(self.starts(theta), 1):
            self._say(f"start {k}: {start.how}")
            sol = self.nlp.solve(start, (theta, X))
            if sol.success:
                return sol, start.how
            # weaker regularisation first (an easier problem), then polished with the full weights
            sol = self.nlp.solve(start, (theta, X), weights=self._weak)
            if sol.success:
                return self._polish(sol, start.how + " (weak regularisation first)", (theta, X))
            if abs(theta0 - theta) < MIN_STEP:
                failures.append(DesignError(f"IPOPT failed from {start.how}: {_status(sol.status)}"))
                continue
            try:
                sol, how = self._homotopy(start, theta0, theta, X)
            except DesignError as exc:
                failures.append(exc)
                continue
            return self._polish(sol, how, (theta, X))
        if not failures:
            raise DesignError("no starting orbit: neither the problem's plate parameters nor random ones inside "
                              "the bounds have a fixed point near the target")
        best = max(failures, key=lambda e: e.progress)
        raise DesignError(f"{best} ({len(failures)} starting point(s) tried)", best.progress)

    @property
    def _weak(self) -> tuple[float, float]:
        """Regularisation weights of cold solves: a tenth of the problem's (then polished)."""
        return tuple(w * WEAK for w in self.nlp.weights)

    def _polish(self, sol: Solution, how: str, target: tuple[float, float]) -> tuple[Solution, str]:
        """Warm re-solve with the problem's full regularisation weights."""
        polished = self.nlp.solve(sol.x, target, lam=(sol.lam_x, sol.lam_g))
        if polished.success:
            return polished, how
        return sol, how + f" (the polish with the full regularisation weights failed: {_status(polished.status)}; " \
                          f"weights x{WEAK:g})"

    def _homotopy(self, start: Start, theta0: float, theta: float, X: float) -> tuple[Solution, str]:
        """From the start's own inclination to the target by warm-started solves (steps halved on failure)."""
        sol = self.nlp.solve(start, (theta0, X), weights=self._weak)
        if not sol.success:
            raise DesignError(f"IPOPT failed at the starting orbit (theta = {math.degrees(theta0):.3g} deg): "
                              f"{_status(sol.status)}", 0.0)
        reached, step = theta0, math.copysign(STEP, theta - theta0)
        while reached != theta:
            nxt = theta if abs(theta - reached) <= abs(step) else reached + step
            self._say(f"homotopy: theta {math.degrees(nxt):.3g} deg")
            trial = self.nlp.solve(sol.x, (nxt, X), lam=(sol.lam_x, sol.lam_g), weights=self._weak)
            if trial.success:
                sol, reached = trial, nxt
                step = math.copysign(min(abs(step) * 1.5, STEP * 2), step)
            else:
                step /= 2
                if abs(step) < MIN_STEP:
                    raise DesignError(
                        f"target theta = {math.degrees(theta):.4g} deg not reached ({_status(trial.status)}); "
                        f"nearest target reached: theta = {math.degrees(reached):.4g} deg",
                        1.0 - abs(theta - reached) / max(abs(theta - theta0), 1e-12))
        return sol, f"{start.how}, then a homotopy in theta from {math.degrees(theta0):.3g} deg"

    def design(self, theta: float | None = None, X: float | None = None, warm: Solution | None = None,
               verify_cycles: int | None = None, progress=None) -> Result:
        pb = self.problem
        theta = pb.target.theta if theta is None else theta
        X = pb.target.X if X is None else X
        th_max = pb.limits.max_landing_deg
        if abs(math.degrees(theta)) > th_max:
            raise DesignError(
                f"target theta = {math.degrees(theta):.4g} deg cannot be reached: the disk lands at theta*, and "
                f"landings are admitted up to |theta| = {th_max:g} deg (limits.max_landing_deg; the collision map "
                f"needs |theta| < 90 deg); nearest admissible target: theta = {math.copysign(th_max, theta):g} deg")
        t0 = time.perf_counter()
        sol, how = self.solve(theta, X, warm)
        sol, how = self._refine(sol, how, (theta, X))
        wall = time.perf_counter() - t0
        self.last = sol
        return self.result(sol, how, wall, (theta, X), verify_cycles or pb.simulation.cycles, progress)

    def _refine(self, sol: Solution, how: str, target: tuple[float, float]) -> tuple[Solution, str]:
        """Double the Runge-Kutta steps (up to twice) while the simulator finds the NLP's fixed point
        less exact than the verification asks: the NLP's integration error is what it sees."""
        previous = math.inf
        for attempt in range(MAX_REFINEMENTS + 1):
            p, s = Plate(*sol.values["p"]), np.asarray(sol.values["s"], float)
            try:
                residual = float(np.max(np.abs(self.sim.cycle_map(s, p).s1 - s)))
            except PhaseError:
                return sol, how                      # verification will say why
            if residual <= RESIDUAL_TOL / 10 or residual > previous / 4 or attempt == MAX_REFINEMENTS:
                return sol, how                      # exact enough, not an integration error, or enough
            previous = residual
            d = self.problem.discretisation
            finer = {"roll": {"nodes": d.roll.nodes, "steps": 2 * d.roll.steps},
                     "hop": {"nodes": d.hop.nodes, "steps": 2 * d.hop.steps}}
            problem = self.problem.with_changes(discretisation=finer)
            nlp = CycleNLP(problem, self.nlp.cycle.model, self.nlp.open_loop)
            trial = nlp.solve(sol.x, target)          # same variables; more force samples, so no multipliers
            if not trial.success:
                return sol, how
            self.problem, self.nlp, sol = problem, nlp, trial
            how += f"; refined to {2 * d.roll.steps}/{2 * d.hop.steps} steps (fixed-point residual was {residual:.1e})"
        return sol, how

    # --- result -----------------------------------------------------------------------------
    def result(self, sol: Solution, how: str, wall: float, target: tuple[float, float], cycles: int,
               progress=None) -> Result:
        pb, nlp = self.problem, self.nlp
        v = sol.values
        p = Plate(*v["p"])
        s = np.asarray(v["s"], float)
        law = None
        feedback = None
        M_claim = sol.M
        if not nlp.open_loop:
            K = np.asarray(v["K"], float).reshape((len(nlp.fb_params), 3), order="F")
            law = FeedbackLaw(nlp.fb_params, K, s, p)
            feedback = {"parameters": list(nlp.fb_params), "state": list(STATE_NAMES), "K": K.tolist()}
            M_claim = sol.M + sol.B @ K
        ev_all = _sorted(np.linalg.eigvals(M_claim))
        designed = ev_all if law is not None else _sorted(np.linalg.eigvals(sol.M[:2, :2]))
        rho = float(np.max(np.abs(designed)))
        ver = verify(pb, self.sim, Design(p, s, law, M_claim, 3 if law is not None else 2), cycles, progress)
        k = nlp.tr.n_states
        t_lo, t_fl = float(v["w"][k - 2]), float(v["w"][k - 1])
        det = float(np.linalg.det(sol.M[:2, :2]))
        bound = {"sqrt_abs_det": math.sqrt(abs(det))}
        if nlp.cycle.model == "paper":
            bound["abs_cos_theta"] = abs(math.cos(s[0]))
        obj = pb.object
        return Result(
            name=pb.name, model=nlp.cycle.model,
            object={"m": obj.m, "r": obj.r, "rc": obj.rc, "I": obj.inertia, "g": obj.g, "mu": obj.mu},
            plate={**dict(zip(PLATE_PARAMS, map(float, p))), "y1": pb.plate.y1},
            feedback=feedback,
            fixed_point=dict(zip(STATE_NAMES, map(float, s))),
            target={"theta": float(target[0]), "X": float(target[1])},
            events={"t_liftoff": t_lo, "t_flight": t_fl, "dt3": t_lo + t_fl - float(p.dt2)},
            multipliers=complex_list(ev_all), spectral_radius=rho, monodromy=np.asarray(M_claim).tolist(),
            solver={"status": sol.status, "iterations": sol.iterations, "wall_s": wall, "start": how,
                    "objective": pb.design.objective, "ipopt_wall_s": sol.wall_s},
            verification=ver, objective=pb.design.objective, bound=bound,
            problem=pb.model_copy(update={"model": nlp.cycle.model,
                                          "feedback": pb.feedback if law is not None else None,
                                          "target": pb.target.model_copy(update={
                                              "theta_deg": math.degrees(target[0]), "X": target[1]})}
                                  ).model_dump(mode="json"),
        )


def _sorted(ev: np.ndarray) -> np.ndarray:
    return ev[np.argsort(-np.abs(ev), kind="stable")]


def _status(status: str) -> str:
    words = {"Infeasible_Problem_Detected": "IPOPT found the constraints infeasible",
             "Maximum_Iterations_Exceeded": "IPOPT reached its iteration limit",
             "Restoration_Failed": "IPOPT's restoration phase failed (locally infeasible)",
             "Solve_Succeeded": "solved", "Solved_To_Acceptable_Level": "solved to an acceptable level",
             "Invalid_Number_Detected": "IPOPT met an invalid number (NaN/Inf) in the model",
             "Search_Direction_Becomes_Too_Small": "IPOPT's search direction became too small"}
    return words.get(status, status.replace("_", " ").lower())
