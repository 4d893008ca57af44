"""What a long command shows while it works (optcycle.progress): the estimate of what remains, one line per stage
off a terminal, a live line on one, nothing when quiet, and IPOPT's iterations counted through CasADi's
``iteration_callback``."""

from __future__ import annotations

import argparse
import io

import casadi as ca
import pytest

from optcycle import progress
from optcycle.progress import Progress, duration_text, eta_text


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.mark.parametrize("done, total, elapsed, text", [
    (5, 20, 10.0, "about 30 s left"),              # 2 s per run, 15 to go
    (1, 3, 50.0, "about 1 min 40 s left"),
    (19, 20, 9.5, "under 1 s left"),
    (1, 100, 40.0, "about 1 h 06 min left"),
    (0, 20, 5.0, ""),                               # nothing done: no estimate
    (20, 20, 30.0, ""),                             # nothing left
])
def test_the_estimate_of_what_remains(done, total, elapsed, text):
    assert eta_text(done, total, elapsed) == text


def test_durations_read_as_a_person_would():
    assert [duration_text(s) for s in (0.2, 42.4, 125, 3725)] == ["< 1 s", "42 s", "2 min 05 s", "1 h 02 min"]


def test_off_a_terminal_one_line_per_stage_with_the_elapsed_time():
    clock, out = Clock(), io.StringIO()
    p = Progress(out, "lines", clock)
    p.stage("designing paper")
    clock.t += 2.5
    p.say("homotopy: theta 2 deg")
    for _ in range(7):
        p.iteration()
    p.say("homotopy: theta 3 deg")                  # a step of the same stage: no new line
    clock.t += 10.0
    p.say("Monte-Carlo against the uncertainty set ...")
    p.counted(1, 20, "run")                         # counts show on a terminal only
    clock.t += 1.0
    p.stage("writing figures")                      # no IPOPT since the last line: no count
    clock.t += 2.0
    p.close("done")
    p.iteration()                                   # after the end: nothing
    assert out.getvalue().splitlines() == [
        "optcycle: [    0.0 s] designing paper",
        "optcycle: [    2.5 s] homotopy: theta 2 deg",
        "optcycle: [   12.5 s] Monte-Carlo against the uncertainty set (7 IPOPT iterations so far)",
        "optcycle: [   13.5 s] writing figures",
        "optcycle: [   15.5 s] done (7 IPOPT iterations in all)"]


def test_on_a_terminal_a_live_line_counts_and_estimates():
    clock, out = Clock(), io.StringIO()
    p = Progress(out, "live", clock, interval=0.0, tick=0)
    p.stage("designing paper")
    for _ in range(3):
        p.iteration()
    assert p.status() == "IPOPT iteration 3"
    clock.t += 4.0
    p.say("Monte-Carlo ...")
    clock.t += 10.0
    p.counted(5, 20, "run")
    assert p.status() == "run 5/20, about 30 s left"
    screen = out.getvalue()
    assert screen.startswith("\r  [    0.0 s] designing paper")
    first, second = screen.split("\n")              # the first stage ended with its line kept
    assert first.split("\r")[-1] == "  [    4.0 s] designing paper: IPOPT iteration 3, took 4 s\x1b[K"
    assert second.split("\r")[-1] == "  [   14.0 s] Monte-Carlo: run 5/20, about 30 s left\x1b[K"
    p.close()
    assert out.getvalue().endswith("\n") and p.total_iterations == 3


def test_quiet_shows_nothing():
    out = io.StringIO()
    p = Progress(out, "off", Clock())
    p.stage("designing")
    p.iteration()
    p.counted(3, 10, "run")
    p.close("done")
    assert out.getvalue() == ""


@pytest.mark.parametrize("quiet, tty, mode", [(True, True, "off"), (True, False, "off"), (False, True, "live"),
                                              (False, False, "lines")])
def test_the_command_line_picks_the_display(monkeypatch, quiet, tty, mode):
    from optcycle import clicommon

    monkeypatch.setattr(clicommon.sys.stderr, "isatty", lambda: tty, raising=False)
    with clicommon.display(argparse.Namespace(quiet=quiet, json=False)) as show:
        assert show.mode == mode
        assert clicommon.ON_INTERRUPT[0] == show.close     # an interrupt ends the line before saying so
    assert show.close not in clicommon.ON_INTERRUPT


def _rosenbrock(n: int) -> ca.Function:
    x = ca.SX.sym("x", n)
    f = ca.sumsqr(x - 1) + 100 * ca.sumsqr(x[1:] - x[:-1] ** 2)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", **progress.ipopt_options()}
    return ca.nlpsol("r", "ipopt", {"x": x, "f": f, "g": x[0] ** 2 + x[-1]}, opts)


def test_ipopt_iterations_are_counted_while_listening():
    """One callback for NLPs of any size (it takes the objective alone); without a listener no option at all, so
    an NLP built for a worker is built as before."""
    assert progress.ipopt_options() == {}
    seen = []
    with progress.listening(lambda: seen.append(1)):
        small, large = _rosenbrock(3), _rosenbrock(20)
        for solver in (small, large):
            solver(x0=0, lbg=-1, ubg=1)
            # IPOPT reports its starting point (iteration 0) and every iteration after it
            assert solver.stats()["return_status"] == "Solve_Succeeded"
        expect = small.stats()["iter_count"] + large.stats()["iter_count"] + 2
    assert len(seen) == expect > 10
    assert progress.ipopt_options() == {}
    small(x0=0, lbg=-1, ubg=1)                      # built while listening, solved after: nobody to tell
    assert len(seen) == expect
