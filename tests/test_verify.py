"""The verifier's rate estimate: a merged (Jordan) pair decays like k rho^k, which a short fit
reads as slower than rho; the linearised prediction over the same cycles must be compared."""

import numpy as np

from optcycle.verification import NOISE_FLOOR, _rate, _window


def test_rate_of_a_geometric_sequence_is_its_ratio():
    errs = 0.3 ** np.arange(30) * 2.0
    assert abs(_rate(errs, _window(errs)) - 0.3) < 1e-9


def test_merged_multipliers_decay_slower_over_a_short_window_than_their_modulus():
    M = np.array([[0.1, 5.0], [0.0, 0.1]])               # both multipliers 0.1, one Jordan block
    x, errs = np.array([0.0, 1.0]), []
    for _ in range(30):
        errs.append(np.linalg.norm(x))
        x = M @ x
    errs = np.array(errs)
    window = _window(errs)
    assert window.sum() >= 2 and errs[window].min() > NOISE_FLOOR
    assert _rate(errs, window) > 0.12                    # what the perturbed start would show


def test_the_verdict_says_whether_the_disk_gets_from_the_initial_state_to_the_cycle():
    """A start-up a user must run: from the shipped initial state the disk reaches the cycle; tipped to 40 deg
    it turns over in its second cycle, and the verdict says so by name (the cycle itself still verifies)."""
    import optcycle
    from optcycle.problem import problems_dir

    base = optcycle.load_problem(problems_dir() / "paper_nominal.yaml")
    ok = optcycle.design(base, nominal=True).verification
    assert ok.initial is not None and ok.initial.reaches
    far = optcycle.load_problem({**base.model_dump(mode="json", exclude_none=True),
                                 "initial": {"theta_deg": 40.0, "dtheta_degps": 0.0, "X": 0.0}})
    v = optcycle.design(far, nominal=True).verification
    assert v.passed and v.initial is not None and not v.initial.reaches and "collision" in v.initial.stopped
    assert any(w.startswith("start-up:") and "initial:" in w for w in v.warnings)


def test_a_slowly_turning_loop_is_closing_in_though_its_last_cycles_barely_shrink():
    """The shipped design's slowest pair, 0.92 per cycle turning 0.069 rad a cycle (a 90-cycle period): over its
    last 8 cycles the error shrinks by only 0.986 a cycle, yet it has come 99.9 % of the way. A run that stays
    away, or one that grows again, is not closing in."""
    import numpy as np

    from optcycle.verification import _closing_in

    k = np.arange(101)
    turning = 8.0 * 0.9224 ** k * (1.02 + np.sin(0.069 * k))          # two components turning against each other
    assert (turning[-4:].max() / turning[-12:-8].max()) ** (1 / 8) > 0.96
    assert _closing_in(turning)
    assert not _closing_in(np.full(101, 0.5))                          # stays away
    assert not _closing_in(np.concatenate([8.0 * 0.9 ** k[:80], 0.01 * 1.2 ** k[:21]]))   # grows again
