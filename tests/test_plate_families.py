"""The plate-family protocol (docs/model.md section 2), one contract for every family: its names and units, its
segments (rest to rest, ending where its parameters say), its exact peaks and its NLP limits against dense
sampling of its own segments, its effort measure and its domain errors. ``quintic`` and ``via`` ship."""

from __future__ import annotations

import math

import numpy as np
import pytest

from optcycle.plates import FAMILIES, Plate, end, extent, motion, peaks

VALUES = {
    "quintic": {"dt1": 0.1, "dx1": 0.03, "dt2": 0.03, "dx2": 0.005, "dy2": 0.0495, "alpha": 0.0002},
    # a via point well off the quintic's mid-roll dx1/2 = 0.015 m: a genuinely seventh-order roll
    "via": {"dt1": 0.1, "dx1": 0.03, "xv": 0.024, "dt2": 0.03, "dx2": 0.005, "dy2": 0.0495, "alpha": 0.0002},
}
ENDS = {"roll": ("dx1", None), "hop": ("dx2", "dy2")}
"""Where each contact segment ends, by parameter (None: no vertical motion)."""
DENSE = 200_001
BIG = 1e9
"""A limit nothing reaches (to bisect on one limit alone)."""


@pytest.fixture(params=sorted(FAMILIES))
def plate(request) -> Plate:
    return Plate(request.param, VALUES[request.param])


def _dense(seg):
    t = np.linspace(0.0, float(seg.T), DENSE)
    (x, y), (vx, vy), (ax, ay) = motion(seg, t)
    return t, np.broadcast_to(x, t.shape), np.broadcast_to(y, t.shape), np.hypot(vx, vy), np.hypot(ax, ay)


def test_every_family_is_tested():
    assert set(VALUES) == set(FAMILIES) == {"quintic", "via"}


def test_names_units_and_order(plate):
    fam = plate.family
    assert list(fam.names) == list(VALUES[fam.name]) == list(plate)
    assert fam.units() == {k: ("s" if k.startswith("dt") else "m") for k in fam.names}
    np.testing.assert_array_equal(plate.vector(), list(VALUES[fam.name].values()))


@pytest.mark.parametrize("name", ["roll", "hop"])
def test_a_segment_goes_rest_to_rest_where_its_parameters_say(plate, name):
    seg = plate.segment(name)
    dx, dy = ENDS[name]
    assert float(seg.T) == plate["dt1" if name == "roll" else "dt2"]
    expect = (plate[dx], 0.0 if dy is None else plate[dy])
    assert end(seg) == pytest.approx(expect, abs=1e-15)
    for t, where in ((0.0, (0.0, 0.0)), (float(seg.T), expect)):
        pos, vel, acc = motion(seg, t)
        assert pos == pytest.approx(where, abs=1e-15)
        assert vel == pytest.approx((0.0, 0.0), abs=1e-12) and acc == pytest.approx((0.0, 0.0), abs=1e-9)


@pytest.mark.parametrize("name", ["roll", "hop"])
def test_exact_peaks_and_extent_agree_with_dense_sampling(plate, name):
    seg = plate.segment(name)
    _, x, _, speed, accel = _dense(seg)
    pk = peaks(seg)
    assert pk["speed"] == pytest.approx(speed.max(), rel=1e-8)
    assert pk["accel"] == pytest.approx(accel.max(), rel=1e-8)
    assert pk["stroke"] == pytest.approx(np.abs(x).max(), rel=1e-8)
    assert extent(seg) == pytest.approx((min(x.min(), 0.0), x.max()), rel=1e-8, abs=1e-15)


def _tightest(fam, name, p, kind) -> float:
    """The smallest limit of ``kind`` the family's NLP constraints admit for the segment (bisection)."""
    def admitted(L):
        lim = {"speed": BIG, "accel": BIG, "stroke": BIG, kind: L}
        return all(float(e) <= 0 for k, e in fam.limits(name, p, lim["speed"], lim["accel"], lim["stroke"]) if k == kind)
    lo, hi = 0.0, 1.0
    while not admitted(hi):
        hi *= 2
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if admitted(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("name", ["roll", "hop"])
@pytest.mark.parametrize("kind", ["speed", "accel", "stroke"])
def test_the_nlp_limits_admit_no_segment_beyond_its_limit(plate, name, kind):
    """Whatever limit the constraints admit, the segment's dense peak stays within it (the sampled ones with their
    1 % margin: the exact peak between samples), and they give away at most 2 % of the stage."""
    _, x, _, speed, accel = _dense(plate.segment(name))
    peak = {"speed": speed.max(), "accel": accel.max(), "stroke": np.abs(x).max()}[kind]
    L = _tightest(plate.family, name, plate, kind)
    assert peak <= L * (1 + 1e-12)
    assert L <= 1.02 * peak


@pytest.mark.parametrize("name", ["roll", "hop"])
def test_the_effort_measure_lies_between_the_mean_and_the_peak_squared_acceleration(plate, name):
    """accel2 is a smooth measure of the squared acceleration: not above the squared peak, not below the mean of a^2
    over the segment (3 % for a sampled mean)."""
    _, _, _, _, accel = _dense(plate.segment(name))
    a2 = float(plate.family.accel2(name, plate))
    assert np.mean(accel**2) * (1 - 0.03) <= a2 <= accel.max() ** 2 * (1 + 1e-9)


@pytest.mark.parametrize("change, message", [
    ({"dt1": -0.1}, "dt1 = -0.1 s must be > 0"),
    ({"dt2": 0.0}, "dt2 = 0 s must be > 0"),
    ({"dy2": -0.01}, "dy2 = -0.01 m must be > 0"),
    ({"dx1": math.nan}, "dx1 = nan is not a finite number"),
    ({"alpha": math.inf}, "alpha = inf is not a finite number"),
])
def test_domain_errors_name_the_parameter(plate, change, message):
    fam = plate.family
    assert fam.domain_errors(plate) == []
    assert fam.domain_errors({**plate, **change}) == [message]
    assert fam.domain_errors({**plate, "dx1": -0.03, "dx2": -0.005}) == []      # strokes may be negative


def test_travel_and_rise(plate):
    assert plate.travel() == pytest.approx(plate.dx1 + plate.dx2, abs=1e-15)
    assert plate.hop_rise == pytest.approx(plate.dy2, abs=1e-15)


def test_the_via_roll_passes_its_via_point_and_is_the_quintic_at_mid_stroke():
    """docs/model.md section 2: the via roll is at xv at mid-roll; with xv = dx1/2 it is the article's quintic."""
    via = Plate("via", VALUES["via"])
    assert motion(via.segment("roll"), via.dt1 / 2)[0][0] == pytest.approx(via.xv, abs=1e-15)
    quintic = Plate("quintic", VALUES["quintic"])
    same = via.replace(xv=via.dx1 / 2)
    t = np.linspace(0.0, via.dt1, 101)
    for a, b in zip(motion(same.segment("roll"), t), motion(quintic.segment("roll"), t)):
        np.testing.assert_allclose(np.broadcast_to(a[0], t.shape), np.broadcast_to(b[0], t.shape), rtol=0, atol=1e-12)
    assert peaks(same.segment("roll")) == pytest.approx(peaks(quintic.segment("roll")), rel=1e-9)


def test_the_segments_are_named_once_and_no_other_name_is_a_segment(plate):
    """One list of a cycle's plate segments (``plates.SEGMENTS``): the cycle's contact phases run on exactly
    those, the stage limits cover them and the return, and a family asked for any other segment says so instead
    of handing back the hop."""
    from optcycle import cycle
    from optcycle.plates import SEGMENTS, STAGE_SEGMENTS

    assert tuple(dict.fromkeys(p.segment for p in cycle.CONTACT)) == SEGMENTS == tuple(ENDS)
    assert not hasattr(cycle, "SEGMENTS")                 # no second spelling
    assert STAGE_SEGMENTS == SEGMENTS + ("return",)
    for what in ("segment", "accel2"):
        with pytest.raises(ValueError, match="no plate segment 'tail': a cycle's are roll, hop"):
            getattr(plate.family, what)("tail", plate)
    with pytest.raises(ValueError, match="no plate segment 'return'"):
        plate.family.limits("return", plate, 1.0, 1.0, 1.0)
