"""The stability objectives: characteristic polynomial, strict Schur-Cohn, smoothed radius."""

import casadi as ca
import numpy as np
import pytest

from optcycle.optimize import objectives as ob

rng = np.random.default_rng(7)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_charpoly_matches_numpy(n):
    for _ in range(20):
        M = rng.normal(size=(n, n))
        c = [float(v) for v in ob.charpoly(ca.DM(M))]
        expected = np.poly(M)[::-1][:n]              # low order first, monic
        np.testing.assert_allclose(c, expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3])
def test_reflection_coefficients_equal_jury_and_roots(n):
    """|k_j| < 1 for all j  <=>  Jury margins > 0  <=>  all roots inside the unit circle, on a sample that
    has plenty of both (so a test that always said "inside" or always "outside" would fail)."""
    seen = {True: 0, False: 0}
    for _ in range(2000):
        roots = rng.uniform(0.2, 1.6, n) * np.exp(1j * rng.uniform(0, np.pi, n))
        if n == 3:
            roots = np.array([roots[0], np.conj(roots[0]), roots[1].real])
        else:
            roots = np.array([roots[0], np.conj(roots[0])]) if rng.random() < 0.5 else roots.real
        c = np.real(np.poly(roots))[::-1][:n]
        inside = np.max(np.abs(roots)) < 1
        sc = all(abs(k) < 1 for k in ob.reflection_coefficients(list(c)))
        jury = bool(np.all(ob.jury_margins(c) > 0))
        assert sc == inside == jury, (roots, c)
        seen[bool(inside)] += 1
    assert min(seen.values()) > 200, seen


def _min_gamma(M: np.ndarray, margin: float) -> float:
    """Solve the tiny NLP: min gamma s.t. strict lifted Schur-Cohn on a fixed M."""
    g = ca.SX.sym("g")
    lifted = ob.schur_cohn(ca.DM(M), g, margin)
    x = ca.vertcat(g, *[v for _, v, _, _ in lifted.variables])
    lbx = [1e-3] + [lb for _, _, lb, _ in lifted.variables]
    ubx = [10.0] + [ub for _, _, _, ub in lifted.variables]
    rho = max(abs(np.linalg.eigvals(M)))
    x0 = [rho * 1.5] + ob.schur_cohn_start(M, rho * 1.5, margin)
    S = ca.nlpsol("s", "ipopt", {"x": x, "f": g, "g": ca.vertcat(*lifted.equalities)},
                  {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12})
    sol = S(x0=x0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    assert S.stats()["success"]
    return float(sol["x"][0])


@pytest.mark.parametrize("n", [2, 3])
def test_strict_schur_cohn_puts_roots_strictly_inside(n):
    """The smallest admitted gamma lies strictly above the spectral radius, and close to it."""
    for _ in range(5):
        M = rng.normal(size=(n, n)) * 0.5
        rho = max(abs(np.linalg.eigvals(M)))
        gamma = _min_gamma(M, 1e-3)
        assert gamma > rho * (1 + 1e-5)
        assert gamma < rho * 1.05


def test_non_strict_bounds_would_admit_the_circle():
    """With margin -> 0 the optimum approaches the spectral radius itself (the strictness matters)."""
    M = np.array([[0.0, 1.0], [-0.81, 0.0]])            # roots +-0.9j
    assert _min_gamma(M, 1e-3) > 0.9 * (1 + 4e-4)
    assert _min_gamma(M, 1e-8) == pytest.approx(0.9, rel=1e-6)


def test_smoothed_radius_penalises_non_normality():
    normal = np.diag([0.5, 0.3])
    skew = np.array([[0.5, 50.0], [0.0, 0.3]])           # same eigenvalues, strongly non-normal
    r_n = ob.smoothed_radius_value(normal, 0.01)
    r_s = ob.smoothed_radius_value(skew, 0.01)
    assert 0.5 < r_n < 0.52
    assert r_s > r_n + 0.2
    assert ob.smoothed_radius_value(normal, 1e-5) == pytest.approx(0.5, rel=1e-3)


def _min_gamma_stein(M: np.ndarray, eps: float) -> float:
    """The tiny NLP of the Stein form: min gamma s.t. P - (M/g)^T P (M/g) = I, P = L L^T, eps tr P <= 1."""
    g = ca.SX.sym("g")
    lifted = ob.smoothed_radius(ca.DM(M), g, eps)
    x = ca.vertcat(g, *[v for _, v, _, _ in lifted.variables])
    lbx = [1e-3] + [lb for _, _, lb, _ in lifted.variables]
    ubx = [10.0] + [ub for _, _, _, ub in lifted.variables]
    g0 = ob.smoothed_radius_value(M, eps) * 1.2
    x0 = [g0] + ob.smoothed_start(M, g0)
    cons = ca.vertcat(*lifted.equalities, *[e for e, _, _ in lifted.inequalities])
    lbg = [0.0] * len(lifted.equalities) + [lo for _, lo, _ in lifted.inequalities]
    ubg = [0.0] * len(lifted.equalities) + [hi for _, _, hi in lifted.inequalities]
    S = ca.nlpsol("s", "ipopt", {"x": x, "f": g, "g": cons},
                  {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12})
    sol = S(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert S.stats()["success"]
    return float(sol["x"][0])


@pytest.mark.parametrize("M", [np.diag([0.5, 0.3]), np.array([[0.5, 3.0], [0.0, 0.3]]),
                               np.array([[0.2, -0.9, 0.1], [0.8, 0.1, 0.0], [0.05, 0.3, -0.4]])],
                         ids=["normal", "non-normal", "3x3"])
def test_stein_form_minimises_to_the_smoothed_radius(M):
    """The NLP's Stein-equation objective reaches the smoothed spectral radius computed by bisection
    (and so lies above the spectral radius, more so the more non-normal the map)."""
    eps = 0.01
    gamma = _min_gamma_stein(M, eps)
    assert gamma == pytest.approx(ob.smoothed_radius_value(M, eps), rel=1e-6)
    assert gamma > max(abs(np.linalg.eigvals(M)))


def test_objectives_are_registered_by_name():
    """Adding an objective is an entry in the registry; the problem schema accepts exactly those names."""
    from optcycle.problem import DesignSpec
    from optcycle.problem.schema import OBJECTIVE_NAMES

    assert set(ob.OBJECTIVES) == {"jury", "smoothed", "bound"}
    assert tuple(ob.OBJECTIVES) == OBJECTIVE_NAMES          # the names the schema holds, in the registry's order
    for name in ob.OBJECTIVES:
        assert DesignSpec(objective=name).objective == name
    with pytest.raises(ValueError, match="unknown objective; choose one of jury, smoothed, bound"):
        DesignSpec(objective="lyapunov")
