"""The joint NLP's Hessian of the Lagrangian (:func:`optcycle.optimize.builders.lagrangian_hessian`): CasADi's
exact one but for the lifted sensitivities' second-order terms, and a fraction of its size."""

from __future__ import annotations

import numpy as np

from optcycle.optimize.builders import lagrangian_hessian
from optcycle.optimize.nlp import CycleNLP

from conftest import classic


def _point(nlp, seed: int):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.1, 0.9, nlp.lbx.size)
    p = np.linspace(0.2, 0.7, nlp._nlp["p"].numel())
    return x, p, rng.uniform(-1.0, 1.0, nlp.lbg.size)


def test_the_hessian_is_the_exact_one_but_for_the_lifted_sensitivities(paper_problem):
    """Where the lifted rows' multipliers are zero it equals the solver's own exact Hessian (to rounding); where they
    are not, it leaves their terms out, and only theirs: it equals the exact Hessian with those multipliers zeroed.
    It has fewer than a third of the exact one's instructions."""
    nlp = CycleNLP(classic(paper_problem), robust=False)
    lifted = [f for f in nlp.families if f.lifted]
    assert [f.name for f in lifted] == ["sensitivities"] and lifted[0].stop > lifted[0].start
    assert all(f.structural for f in lifted)
    rows = np.r_[tuple(np.arange(f.start, f.stop) for f in lifted)]
    mine, exact = lagrangian_hessian(nlp._nlp, nlp.families), nlp.solver.get_function("nlp_hess_l")
    x, p, lam = _point(nlp, 0)
    off = lam.copy()
    off[rows] = 0.0
    H, H_exact, H_off = (np.asarray(f(x, p, 0.7, m)) for f, m in ((mine, lam), (exact, lam), (exact, off)))
    assert np.all(np.isfinite(H)) and np.max(np.abs(H)) > 0
    scale = np.max(np.abs(H_exact))
    assert np.max(np.abs(H - H_off)) <= 1e-12 * scale
    assert np.max(np.abs(H - H_exact)) > 1e-6 * scale            # the left-out terms are not nothing here
    assert np.max(np.abs(np.asarray(mine(x, p, 0.7, off)) - H_off)) <= 1e-12 * scale
    assert mine.n_instructions() < exact.n_instructions() / 3

