"""Running a design on a stage (docs/stage.md): `optcycle export`, the dependency-free controller, and the
replay of the exported setpoints by the independent simulator as a sampled plate path."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optcycle import api, cli
from optcycle import setpoints
from optcycle.controller import Controller
from optcycle.cycle import Cycle
from optcycle.plates import Plate
from optcycle.result import Result, load_result
from optcycle.sampled import SampledFamily, SampledPath
from optcycle.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "results" / "paper" / "cycle.json"


@pytest.fixture(scope="module")
def paper() -> Result:
    return load_result(PAPER)


def replay(result: Result, sp: setpoints.Setpoints, plate: Plate, s0_world, start: float = 0.0):
    """One cycle of the simulator on the plate interpolated from setpoints ``sp`` (from ``start``, s)."""
    fam = SampledFamily(SampledPath(sp.t, sp.X, sp.Y), {"roll": plate["dt1"], "hop": plate["dt2"]}, start)
    sim = Simulator(Cycle(result.problem, result.model, family=fam))
    origin = np.array([0.0, 0.0, result.origin])
    rec = sim.cycle_map(np.asarray(s0_world) - origin, Plate(fam, {"alpha": plate["alpha"]}), stage=0.0)
    assert not rec.violations, rec.violations
    return rec.s1 + origin


# --- the export ------------------------------------------------------------------------------------

def test_export_csv_names_units_and_returns_to_the_start(tmp_path, paper):
    out = tmp_path / "sp.csv"
    assert cli.main(["export", str(PAPER), "--cycles", "2", "--out", str(out), "--quiet"]) == 0
    text = out.read_text()
    header = [ln for ln in text.splitlines() if ln.startswith("#")]
    for name, unit, _ in setpoints.COLUMNS:
        assert f"{name} [{unit}]" in header[-1]
    assert str(PAPER) in header[0] and "rate_hz: 1000" in header[1] and "cycles: 2" in header[1]
    sp = setpoints.read(out)
    assert np.allclose(np.diff(sp.t), 1e-3, atol=1e-12, rtol=0)
    period = paper.plate["dt1"] + paper.plate["dt2"] + paper.events["dt3"]
    assert sp.t[-1] >= 2 * period > sp.t[-2]
    X0, y1 = paper.problem.plate.X0, paper.plate["y1"]
    for row in (0, -1):                                    # both ends: at the start, at rest
        assert abs(sp.X[row, 0] - X0) < 1e-9 and abs(sp.Y[row, 0] - y1) < 1e-9
        assert np.all(sp.X[row, 1:3] == 0) and np.all(sp.Y[row, 1:3] == 0)
    assert abs(sp.Y[:, 0].max() - (y1 + paper.plate["dy2"])) < 1e-6        # the hop's rise, at its sample
    # each derivative column is the derivative of the one before (central differences at 1 kHz)
    for a in (sp.X, sp.Y):
        for k in range(3):
            fd = (a[2:, k] - a[:-2, k]) / 2e-3
            smooth = np.abs(np.diff(a[:, k + 1], 2)) < 1e-3 * np.abs(a[:, k + 1]).max()  # not at a segment's edge
            assert np.allclose(fd[smooth], a[1:-1, k + 1][smooth], atol=2e-3 * np.abs(a[:, k + 1]).max())


def test_export_json_documents_its_columns(tmp_path, paper):
    out = tmp_path / "sp.json"
    assert cli.main(["export", str(PAPER), "--format", "json", "--rate", "500", "--out", str(out), "--quiet"]) == 0
    d = json.loads(out.read_text())
    assert d["format"] == "optcycle setpoints" and d["frame"] == "world" and d["rate_hz"] == 500
    assert [(c["name"], c["unit"]) for c in d["columns"]] == [(n, u) for n, u, _ in setpoints.COLUMNS]
    assert d["plate"] == paper.plate_params().floats() and d["dt3"] == paper.events["dt3"]
    same = api.export(PAPER, 500, 1)
    assert np.array_equal(setpoints.read(out).table(), same.table())
    assert all(len(v) == d["samples"] for v in d["data"].values())


@pytest.mark.parametrize("case", ["missing", "not a result", "rate 0", "cycles 0"])
def test_export_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    out = tmp_path / "sp.csv"
    src = str(PAPER)
    extra: list[str] = []
    if case == "missing":
        src = str(tmp_path / "nothing.json")
    elif case == "not a result":
        (tmp_path / "other.json").write_text(json.dumps({"plate": {"dt1": 0.1}}))
        src = str(tmp_path / "other.json")
    else:
        extra = ["--" + case.split()[0], "0"]
    assert cli.main(["export", src, "--out", str(out)] + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("optcycle: error: export:"), err
    assert not out.exists() and [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


# --- the controller --------------------------------------------------------------------------------

def test_controller_runs_without_casadi():
    code = """if True:
        import json, sys
        sys.modules["casadi"] = None
        from optcycle.controller import Controller
        ctl = Controller.load(sys.argv[1])
        d = json.load(open(sys.argv[1]))
        p = ctl.plate([d["fixed_point"][k] for k in ("theta", "dtheta", "X")])
        sp = ctl.setpoints(p)
        print(json.dumps({"plate": p, "p_star": {k: v for k, v in d["plate"].items() if k not in ("family", "y1")},
                          "samples": int(sp.t.size), "end": [float(sp.X[-1, 0]), float(sp.Y[-1, 0])],
                          "loaded": sorted(m for m in sys.modules if m.startswith(("optcycle", "pydantic", "scipy")))}))
    """
    run = subprocess.run([sys.executable, "-c", code, str(PAPER)], capture_output=True, text=True, cwd=REPO)
    assert run.returncode == 0, run.stderr
    d = json.loads(run.stdout)
    for k, v in d["p_star"].items():                       # at the fixed point the law gives p*
        assert abs(d["plate"][k] - v) < 1e-15, k
    assert set(d["loaded"]) == {"optcycle", "optcycle.controller", "optcycle.setpoints", "optcycle.files",
                                "optcycle.plates"}
    assert d["samples"] > 500 and abs(d["end"][1] - 0.7) < 1e-12


def test_controller_is_the_simulators_law_in_world_coordinates():
    """The law of a design whose target is 0.3 m away from the origin, fed world states: the controller
    equals FeedbackLaw (relative to the target, what the simulator runs) to 1e-12, integrators included."""
    data = json.loads(PAPER.read_text())
    shifted = copy.deepcopy(data)
    shifted["target"]["X"] += 0.3
    shifted["fixed_point"]["X"] += 0.3
    r = Result.from_dict(shifted)
    ctl, sim_ctl = Controller(shifted), r.feedback_law().controller()
    rng = np.random.default_rng(3)
    s_star = r.s_star()
    moved = 0.0
    for _ in range(25):
        m = s_star + rng.normal(0, 1, 3) * [math.radians(1), math.radians(10), 2e-3]
        p, q = ctl.plate(m), sim_ctl.plate(m - [0, 0, 0.3])
        for k in q:
            assert abs(p[k] - q[k]) < 1e-12, k
        assert np.allclose(ctl.z, sim_ctl.z, atol=1e-12, rtol=0)
        moved = max(moved, max(abs(p[k] - r.plate[k]) for k in r.feedback.parameters))
    assert moved > 1e-4 and np.abs(ctl.z).max() > 1e-3       # the corrections and integrators are not idle
    ctl.reset()
    assert ctl.plate(s_star) == {k: v for k, v in data["plate"].items() if k not in ("family", "y1")}


def test_open_loop_controller_gives_p_star():
    path = REPO / "results" / "paper_open_loop" / "cycle.json"
    ctl = Controller.load(path)
    p = ctl.plate([0.2, 1.0, 0.05])
    assert p == load_result(path).plate_params().floats() and ctl.z.size == 0


# --- the replay ------------------------------------------------------------------------------------

def test_replayed_setpoints_hold_the_fixed_point(tmp_path, paper):
    out = tmp_path / "sp.csv"
    assert cli.main(["export", str(PAPER), "--cycles", "2", "--out", str(out), "--quiet"]) == 0
    sp, p = setpoints.read(out), paper.plate_params()
    period = p["dt1"] + p["dt2"] + paper.events["dt3"]
    s_star, s = paper.s_star(), paper.s_star()
    for k in range(2):                                    # the second cycle starts between two samples
        s = replay(paper, sp, p, s, k * period)
        err = np.abs(s - s_star)
        print(f"cycle {k + 1}: |theta - theta*| = {err[0]:.2e} rad, |X - X*| = {err[2]:.2e} m")
        assert err[0] < 1e-4 and err[2] < 1e-5 and err[1] < 1e-3


def test_replayed_controller_converges_like_the_design(paper):
    """From the verification's perturbed start, every cycle: the controller's setpoints at 1 kHz, the disk
    simulated on them; against the simulator's own run of the design (polynomial plate, FeedbackLaw)."""
    cycles = 12
    s0 = paper.s_star() + np.array(paper.verification.perturbation)
    ref = Simulator(Cycle(paper.problem, paper.model)).run(s0 - [0, 0, paper.origin], paper.plate_params(), cycles,
                                                           feedback=paper.feedback_law(), recentre=True)
    assert ref.stopped is None
    ref_states = ref.states + [0, 0, paper.origin]
    ctl, s = Controller.load(PAPER), s0
    states = [s0]
    for _ in range(cycles):
        p = ctl.plate(s)
        s = replay(paper, ctl.setpoints(p), Plate(paper.plate_params().family, p), s)
        states.append(s)
    states = np.array(states)
    gap = np.abs(states - ref_states).max(axis=0)
    scale = np.array([math.radians(2), math.radians(60), 2e-3])
    dist, ref_dist = (np.linalg.norm((x - paper.s_star()) / scale, axis=1) for x in (states, ref_states))
    print(f"replay vs design over {cycles} cycles: {gap[0]:.2e} rad, {gap[1]:.2e} rad/s, {gap[2]:.2e} m; "
          f"scaled distance {dist[0]:.3g} -> {dist[-1]:.3g} (design {ref_dist[-1]:.3g})")
    assert gap[0] < 1e-4 and gap[2] < 1e-5
    assert dist[-1] < 0.7 * dist[0] and abs(dist[-1] - ref_dist[-1]) < 1e-2 * dist[0]
