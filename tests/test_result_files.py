"""Result files are inputs too: typed, versioned, validated like problem files. A mutated cycle.json gives
one line naming the cause and exit 2, quickly, and writes no figure; the JSON Schema ships in docs/."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from optcycle.cli import main
from optcycle.result import Result, ResultError, json_schema, load_result

from helpers import ROOT

RESULT = ROOT / "results" / "paper" / "cycle.json"


def _edit(path, value):
    def mutate(d):
        *parents, key = path
        for k in parents:
            d = d[k]
        if value is _DELETE:
            del d[key]
        else:
            d[key] = value
    return mutate


_DELETE = object()

# (id, how to make the file: a dict mutation, or raw text / a directory; regex the one line must match)
MUTATIONS = [
    ("negative-duration", _edit(("plate", "dt1"), -1.0), r"plate: dt1 = -1 s must be > 0"),
    ("nan", "nan", r"NaN is not a number a result may hold"),
    ("infinity", "inf", r"Infinity is not a number a result may hold"),
    ("string-for-number", _edit(("spectral_radius",), "0.1"), r"spectral_radius = '0\.1': .*valid number"),
    ("missing-key", _edit(("fixed_point",), _DELETE), r"missing key 'fixed_point'"),
    ("huge-gain", _edit(("feedback", "K", 0, 0), 1e9), r"feedback\.K\[0\]\[0\] = 1000000000\.0: beyond the problem's "
                                                        r"gain bound"),
    ("unknown-version", _edit(("version",), 99), r"version = 99: this optcycle reads cycle\.json version 2"),
    ("truncated", "truncated", r"not valid JSON \(line \d+\)"),
    ("empty", "", r"empty file, not an optcycle result"),
    ("directory", "dir", r"is a directory, not a result file"),
    ("problem-invalid", _edit(("problem", "object", "m"), -0.3), r"problem\.object\.m = -0\.3: .*greater than 0"),
    ("unknown-key", _edit(("colour",), "red"), r"unknown key 'colour'"),
    ("zero-flight", _edit(("events", "t_flight"), 0.0), r"events\.t_flight = 0\.0: must be a positive time"),
    ("wrong-shape", _edit(("monodromy",), [[1.0, 0.0], [0.0, 1.0]]), r"monodromy: must be 5 x 5"),
]


def _write(tmp_path: Path, how) -> Path:
    path = tmp_path / "cycle.json"
    text = RESULT.read_text()
    if callable(how):
        data = json.loads(text)
        how(data)
        path.write_text(json.dumps(data))
    elif how == "dir":
        path.mkdir()
    elif how == "truncated":
        path.write_text(text[: len(text) // 2])
    elif how in ("nan", "inf"):
        data = json.loads(text)
        data["spectral_radius" if how == "nan" else "plate_travel"] = float(how)
        path.write_text(json.dumps(data))
    else:
        path.write_text(how)
    return path


@pytest.mark.parametrize("how, pattern", [m[1:] for m in MUTATIONS], ids=[m[0] for m in MUTATIONS])
def test_plot_of_a_mutated_result_is_one_line_exit_2(how, pattern, tmp_path, capsys):
    path = _write(tmp_path, how)
    out_dir = tmp_path / "figures"
    code = main(["plot", str(path), "--out", str(out_dir)])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and err.count("\n") == 1 and err.startswith("optcycle: error: plot: "), err
    assert __import__("re").search(pattern, err), err
    assert "Traceback" not in err
    assert not out_dir.exists()                                  # no figure written


def test_the_committed_result_validates_and_round_trips():
    r = load_result(RESULT)
    assert r.version == 2 and r.units["theta"] == "rad" and r.units["X"] == "m"
    again = Result.from_dict(json.loads(json.dumps(r.to_dict())))
    assert again == r


def test_the_shipped_schema_is_generated_from_the_model():
    """docs/cycle.schema.json is what the Result model generates (regenerate: `optcycle schema`)."""
    shipped = json.loads((ROOT / "docs" / "cycle.schema.json").read_text())
    assert shipped == json_schema()
    assert "version" in shipped["properties"] and "units" in shipped["properties"]


def test_schema_verb_prints_the_schema(capsys):
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == json_schema()


def test_result_errors_are_problem_errors():
    """One exception family for bad input files: the CLI maps it to exit 2."""
    assert issubclass(ResultError, ValueError)
    with pytest.raises(ResultError, match="expected a JSON object"):
        Result.from_dict([1, 2])


@pytest.mark.slow
def test_absurd_gain_run_stops_within_seconds(tmp_path):
    """A feedback law with a huge gain (were it admitted) stops after its first invalid cycle, in seconds:
    the simulator checks each corrected plate against its domain and caps the integration."""
    from optcycle.cycle import Cycle
    from optcycle.simulator import Simulator

    r = load_result(RESULT)
    law = r.feedback_law()
    law = type(law)(law.parameters, law.K * 1e9, law.s_star, law.p_star)
    sim = Simulator(Cycle(r.problem, r.model))
    run = sim.run(law.s_star + [0.01, 0.0, 0.001], law.p_star, 50, feedback=law)
    assert run.stopped is not None and len(run.records) <= 1
    proc = subprocess.run([sys.executable, "-m", "optcycle", "simulate", "--cycles", "3", "--no-plots"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
