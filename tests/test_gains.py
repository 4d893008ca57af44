"""The gain NLP (optcycle.optimize.gains) against independent references: scipy's discrete Lyapunov solver,
the minimum-variance gain of a scalar loop in closed form, chance constraints held or named."""

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from optcycle.optimize import gains as G
from optcycle.optimize import prediction as Pr


def _design(gp, starts):
    """The gain NLP and what the linear model predicts at its gains, as :func:`optcycle.optimize.robust.gains_of`
    gives them."""
    K, Ki, info = G.design(gp, starts)
    return K, Ki, {**info, **Pr.predicted(gp, K, Ki)}


def test_lyapunov_matches_scipy_for_a_stack_of_stable_maps():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(4, 5, 5))
    A /= 1.2 * np.max(np.abs(np.linalg.eigvals(A)), axis=-1)[:, None, None]
    L = rng.normal(size=(4, 5, 5))
    Q = L @ np.swapaxes(L, -1, -2)
    P = G.lyapunov(A, Q)
    for k in range(4):
        assert np.allclose(P[k], solve_discrete_lyapunov(A[k], Q[k]), rtol=1e-10, atol=1e-12)


def _scalar_problem(a: float, b: float, sigma: float, limit: float = 1e9, rho_max: float = 0.99) -> G.GainProblem:
    """One copy whose first state is ``x+ = a x + b (k (x + n))``; the other two decay and see no noise; no
    integral action, no jitter; one limited quantity equal to the first state."""
    A = np.diag([a, 0.5, 0.5])
    B = np.array([[b], [0.0], [0.0]])
    rows = G.Rows(names=["q"], keys=["limits.q"], values=np.array([0.0]), limits=np.array([limit]),
                  Rs=np.array([[1.0, 0.0, 0.0]]), Rp=np.zeros((1, 1)), Rj=np.zeros((1, 0)))
    copy = G.CopyLin(A=A, B=B, B_jit=np.zeros((3, 0)), rows=rows, name="nominal")
    return G.GainProblem(copies=[copy], sigma_noise=np.array([sigma, 0.0, 0.0]), sigma_jitter=np.zeros(0),
                         err_idx=[], scales=np.array([1.0, 1.0, 1.0]), kmax=10.0, rho_max=rho_max, w_gain=0.0)


def test_the_scalar_minimum_variance_gain_mirrors_the_unstable_pole(monkeypatch):
    """Minimising c^2 s^2 / (1 - (a + c)^2) over c = b k puts the closed-loop pole at 1/a (a > 1): the classic
    minimum-variance result, derived by hand (d/dc = 0 gives 1 - a (a + c) = 0)."""
    monkeypatch.setattr(G, "BETA", 0.0)                  # the true variance alone (the barrier is inactive here)
    a, b = 1.2, 0.5
    gp = _scalar_problem(a, b, sigma=0.01)
    k_start = (0.9 - a) / b                              # a stabilising start, closed loop at 0.9
    K, Ki, info = _design(gp, [(np.array([[k_start, 0.0, 0.0]]), np.zeros((1, 0)))])
    assert info["status"] == "Solve_Succeeded"
    assert K[0, 0] == pytest.approx((1 / a - a) / b, rel=1e-6)
    assert info["radii"][0] == pytest.approx(1 / a, rel=1e-6)
    c = b * K[0, 0]
    assert info["sd_theta_deg"][0] == pytest.approx(math.degrees(abs(c) * 0.01 / math.sqrt(1 - (a + c) ** 2)), rel=1e-6)


def test_every_radius_is_certified_below_rho_max():
    """The barrier: with rho_max below the minimum-variance pole (1/a = 0.833) the design sits inside 0.8."""
    a, b = 1.2, 0.5
    gp = _scalar_problem(a, b, sigma=0.01, rho_max=0.8)
    K, _, info = _design(gp, [(np.array([[(0.5 - a) / b, 0.0, 0.0]]), np.zeros((1, 0)))])
    assert info["status"] == "Solve_Succeeded"
    assert max(info["radii"]) < 0.8


def test_a_chance_constraint_moves_the_gain_and_an_impossible_one_is_named():
    a, b, sigma = 1.2, 0.5, 0.01
    free = _scalar_problem(a, b, sigma)
    start = [(np.array([[(0.9 - a) / b, 0.0, 0.0]]), np.zeros((1, 0)))]
    _, _, info_free = _design(free, start)
    sd_free = info_free["rows"][0]["sd"]
    # a limit at 2.5 free spreads: 3 sd must fit, so the design must cut the spread of q
    held = _scalar_problem(a, b, sigma, limit=2.5 * sd_free)
    _, _, info = _design(held, start)
    assert info["status"] == "Solve_Succeeded"
    row = info["rows"][0]
    assert row["value"] + 3 * row["sd"] <= row["limit"] * (1 + 1e-6)
    assert row["sd"] < sd_free
    assert Pr.broken(info) == []
    # a limit no gain can hold (the spread cannot vanish): the design breaks it least and says which
    hopeless = _scalar_problem(a, b, sigma, limit=1e-6 * sd_free)
    _, _, info_h = _design(hopeless, start)
    assert [r["key"] for r in Pr.broken(info_h)] == ["limits.q"]


def test_the_same_data_give_the_same_gains():
    gp = _scalar_problem(1.2, 0.5, 0.01)
    start = [(np.array([[-0.6, 0.0, 0.0]]), np.zeros((1, 0)))]
    K1, _, _ = _design(gp, start)
    K2, _, _ = _design(gp, start)
    assert np.array_equal(K1, K2)


def test_an_unstable_start_is_certified_first(monkeypatch):
    """No start stabilises (k = 0 leaves the pole at 3): the certifying phase moves the bound down from above the
    start's radius until the loop is below rho_max, then the spreads are minimised (the pole at 1/a again)."""
    gp = _scalar_problem(3.0, 0.5, 0.01)
    K, _, info = _design(gp, [(np.zeros((1, 3)), np.zeros((1, 0)))])
    assert info["status"] == "Solve_Succeeded" and "certified below rho_max first" in info["note"]
    assert max(info["radii"]) < gp.rho_max
    monkeypatch.setattr(G, "BETA", 0.0)
    K, _, info = _design(gp, [(np.zeros((1, 3)), np.zeros((1, 0)))])
    assert 3.0 + 0.5 * K[0, 0] == pytest.approx(1 / 3, rel=1e-6)


def test_a_mode_on_the_unit_circle_has_no_covariance_and_no_gain_is_claimed():
    """A map with a multiplier at 1 that the gain cannot reach (as at 0 deg with dx1, dy2): the Lyapunov
    equation has no solution, so the stack gives NaN there (not an exception), and the design says it found none."""
    A = np.stack([np.diag([0.5, 0.5]), np.diag([1.0, 0.5])])
    P = G.lyapunov(A, np.stack([np.eye(2)] * 2))
    assert np.allclose(P[0], np.diag([1 / 0.75, 1 / 0.75])) and np.isnan(P[1]).all()
    gp = _scalar_problem(1.0, 0.0, 0.01)                  # b = 0: the unit mode is out of reach
    _, _, info = _design(gp, [(np.array([[0.1, 0.0, 0.0]]), np.zeros((1, 0)))])
    assert info["status"] == "no stabilising gain found"


def test_the_start_up_cost_is_the_summed_squared_error_of_the_transient():
    """x0^T X x0 with the observability Gramian against the brute-force sum over the cycles of x_k = A^k x0."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3)) * 0.3
    B = rng.normal(size=(3, 2))
    rows = G.Rows(names=[], keys=[], values=np.zeros(0), limits=np.zeros(0), Rs=np.zeros((0, 3)),
                  Rp=np.zeros((0, 2)), Rj=np.zeros((0, 0)))
    copy = G.CopyLin(A=A, B=B, B_jit=np.zeros((3, 0)), rows=rows, ds0=np.array([0.01, -0.1, 0.002]),
                     dq=np.array([0.003, -0.001]))
    gp = G.GainProblem(copies=[copy], sigma_noise=np.ones(3) * 1e-3, sigma_jitter=np.zeros(0), err_idx=[0, 2],
                       scales=np.ones(3), kmax=1.0, rho_max=0.99, transient=30)
    batch = G._Batch(gp)
    for _ in range(200):                                  # gains whose closed loop is stable (fixed seed)
        K, Ki = rng.normal(size=(2, 3)) * 0.1, rng.normal(size=(2, 2)) * 0.1
        Acl, _, Kb, Kib = batch.loops(gp.pack(K, Ki)[None])
        if max(np.abs(np.linalg.eigvals(Acl[0, 0]))) < 0.95:
            break
    cost, in_window = (v[0] for v in batch.startup(0, Acl[:, 0], Kb[:, 0], Kib[:, 0]))
    z = np.linalg.solve(Ki, copy.dq + K @ copy.ds0)          # the copy holds its target with K_i z* = dq + K ds0
    x, total, after = np.concatenate([copy.ds0, -z]), 0.0, 0.0
    for k in range(20000):
        e = x[0] ** 2 / G.SIZES["theta"] ** 2 + x[2] ** 2 / G.SIZES["X"] ** 2
        total, after = total + e, after + (e if k >= gp.transient else 0.0)
        x = Acl[0, 0] @ x
    assert max(np.abs(np.linalg.eigvals(Acl[0, 0]))) < 1
    assert cost == pytest.approx(total, rel=1e-9)
    assert in_window == pytest.approx(after, rel=1e-9) and 0 < in_window < 0.9 * cost


def test_the_predicted_median_adds_the_start_up_left_in_the_monte_carlos_window():
    """predicted(): each copy's start-up in the window (its RMS over cycles transient..cycles-1 against the
    brute-force run) and the medians with and without it."""
    rng = np.random.default_rng(5)
    A = np.diag([0.9, 0.8, 1.0]) + rng.normal(size=(3, 3)) * 0.02
    B = rng.normal(size=(3, 2))
    rows = G.Rows(names=[], keys=[], values=np.zeros(0), limits=np.zeros(0), Rs=np.zeros((0, 3)),
                  Rp=np.zeros((0, 2)), Rj=np.zeros((0, 0)))
    copies = [G.CopyLin(A=A, B=B, B_jit=np.zeros((3, 0)), rows=rows, ds0=np.zeros(3), dq=np.zeros(2), name="nominal"),
              G.CopyLin(A=A, B=B, B_jit=np.zeros((3, 0)), rows=rows, ds0=np.array([0.02, -0.1, 0.003]),
                        dq=np.array([0.002, -0.001]), name="sc1")]
    gp = G.GainProblem(copies=copies, sigma_noise=np.ones(3) * 1e-3, sigma_jitter=np.zeros(0), err_idx=[0, 2],
                       scales=np.ones(3), kmax=1.0, rho_max=0.99, transient=10, cycles=60, weights=[0.75, 0.25])
    from scipy.linalg import solve_discrete_are

    Aa = np.block([[A, np.zeros((3, 2))], [G.selector([0, 2]), np.eye(2)]])
    Ba = np.vstack([B, np.zeros((2, 2))])
    S = solve_discrete_are(Aa, Ba, np.eye(5), np.eye(2))             # LQR: gains whose closed loop is stable
    Kaug = -np.linalg.solve(np.eye(2) + Ba.T @ S @ Ba, Ba.T @ S @ Aa)
    K, Ki = Kaug[:, :3], Kaug[:, 3:]
    Acl = G._Batch(gp).loops(gp.pack(K, Ki)[None])[0][0, 0]
    assert np.allclose(Acl, Aa + Ba @ Kaug) and max(np.abs(np.linalg.eigvals(Acl))) < 1
    info = Pr.predicted(gp, K, Ki)
    z = np.linalg.solve(Ki, copies[1].dq + K @ copies[1].ds0)
    x, sq = np.concatenate([copies[1].ds0, -z]), []
    for k in range(gp.cycles):
        if k >= gp.transient:
            sq.append(x ** 2)
        x = Acl @ x
    rms = np.sqrt(np.mean(sq, axis=0))
    assert info["startup_theta_deg"][0] == 0.0 and info["startup_X"][0] == 0.0      # the nominal copy starts on it
    assert info["startup_theta_deg"][1] == pytest.approx(np.degrees(rms[0]), rel=1e-3)
    assert info["startup_X"][1] == pytest.approx(rms[2], rel=1e-3)
    sd, su = np.array(info["sd_theta_deg"]), np.array(info["startup_theta_deg"])
    steady = Pr.mixture_median([0.75, 0.25], sd)
    assert info["steady_median_theta_deg"] == pytest.approx(steady, rel=1e-12)
    assert info["median_theta_deg"] == pytest.approx(Pr.mixture_median([0.75, 0.25], np.hypot(sd, su)), rel=1e-12)
    assert info["median_theta_deg"] > 1.01 * steady


def test_the_mixture_median_is_the_median_of_the_copies_pooled_draws():
    """mixture_median(): the median of |e| over draws pooled from the copies' Gaussians (a sample of 400,000), where
    one Gaussian of the mean variance is off; one copy gives MEDIAN times its spread; a noiseless copy counts as
    zero error; an unstable copy (an infinite spread) gives inf."""
    rng = np.random.default_rng(11)
    shares, sds = np.array([2 / 3, 0.2, 0.1, 1 / 30]), np.array([0.55, 1.33, 0.8, 0.0])
    n = 400_000
    copy = rng.choice(len(shares), size=n, p=shares)
    draws = np.abs(rng.normal(size=n) * sds[copy])
    pooled = float(np.median(draws))
    assert Pr.mixture_median(shares, sds) == pytest.approx(pooled, rel=5e-3)
    one_gaussian = Pr.MEDIAN * np.sqrt(np.sum(shares * sds ** 2))
    assert abs(one_gaussian / pooled - 1) > 0.03                # the rule it replaces misses by more than the sample
    assert Pr.mixture_median([1.0], [0.3]) == pytest.approx(Pr.MEDIAN * 0.3, rel=1e-4)
    assert Pr.mixture_median([0.5, 0.5], [0.0, 0.0]) == 0.0
    # half the runs or more without spread: the median is zero (paper 0 deg, 2026-12-18: the root search had no
    # bracket and the design stopped on an internal error); just under half: the others' spread sets it
    assert Pr.mixture_median([2 / 3, 1 / 3], [0.0, 0.4]) == 0.0
    below = Pr.mixture_median([0.49, 0.51], [0.0, 0.4])
    assert 0 < below < 0.4 and 0.51 * math.erf(below / (math.sqrt(2) * 0.4)) == pytest.approx(0.01, rel=1e-6)
    assert Pr.mixture_median([0.9, 0.1], [0.3, np.inf]) == np.inf


def test_backed_off_limits_leave_room_for_the_predicted_spread():
    import optcycle
    from optcycle.optimize.robust import backed_off

    pb = optcycle.load_problem()
    info = {"rows": [{"copy": "sc1", "quantity": "hop_accel", "key": "limits.accel", "value": 390.0, "sd": 10.0,
                      "limit": pb.limits.accel},
                     {"copy": "sc2", "quantity": "hop_speed", "key": "limits.speed", "value": 1.0, "sd": 0.1,
                      "limit": pb.limits.speed}]}
    tighter = backed_off(pb, info)
    # 390 + 3 x 10 = 420 is 20 beyond 400: the NLP's limit moves down by 1.05 x 20; the speed row holds
    assert tighter.limits.accel == pytest.approx(pb.limits.accel - 21.0)
    assert tighter.limits.speed == pb.limits.speed
    assert backed_off(pb, {"rows": info["rows"][1:]}) is None


def test_the_rank_test_finds_a_multiplier_no_declared_parameter_reaches():
    """As at 0 deg with dx1, dy2: the position is neutral, two integrators sit at 1, and one corrected parameter
    has no effect (a null column): [I - A, B] loses rank at z = 1; a parameter that moves the state restores it.
    Each input is a column of its own size: normalising columns one by one would blow a null column up."""
    from optcycle.optimize.robust import _rank_deficient

    A = np.array([[-1.56, 0.91, 0, 0, 0], [-0.35, -0.44, 0, 0, 0], [-2.2, 0.8, 1, 0, 0], [1, 0, 0, 1, 0],
                  [0, 0, 1, 0, 1.0]])
    B = np.array([[175.0, 1e-50], [54.0, 0.0], [652.0, 0.0], [0, 0], [0, 0]])
    assert _rank_deficient(A, B, 1.0)
    assert not _rank_deficient(A, np.hstack([B, [[1.0], [-3.0], [0.5], [0], [0]]]), 1.0)
    assert not _rank_deficient(A, B, -1.0)


def test_lyapunov_of_a_scalar_map_is_q_over_one_minus_a_squared():
    """P = a P a + q: P = q / (1 - a^2), for a stack of scalars at once (a 1 x 1 map each)."""
    a = np.array([0.0, 0.5, -0.9, 0.99])
    P = G.lyapunov(a[:, None, None], np.full((4, 1, 1), 2.0))
    np.testing.assert_allclose(P[:, 0, 0], 2.0 / (1 - a**2), rtol=1e-12)


def test_the_closed_loop_map_is_the_documented_block_matrix():
    """[[A + B K, B K_i], [C, I]] with C selecting theta and X (docs/model.md section 5), numbers by hand."""
    A = np.diag([0.5, 0.6, 1.0])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    K = np.array([[-0.1, 0.0, 0.0], [0.0, 0.0, -0.2]])
    Ki = np.array([[0.01, 0.0], [0.0, 0.02]])
    np.testing.assert_array_equal(G.selector([0, 2]), [[1, 0, 0], [0, 0, 1]])
    expect = np.array([[0.4, 0, 0, 0.01, 0], [0, 0.6, 0, 0, 0], [0, 0, 0.8, 0, 0.02], [1, 0, 0, 1, 0],
                       [0, 0, 1, 0, 1]])
    np.testing.assert_allclose(G.closed_map(A, B, K, Ki, [0, 2]), expect, rtol=0, atol=1e-15)
    np.testing.assert_allclose(G.closed_map(A, B, K, None, []), expect[:3, :3], rtol=0, atol=1e-15)


def test_predicted_spread_of_a_scalar_loop_is_the_steady_state_variance():
    """x+ = (a + c) x + c n, c = b k: var x = c^2 s^2 / (1 - (a + c)^2); the radius is |a + c|; the limited
    quantity (the state itself) has that spread, in rad."""
    a, b, sigma, k = 1.2, 0.5, 0.01, -1.0
    c = b * k
    out = Pr.predicted(_scalar_problem(a, b, sigma), np.array([[k, 0.0, 0.0]]), np.zeros((1, 0)))
    sd = abs(c) * sigma / math.sqrt(1 - (a + c) ** 2)
    assert out["radii"] == [pytest.approx(abs(a + c), rel=1e-12)]
    assert out["sd_theta_deg"] == [pytest.approx(math.degrees(sd), rel=1e-10)]
    assert out["rows"][0]["sd"] == pytest.approx(sd, rel=1e-10)
    unstable = Pr.predicted(_scalar_problem(a, b, sigma), np.zeros((1, 3)), np.zeros((1, 0)))
    assert unstable["sd_theta_deg"] == [math.inf] and unstable["rows"] == []


def test_predicted_spreads_with_integral_action_and_jitter_match_scipy():
    """docs/model.md section 9 built by hand: A_cl, G_n = [[B K], [C]], G_j = [[B_jit], [0]], W, and P from scipy's
    Lyapunov solver; a row's variance through [R_s + R_p K, R_p K_i] plus the noise through R_p K and the jitter."""
    rng = np.random.default_rng(5)
    A, B, Bj = rng.normal(size=(3, 3)) * 0.3, rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    Rs, Rp, Rj = rng.normal(size=(1, 3)), rng.normal(size=(1, 2)), rng.normal(size=(1, 2))
    rows = G.Rows(names=["q"], keys=["limits.q"], values=np.array([0.1]), limits=np.array([1.0]), Rs=Rs, Rp=Rp, Rj=Rj)
    sn, sj = np.array([0.01, 0.1, 0.001]), np.array([1e-3, 1e-4])
    gp = G.GainProblem(copies=[G.CopyLin(A=A, B=B, B_jit=Bj, rows=rows)], sigma_noise=sn, sigma_jitter=sj,
                       err_idx=[0, 2], scales=np.ones(3), kmax=10.0, rho_max=0.99)
    C = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    for _ in range(500):                                   # gains whose closed loop is stable (fixed seed)
        K, Ki = rng.normal(size=(2, 3)) * 0.2, rng.normal(size=(2, 2)) * 0.05
        Acl = np.block([[A + B @ K, B @ Ki], [C, np.eye(2)]])
        if max(abs(np.linalg.eigvals(Acl))) < 0.95:
            break
    Gn, Gj = np.vstack([B @ K, C]), np.vstack([Bj, np.zeros((2, 2))])
    P = solve_discrete_lyapunov(Acl, Gn @ np.diag(sn**2) @ Gn.T + Gj @ np.diag(sj**2) @ Gj.T)
    H = np.hstack([Rs + Rp @ K, Rp @ Ki])
    var = (H @ P @ H.T + (Rp @ K) @ np.diag(sn**2) @ (Rp @ K).T + Rj @ np.diag(sj**2) @ Rj.T)[0, 0]
    out = Pr.predicted(gp, K, Ki)
    assert out["radii"][0] == pytest.approx(max(abs(np.linalg.eigvals(Acl))), rel=1e-12)
    assert out["sd_theta_deg"][0] == pytest.approx(math.degrees(math.sqrt(P[0, 0])), rel=1e-9)
    assert out["sd_X"][0] == pytest.approx(math.sqrt(P[2, 2]), rel=1e-9)
    assert out["rows"][0]["sd"] == pytest.approx(math.sqrt(var), rel=1e-9)
