"""IPOPT's settings for the joint NLPs (:mod:`.joint`: the plain one, with the corners' cycles shot, with the
medians), each measured where it was set."""

from __future__ import annotations

from typing import Any

from ..problem import Problem
from .builders import ipopt_options

TOL = 1e-8
"""IPOPT's own default tolerance (the problem's ``design.tol`` is for the plate NLP; covariances sum round-off over
hundreds of terms)."""
THETA_MAX_FACT = 10.0
"""IPOPT's filter refuses every trial point whose constraint violation exceeds this factor times ``max(1, its
start's)`` (IPOPT's default: 1e4), in every joint NLP (the plain one, with shot cycles, with the medians). Each starts
from a certified, nearly feasible design; with the default,
at paper -15 deg (2026-12-18) it took a step of length 1.4e3 to a violation of 232, fell into restoration and ended
at its iteration limit twice, where with 10 it solved in 103 iterations to the same optimum (J equal to 7 digits).
At the shipped targets the path is the same (bit for bit: 45 and 19 iterations)."""
MU_INIT = 1e-4
"""The initial barrier: the start is a certified design near the optimum, not a cold guess."""
MAX_ITER = 500
"""IPOPT's iteration limit per joint solve. Measured (2026-12-17): from the nominal design at the paper's target the
joint NLP solved in 343 iterations, past the 300 it had."""
SHOT_MAX_ITER = 1500
"""The iteration limit with the corners' first cycles shot (:attr:`.joint.JointNLP.shots`): at paper 15 deg
(2026-12-17) the ramp reached :data:`MAX_ITER` in every round of its first step, where at this limit it solved
every step (987 iterations in all) and every corner's run survives."""


def options(problem: Problem, shots: int) -> dict[str, Any]:
    """IPOPT's options for a joint NLP: started from a design with its plate on bounds and slacks at zero, so IPOPT
    must not push them inside (bound push and fraction 1e-9), at a small initial barrier (:data:`MU_INIT`), with
    the filter bound :data:`THETA_MAX_FACT` and the iteration limit of its kind (:data:`SHOT_MAX_ITER` with shot
    cycles, else :data:`MAX_ITER`)."""
    return {**ipopt_options(problem), "ipopt.max_iter": SHOT_MAX_ITER if shots else MAX_ITER,
            "ipopt.tol": TOL, "ipopt.constr_viol_tol": 1e-9,
            "ipopt.bound_push": 1e-9,
            "ipopt.bound_frac": 1e-9, "ipopt.mu_init": MU_INIT, "ipopt.theta_max_fact": THETA_MAX_FACT,
            "ipopt.mu_strategy": "monotone", "show_eval_warnings": False}
