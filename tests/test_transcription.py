"""The shooting transcription: named unknowns, agreement across node and step counts, and the phases
as data (the transcription and the simulator walk the same list)."""

from __future__ import annotations

import numpy as np
import pytest

from optcycle.analysis import ShootingJacobian
from optcycle.cycle import CONTACT, EVENTS, PHASES, Cycle
from optcycle.transcription import Transcription, grids


@pytest.mark.parametrize("model", ["paper", "rigid"])
def test_multipliers_agree_across_node_and_step_counts(model, paper_problem, paper_analysis, rigid_analysis):
    """The AD monodromy at the simulator's orbit does not depend on the shooting grid (1e-8)."""
    a = paper_analysis if model == "paper" else rigid_analysis
    Ms = []
    for roll, hop in (((2, 4), (1, 4)), ((3, 6), (2, 5)), ((1, 10), (1, 8))):
        pb = paper_problem.with_changes(model=model, discretisation={
            "roll": {"nodes": roll[0], "steps": roll[1]}, "hop": {"nodes": hop[0], "steps": hop[1]}})
        Ms.append(ShootingJacobian(Cycle(pb, model)).evaluate(a.fixed_point.record)["M"])
    for M in Ms[1:]:
        assert np.max(np.abs(M - Ms[0])) / np.max(np.abs(Ms[0])) < 1e-8
    ev = [np.sort(np.abs(np.linalg.eigvals(M))) for M in Ms]
    np.testing.assert_allclose(ev[1], ev[0], rtol=1e-7)
    np.testing.assert_allclose(ev[2], ev[0], rtol=1e-7)


def test_unknowns_are_named_blocks(paper_cycle, paper_problem):
    """Every node of every contact phase, every event time and the sensitivities are named blocks."""
    tr = Transcription(paper_cycle, grids(paper_problem.discretisation), ("dx1", "dx2"))
    names = list(tr.layout)
    g = grids(paper_problem.discretisation)
    for ph in CONTACT:
        assert [n for n in names if n.startswith(f"{ph.name}.node")] == \
            [f"{ph.name}.node{i + 1}" for i in range(g[ph.grid].nodes)]
    assert [n for n in names if n in EVENTS] == list(EVENTS)
    assert tr.layout.size == tr.w.numel()
    assert sum(tr.layout.slice(n).stop - tr.layout.slice(n).start for n in names) == tr.layout.size


def test_initial_w_closes_the_gaps_at_the_simulated_orbit(paper_analysis, paper_cycle, paper_problem):
    """The unknowns packed from a simulated cycle nearly close the shooting gaps (integration error only)."""
    tr = Transcription(paper_cycle, grids(paper_problem.discretisation))
    rec = paper_analysis.fixed_point.record
    w = tr.initial_w(rec)
    out = tr.function()(s=rec.s0, p=rec.plate.vector(), w=w)
    gaps, sens = (np.asarray(out[k]).ravel() for k in ("gaps", "sensitivities"))
    assert np.max(np.abs(gaps)) < 1e-7
    assert sens.size and np.max(np.abs(sens)) < 1e-12         # the lifted sensitivities completed exactly
    for name in EVENTS:
        assert tr.layout.get(w, name)[0] == rec.events[name]


def test_the_phases_are_one_list():
    """Phase order, kinds and events as the spec (docs/model.md section 3) gives them."""
    assert [p.name for p in PHASES] == ["roll", "hop", "tail", "flight"]
    assert [p.kind for p in PHASES] == ["contact", "contact", "contact", "flight"]
    assert EVENTS == ("t_nmin", "t_liftoff", "t_flight")
    assert [p.friction for p in CONTACT] == [True, True, False]          # released where N < n_min
