"""The physics, written out by hand and compared with optcycle's CasADi expressions.

Every reference expression here is the article's (Aoyama et al. 2017) or docs/model.md's, typed in
plain Python; optcycle is only called to evaluate the expression under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from optcycle.cycle import Cycle
from optcycle.physics import PaperDynamics, RigidDynamics
from optcycle.plates import PEAK_ACCEL, PEAK_SPEED, end, motion, peaks, straight_quintic
from optcycle.problem import ObjectSpec

from handcalc import eq7, eq18, p_acc, p_pos, p_vel, rigid_thdd

RTOL = 1e-12
N_POINTS = 60


def quintic(t, T, D):
    """optcycle's primitive along one axis: position, velocity, acceleration."""
    (x, _), (v, _), (a, _) = motion(straight_quintic(T, D, 0.0), t)
    return x, v, a


def plate_vector(cyc, **values) -> np.ndarray:
    """The cycle family's parameter vector with some values set (the others: the shipped plate's)."""
    return cyc.plate(cyc.problem.plate.values()).replace(**values).vector()


def random_object(rng, rc=None) -> ObjectSpec:
    m = rng.uniform(0.05, 2.0)
    r = rng.uniform(0.01, 0.2)
    return ObjectSpec(m=m, r=r, rc=rng.uniform(0.0, 0.95) * r if rc is None else rc,
                      I=rng.uniform(0.1, 1.0) * m * r**2, g=rng.uniform(1.0, 20.0))


def close(a, b, scale, rtol=RTOL):
    return abs(a - b) <= rtol * max(abs(scale), 1e-300)


@pytest.fixture()
def rng():
    """A fresh generator per test: each test sees the same points whatever else runs."""
    return np.random.default_rng(20170523)


@pytest.fixture(scope="module")
def objects():
    """Random disks (mass, radius, offset, inertia about G, gravity)."""
    gen = np.random.default_rng(2017)
    return [random_object(gen) for _ in range(6)]


# --- the paper model, symbol for symbol -------------------------------------------------------------

def test_eq7_roll_contact_accel(rng, objects):
    """Eq. 7: the roll's theta'' with a horizontal plate acceleration only."""
    for obj in objects:
        dyn = PaperDynamics(obj)
        for _ in range(N_POINTS):
            th, w, Xdd = rng.uniform(-1.5, 1.5), rng.uniform(-30, 30), rng.uniform(-400, 400)
            out = np.asarray(dyn.f_contact([th, w], [Xdd, 0.0])).ravel()
            ref, scale = eq7(th, Xdd, obj.m, obj.r, obj.rc, obj.inertia, obj.g)
            assert out[0] == w
            assert close(out[1], ref, scale), (obj, th, Xdd, out[1], ref)


def test_eq7_through_cycle_roll_law(paper_problem, rng, objects):
    """Eq. 7 with the roll's quintic plate law, through ``Cycle.ode["roll"]``."""
    for obj in objects[:3]:
        cyc = Cycle(paper_problem.with_changes(object=obj.model_dump()), "paper")
        for _ in range(N_POINTS):
            dt1, dx1 = rng.uniform(0.05, 0.3), rng.uniform(-0.06, 0.06)
            t, th, w = rng.uniform(0, dt1), rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)
            out = np.asarray(cyc.ode["roll"]([th, w], t, plate_vector(cyc, dt1=dt1, dx1=dx1))).ravel()
            ref, scale = eq7(th, p_acc(t, dt1, dx1), obj.m, obj.r, obj.rc, obj.inertia, obj.g)
            assert close(out[1], ref, scale)


def test_eq18_hop_contact_accel(paper_problem, rng, objects):
    """Eq. 18: a = p''(t, dt2, D) along phi = atan2(dy2, dx2), D = |(dx2, dy2)|, through ``Cycle.ode``."""
    for obj in objects[:4]:
        cyc = Cycle(paper_problem.with_changes(object=obj.model_dump()), "paper")
        for _ in range(N_POINTS):
            dt2, dx2, dy2 = rng.uniform(0.02, 0.06), rng.uniform(-0.02, 0.02), rng.uniform(0.02, 0.08)
            D, phi = math.hypot(dx2, dy2), math.atan2(dy2, dx2)
            t, th, w = rng.uniform(0, dt2), rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)
            a = p_acc(t, dt2, D)                     # signed: negative while the plate decelerates
            out = np.asarray(cyc.ode["hop"]([th, w], t, plate_vector(cyc, dt2=dt2, dx2=dx2, dy2=dy2))).ravel()
            ref, scale = eq18(th, a, phi, obj.m, obj.r, obj.rc, obj.inertia, obj.g)
            assert out[0] == w
            assert close(out[1], ref, scale), (t, th, out[1], ref)


def test_eq18_components_are_plate_axes(rng, objects):
    """Eq. 18 with Xs'' = a cos(phi), Ys'' = a sin(phi) given directly as the plate's acceleration."""
    for obj in objects:
        dyn = PaperDynamics(obj)
        for _ in range(N_POINTS):
            th, a, phi = rng.uniform(-1.5, 1.5), rng.uniform(-400, 400), rng.uniform(-math.pi, math.pi)
            out = float(dyn.f_contact([th, 0.0], [a * math.cos(phi), a * math.sin(phi)])[1])
            ref, scale = eq18(th, a, phi, obj.m, obj.r, obj.rc, obj.inertia, obj.g)
            assert close(out, ref, scale)


def test_eq37_collision(rng, objects):
    """Eq. 37: theta+ = theta-, dtheta+ = dtheta- cos^2(theta-)."""
    for obj in objects:
        dyn = PaperDynamics(obj)
        for _ in range(N_POINTS):
            y = rng.uniform(-1, 1, 6) * [1.5, 30, 1, 1, 5, 5]
            out = np.asarray(dyn.f_impact(y)).ravel()
            assert out[0] == y[0]
            assert close(out[1], y[1] * math.cos(y[0]) ** 2, abs(y[1]))


@pytest.mark.parametrize("model", [PaperDynamics, RigidDynamics])
def test_eq25_27_flight_is_ballistic(model, rng, objects):
    """Eqs. 25-27: x'' = 0, y'' = -g, theta'' = 0 (the paper's centre, the rigid model's G)."""
    for obj in objects:
        dyn = model(obj)
        for _ in range(N_POINTS):
            y = rng.uniform(-1, 1, 6) * [1.5, 30, 1, 1, 5, 5]
            out = np.asarray(dyn.f_flight(y)).ravel()
            np.testing.assert_array_equal(out, [y[1], 0.0, y[4], y[5], 0.0, -obj.g])


def test_paper_contact_forces(rng, objects):
    """N = m (g + Ys''), f = m (Xs'' + r theta'') with theta'' from Eq. 18."""
    for obj in objects:
        dyn = PaperDynamics(obj)
        m, r = obj.m, obj.r
        for _ in range(N_POINTS):
            th, w = rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)
            Xdd, Ydd = rng.uniform(-400, 400, 2)
            N, f = (float(v) for v in dyn.f_forces([th, w], [Xdd, Ydd]))
            thdd, th_scale = eq18(th, math.hypot(Xdd, Ydd), math.atan2(Ydd, Xdd), m, r, obj.rc, obj.inertia, obj.g)
            assert close(N, m * (obj.g + Ydd), m * (obj.g + abs(Ydd)))
            assert close(f, m * (Xdd + r * thdd), m * (abs(Xdd) + r * th_scale))


# --- rigid model against the paper model ---------------------------------------------------------------

def test_rigid_equals_paper_when_rc_is_zero(rng):
    """rc = 0: the rigid contact dynamics and forces coincide with the paper's, bit for bit."""
    for _ in range(6):
        obj = random_object(rng, rc=0.0)
        pap, rig = PaperDynamics(obj), RigidDynamics(obj)
        for _ in range(N_POINTS):
            q = [rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)]
            acc = rng.uniform(-400, 400, 2)
            np.testing.assert_array_equal(np.asarray(rig.f_contact(q, acc)), np.asarray(pap.f_contact(q, acc)))
            for a, b in zip(rig.f_forces(q, acc), pap.f_forces(q, acc)):
                assert float(a) == float(b)


def test_rigid_contact_accel_is_the_lagrangian(rng, objects):
    """Rigid theta'' = the rolling Lagrangian's (inertia about the contact point, centripetal term)."""
    for obj in objects:
        dyn = RigidDynamics(obj)
        for _ in range(N_POINTS):
            th, w = rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)
            Xdd, Ydd = rng.uniform(-400, 400, 2)
            out = float(dyn.f_contact([th, w], [Xdd, Ydd])[1])
            ref, scale = rigid_thdd(th, w, Xdd, Ydd, obj.m, obj.r, obj.rc, obj.inertia, obj.g)
            assert close(out, ref, scale)


def test_rigid_minus_paper_is_inertia_and_centripetal_only(rng, objects):
    """J th''_rigid + m r rc sin(th) th'^2 == (I + m r^2) th''_paper: the right-hand sides coincide."""
    for obj in objects:
        pap, rig = PaperDynamics(obj), RigidDynamics(obj)
        m, r, rc, I = obj.m, obj.r, obj.rc, obj.inertia
        for _ in range(N_POINTS):
            th, w = rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)
            acc = rng.uniform(-400, 400, 2)
            J = I + m * (r**2 + rc**2 - 2 * r * rc * math.cos(th))
            lhs = J * float(rig.f_contact([th, w], acc)[1]) + m * r * rc * math.sin(th) * w**2
            rhs = (I + m * r**2) * float(pap.f_contact([th, w], acc)[1])
            scale = m * rc * (obj.g + abs(acc[1])) + m * abs(acc[0]) * (r + rc) + m * r * rc * w**2
            assert close(lhs, rhs, scale)
            # the inertia difference is exactly docs/model.md's m rc^2 - 2 m r rc cos(theta)
            assert close(float(rig.contact_inertia(th)) - (I + m * r**2), m * rc**2 - 2 * m * r * rc * math.cos(th),
                         I + m * r**2)


def test_inertia_ratio_at_upright_for_the_paper_disk(paper_problem):
    """(I + m r^2) / J(0) = 1.5 / (0.5 + (1 - rc/r)^2) for I = m r^2/2: 2.27 for rc/r = 0.6."""
    obj = paper_problem.object
    m, r, rc, I = obj.m, obj.r, obj.rc, obj.inertia
    assert I == pytest.approx(0.5 * m * r**2, rel=1e-15)
    J0 = float(RigidDynamics(obj).contact_inertia(0.0))
    assert J0 == pytest.approx(I + m * (r - rc) ** 2, rel=1e-14)
    ratio = (I + m * r**2) / J0
    assert ratio == pytest.approx(1.5 / (0.5 + (1 - rc / r) ** 2), rel=1e-14)
    assert ratio == pytest.approx(2.2727, abs=1e-4)          # docs/model.md section 4: about 2.27 times


def test_rigid_contact_forces_are_newton_on_G(rng, objects):
    """Rigid f, N = m (plate accel + G's accel relative to the plate) + (0, m g)."""
    for obj in objects:
        dyn = RigidDynamics(obj)
        m, r, rc = obj.m, obj.r, obj.rc
        for _ in range(N_POINTS):
            th, w = rng.uniform(-1.5, 1.5), rng.uniform(-30, 30)
            Xdd, Ydd = rng.uniform(-400, 400, 2)
            a, a_scale = rigid_thdd(th, w, Xdd, Ydd, m, r, rc, obj.inertia, obj.g)
            # G relative to the plate: (r th - rc sin th, r - rc cos th), differentiated twice
            xdd = (r - rc * math.cos(th)) * a + rc * math.sin(th) * w**2
            ydd = rc * math.sin(th) * a + rc * math.cos(th) * w**2
            N, f = (float(v) for v in dyn.f_forces([th, w], [Xdd, Ydd]))
            scale = m * (obj.g + abs(Xdd) + abs(Ydd) + (r + rc) * (abs(a) + a_scale) + rc * w**2)
            assert close(f, m * (Xdd + xdd), scale)
            assert close(N, m * (obj.g + Ydd + ydd), scale)


# --- rigid impact: angular momentum about the contact point ------------------------------------------

def _L_contact(I, m, r, rc, th, dth, G, vG):
    """Angular momentum about P = C - (0, r), counter-clockwise positive (omega = -dtheta)."""
    C = G + rc * np.array([math.sin(th), math.cos(th)])
    P = C - np.array([0.0, r])
    d = G - P
    terms = (I * -dth, m * d[0] * vG[1], -m * d[1] * vG[0])
    return sum(terms), sum(abs(x) for x in terms)


def _rolling_vG(r, rc, th, dth):
    """G's velocity when the disk rolls on a resting plate: v_C + omega x (G - C)."""
    omega = -dth
    GC = -rc * np.array([math.sin(th), math.cos(th)])
    return np.array([r * dth, 0.0]) + omega * np.array([-GC[1], GC[0]])


def test_rigid_impact_conserves_angular_momentum_about_contact(rng, objects):
    """Inelastic no-slip impact: L about the contact point before = after (post state rolling)."""
    for obj in objects:
        dyn = RigidDynamics(obj)
        m, r, rc, I = obj.m, obj.r, obj.rc, obj.inertia
        for _ in range(N_POINTS):
            th, dth = rng.uniform(-1.4, 1.4), rng.uniform(-30, 30)
            G, vG = rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2)
            out = np.asarray(dyn.f_impact([th, dth, *G, *vG])).ravel()
            assert out[0] == th
            L0, s0 = _L_contact(I, m, r, rc, th, dth, G, vG)
            L1, s1 = _L_contact(I, m, r, rc, th, out[1], G, _rolling_vG(r, rc, th, out[1]))
            assert close(L1, L0, max(s0, s1))


def test_rigid_impact_keeps_pure_rolling(rng, objects):
    """A disk that already moves as if rolling keeps its dtheta through the impact."""
    for obj in objects:
        dyn = RigidDynamics(obj)
        for _ in range(N_POINTS):
            th, dth = rng.uniform(-1.4, 1.4), rng.uniform(-30, 30)
            G = rng.uniform(-1, 1, 2)
            vG = _rolling_vG(obj.r, obj.rc, th, dth)
            out = np.asarray(dyn.f_impact([th, dth, *G, *vG])).ravel()
            assert close(out[1], dth, abs(dth))


# --- analytic special cases --------------------------------------------------------------------------

@pytest.mark.parametrize("model", [PaperDynamics, RigidDynamics])
def test_no_restoring_torque_without_offset(model, rng):
    """rc = 0: a plate that does not accelerate sideways gives theta'' = 0 at every theta."""
    for _ in range(6):
        obj = random_object(rng, rc=0.0)
        dyn = model(obj)
        for _ in range(N_POINTS):
            q = [rng.uniform(-math.pi, math.pi), rng.uniform(-30, 30)]
            assert float(dyn.f_contact(q, [0.0, 0.0])[1]) == 0.0
            assert float(dyn.f_contact(q, [0.0, rng.uniform(-400, 400)])[1]) == 0.0


def test_restoring_torque_sign(paper_problem):
    """rc > 0 on a resting plate: gravity turns the disk back to upright (theta'' opposes theta)."""
    for dyn in (PaperDynamics(paper_problem.object), RigidDynamics(paper_problem.object)):
        for th in (-1.0, -0.1, 0.1, 1.0):
            assert np.sign(float(dyn.f_contact([th, 0.0], [0.0, 0.0])[1])) == -np.sign(th)
        assert float(dyn.f_contact([0.0, 0.0], [0.0, 0.0])[1]) == 0.0


def test_quintic_matches_the_polynomial(rng):
    """optcycle's quintic is p = D (10 s^3 - 15 s^4 + 6 s^5) and its two derivatives."""
    for _ in range(N_POINTS):
        T, D = rng.uniform(0.01, 1.0), rng.uniform(-1.0, 1.0)
        t = rng.uniform(0, T)
        pos, vel, acc = quintic(t, T, D)
        assert close(pos, p_pos(t, T, D), abs(D))
        assert close(vel, p_vel(t, T, D), 30 * abs(D) / T)
        assert close(acc, p_acc(t, T, D), 180 * abs(D) / T**2)


def test_quintic_boundary_values_and_peaks():
    """p(0) = 0, p(T) = D, rest and zero acceleration at both ends; peaks 1.875 D/T, 10/sqrt(3) D/T^2."""
    T, D = 0.03, 0.0497
    for t, expect in ((0.0, (0.0, 0.0, 0.0)), (T, (D, 0.0, 0.0))):
        got = quintic(t, T, D)
        for g_, e_, sc in zip(got, expect, (D, D / T, D / T**2)):
            assert abs(g_ - e_) <= 1e-14 * sc
    t = np.linspace(0.0, T, 400_001)
    _, vel, acc = quintic(t, T, D)
    assert vel.max() == pytest.approx(1.875 * D / T, rel=1e-9)
    assert np.abs(acc).max() == pytest.approx(10 / math.sqrt(3) * D / T**2, rel=1e-9)
    assert acc.max() == pytest.approx(-acc.min(), rel=1e-9)    # accelerate and brake equally
    assert PEAK_SPEED == 1.875 and PEAK_ACCEL == pytest.approx(10 / math.sqrt(3), rel=1e-15)


def test_plate_peaks_of_the_paper_motion(paper_plate):
    """Closed-form peaks of the paper's roll and hop (docs/model.md section 7: the hop near 320 m/s^2, 3.1 m/s)."""
    p = paper_plate
    hop, roll = peaks(p.segment("hop")), peaks(p.segment("roll"))
    D = math.hypot(p.dx2, p.dy2)
    assert hop["accel"] == pytest.approx(10 / math.sqrt(3) * D / p.dt2**2, rel=1e-12)
    assert hop["speed"] == pytest.approx(1.875 * D / p.dt2, rel=1e-12)
    assert roll["accel"] == pytest.approx(10 / math.sqrt(3) * p.dx1 / p.dt1**2, rel=1e-12)
    assert hop["stroke"] == pytest.approx(p.dx2, rel=1e-12) and roll["stroke"] == pytest.approx(p.dx1, rel=1e-12)
    assert hop["accel"] == pytest.approx(320, rel=0.01)
    assert hop["speed"] == pytest.approx(3.1, rel=0.01)
    ex, ey = end(p.segment("hop"))
    assert math.degrees(math.atan2(ey, ex)) == pytest.approx(84.23, abs=0.01)   # derived, not the rounded 85


def test_paper_flight_is_a_parabola(paper_first_cycle, paper_problem, paper_plate):
    """The simulated flight is the closed-form ballistic arc from the hand-built lift-off state."""
    rec, p = paper_first_cycle, paper_plate
    obj, y1 = paper_problem.object, paper_problem.plate.y1
    flight = rec.dense["flight"]
    th_lo, dth_lo = rec.contact_state("hop", rec.t_liftoff)[:, 0]
    # lift-off: the centre leaves with the plate's velocity plus the rolling velocity r dtheta
    X_lo = rec.s0[2] + p.dx1 + p_pos(rec.t_liftoff, p.dt2, p.dx2) + obj.r * (th_lo - rec.s0[0])
    Y_lo = y1 + p_pos(rec.t_liftoff, p.dt2, p.dy2) + obj.r
    vx = p_vel(rec.t_liftoff, p.dt2, p.dx2) + obj.r * dth_lo
    vy = p_vel(rec.t_liftoff, p.dt2, p.dy2)
    for t in np.linspace(0.0, rec.t_flight, 41):
        y = flight(t)
        np.testing.assert_allclose(y, [th_lo + dth_lo * t, dth_lo, X_lo + vx * t, Y_lo + vy * t - obj.g * t**2 / 2,
                                       vx, vy - obj.g * t], rtol=0, atol=1e-10)
    # the section state after landing: Eq. 37 applied to the arc's end
    th_land = th_lo + dth_lo * rec.t_flight
    np.testing.assert_allclose(rec.s1, [th_land, dth_lo * math.cos(th_land) ** 2, X_lo + vx * rec.t_flight],
                               rtol=0, atol=1e-10)
