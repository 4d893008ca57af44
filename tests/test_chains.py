"""One continuation chain (:func:`optcycle.continuation.run_chain`): where its seed fails, the chain goes on cold
target by target and continues from the first that solves (issue 14 item 4), and gives up after
:data:`~optcycle.continuation.COLD_SEEDS` cold tries."""

from __future__ import annotations

from pathlib import Path

import pytest

import optcycle
from optcycle import continuation
from optcycle.continuation import COLD_SEEDS
from optcycle.rangepoint import Attempt

NOMINAL = Path(__file__).resolve().parents[1] / "problems" / "paper_nominal.yaml"


def _task(thetas, seed=5.0):
    pb = optcycle.load_problem(NOMINAL)
    return {"problem": pb.model_dump(mode="json"), "limit": None, "value": None, "seed_deg": seed,
            "thetas": thetas, "record_seed": True, "chain": 0, "nominal": True}


def _failing(monkeypatch, fails):
    """``attempt`` fails cold (without running) at the targets in ``fails``; records every call."""
    real, calls = continuation.attempt, []

    def attempt(designer, theta_deg, warm, kind="grid"):
        calls.append((theta_deg, None if warm is None else warm.theta_deg))
        if warm is None and theta_deg in fails:
            return Attempt(theta_deg, kind, "no_cycle", "no cycle: (the test's)", start="cold")
        return real(designer, theta_deg, warm, kind)

    monkeypatch.setattr(continuation, "attempt", attempt)
    return calls


@pytest.mark.slow
def test_a_chain_whose_seed_fails_continues_from_the_first_target_that_solves(monkeypatch):
    calls = _failing(monkeypatch, {5.0})
    out = continuation.run_chain(_task([6.0, 7.0]))
    pts = {p["theta_deg"]: p for p in out["points"]}
    assert pts[5.0]["status"] == "no_cycle"
    assert pts[6.0]["status"] == "verified" and pts[6.0]["start"].startswith("cold: a seed of the chain")
    assert pts[7.0]["status"] == "verified" and pts[7.0]["start"].startswith("warm from theta = 6 deg")
    # 5 fails cold, 6 solves cold; the bisection between 5 and 6 starts warm from 6; 7 warm from 6
    assert calls[0] == (5.0, None) and calls[1] == (6.0, None) and (7.0, 6.0) in calls
    assert all(w is not None for t, w in calls[2:]), calls


def test_a_chain_gives_up_cold_after_its_cold_seeds(monkeypatch):
    targets = [6.0 + k for k in range(COLD_SEEDS + 1)]
    calls = _failing(monkeypatch, {5.0, *targets})
    out = continuation.run_chain(_task(targets))
    assert [c for c in calls if c[1] is None] == [(t, None) for t in [5.0] + targets[:COLD_SEEDS - 1]]
    last = out["points"][-1]
    assert last["status"] == "no_cycle" and f"{COLD_SEEDS} cold starts failed" in last["reason"], last["reason"]


def test_the_readme_states_the_cold_tries():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert f"`COLD_SEEDS` = {COLD_SEEDS} cold tries" in " ".join(readme.split())
