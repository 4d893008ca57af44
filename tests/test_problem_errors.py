"""Bad problem files: one readable line naming the key path and the bad value, exit code 2,
never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from optcycle.cli import main
from optcycle.problem import ProblemError, load_problem, parse_problem


def _set(path: str, value):
    def mutate(d):
        *parents, key = path.split(".")
        for k in parents:
            d = d[k]
        d[key] = value
    return mutate


def _delete(path: str):
    def mutate(d):
        *parents, key = path.split(".")
        for k in parents:
            d = d[k]
        del d[key]
    return mutate


# (id, change to the shipped problem, key path the message must name, regex of the message)
BAD_VALUES = [
    ("unknown-top", _set("colour", "red"), "colour", r"unknown key 'colour'"),
    ("unknown-nested", _set("object.mass", 0.3), "object.mass", r"unknown key 'object\.mass'"),
    ("missing", _delete("object.m"), "object", r"missing key 'object\.m'"),
    ("negative-mass", _set("object.m", -0.3), "object.m", r"object\.m = -0\.3: .*greater than 0"),
    ("wrong-type", _set("object.m", "heavy"), "object.m", r"object\.m = 'heavy': .*valid number"),
    ("theta-95", _set("target.theta_deg", 95), "target.theta_deg", r"target\.theta_deg = 95: .*less than 90"),
    ("theta-minus-90", _set("target.theta_deg", -90), "target.theta_deg",
     r"target\.theta_deg = -90: .*greater than -90"),
    ("rc-outside", _set("object.rc", 0.06), "object", r"rc = 0\.06 must be smaller than r = 0\.05"),
    ("unknown-model", _set("model", "flexible"), "model", r"model = 'flexible': .*'paper' or 'rigid'"),
]


def _line_of_key(text: str, path: str) -> int:
    """1-based line of ``path`` (a.b.c) in block-style YAML written by ``yaml.safe_dump``."""
    lines = text.splitlines()
    start, indent = 0, 0
    for key in path.split("."):
        for i in range(start, len(lines)):
            if lines[i].startswith(" " * indent + key + ":"):
                start, indent = i + 1, indent + 2
                break
        else:
            raise AssertionError(f"{path} not in the text")
    return start


@pytest.fixture(params=BAD_VALUES, ids=[b[0] for b in BAD_VALUES])
def bad_case(request, paper_dict):
    _, mutate, key_path, pattern = request.param
    mutate(paper_dict)
    return yaml.safe_dump(paper_dict), key_path, pattern


def test_parse_names_key_value_and_line(bad_case):
    """The message names the source, the key path, the bad value and the key's line."""
    text, key_path, pattern = bad_case
    with pytest.raises(ProblemError, match=pattern) as exc:
        parse_problem(text, "bad.yaml")
    msg = str(exc.value)
    assert msg.startswith(f"bad.yaml (line {_line_of_key(text, key_path)}): ")
    assert "\n" not in msg


def test_cli_one_line_exit_2(bad_case, tmp_path, capsys):
    """``optcycle validate BAD``: exit 2, one line on stderr naming the file, nothing on stdout."""
    text, _, pattern = bad_case
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main(["validate", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n")
    assert err.startswith(f"optcycle: error: {bad}")
    assert "Traceback" not in err


@pytest.mark.parametrize("path, allowed", [("colour", ("plate", "target", "discretisation")),
                                           ("object.mass", ("rc", "mu"))])
def test_unknown_key_names_the_allowed_keys(path, allowed, paper_dict):
    """problem.py promises "what is allowed" in every error: an unknown key should list the valid ones."""
    _set(path, 0.3)(paper_dict)
    with pytest.raises(ProblemError) as exc:
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")
    msg = str(exc.value)
    tail = msg.split(f"unknown key '{path}'", 1)[-1]
    assert all(k in tail for k in allowed), msg


# --- files that are not problem files at all ------------------------------------------------------

NOT_PROBLEMS = [
    ("not-yaml", "name: paper\nobject: {m: 0.3, r: 0.05\n", r"not valid YAML \(line \d+\)"),
    ("tab-indent", "name: paper\n\tmodel: paper\n", r"not valid YAML \(line 2\)"),
    ("yaml-list", "- name: paper\n- model: paper\n", r"expected a mapping .*got list"),
    ("scalar", "just some words\n", r"expected a mapping .*got str"),
    ("empty", "", r"expected a mapping"),
]


@pytest.mark.parametrize("text, pattern", [c[1:] for c in NOT_PROBLEMS], ids=[c[0] for c in NOT_PROBLEMS])
def test_not_a_problem_file(text, pattern, tmp_path, capsys):
    with pytest.raises(ProblemError, match=pattern):
        parse_problem(text, "bad.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main(["validate", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err


def test_missing_file(tmp_path, capsys):
    """A path that does not exist: the message names it; exit 2."""
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ProblemError, match=r"nope\.yaml: cannot read the problem file \(No such file"):
        load_problem(missing)
    assert main(["analyze", str(missing)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and str(missing) in err


def test_binary_file_is_bad_input(tmp_path, capsys):
    """A file that is not text (not UTF-8) is bad input, exit 2 -- not an internal error (exit 1)."""
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"\xff\xfe\x00name: paper\n")
    with pytest.raises(ProblemError, match=r"bad\.yaml"):
        load_problem(bad)
    assert main(["validate", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert err.startswith("optcycle: error:") and err.count("\n") == 1


def test_subprocess_no_traceback(tmp_path, paper_dict):
    """``python -m optcycle validate BAD`` in a fresh interpreter: exit 2, one line, no traceback."""
    del paper_dict["object"]["m"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(paper_dict))
    proc = subprocess.run([sys.executable, "-m", "optcycle", "validate", str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert "missing key 'object.m'" in proc.stderr
    assert proc.stdout == ""


def test_command_line_target_outside_the_range_is_bad_input(capsys):
    from optcycle.cli import main

    code = main(["solve", "--theta", "95", "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2
    assert "command-line option" in err and "target.theta_deg = 95.0" in err and "less than 90" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_misspelt_key_is_reported_as_unknown_not_missing():
    from optcycle.problem import ProblemError, parse_problem

    text = "name: x\nobject:\n  mass: 0.3\n  r: 0.05\n  rc: 0.03\nplate: {dt1: 0.1, dx1: 0.03, dt2: 0.03, dx2: 0, dy2: 0.05}\ntarget: {theta_deg: 5}\n"
    with pytest.raises(ProblemError, match=r"\(line 3\): unknown key 'object.mass'; allowed here: m, r, rc, I, mu, g"):
        parse_problem(text, "p.yaml")


# --- issue 18: the tool's own wording for every range error; a misspelt key hides nothing ------------------------

def _range_cases() -> list[tuple[str, float]]:
    """Every bounded number of the problem file, with a value just outside its range (key path, value)."""
    from pydantic import BaseModel

    from optcycle.problem import Problem
    from optcycle.problem.schema import PLATE_MODELS

    cases: list[tuple[str, float]] = []

    def walk(model: type[BaseModel], prefix: str) -> None:
        for name, field in model.model_fields.items():
            ann = field.annotation
            sub = next((a for a in getattr(ann, "__args__", (ann,)) if isinstance(a, type) and issubclass(a, BaseModel)),
                       None)
            if sub is not None and name != "plate":
                walk(sub, f"{prefix}{name}.")
                continue
            meta = {k: getattr(m, k) for m in field.metadata for k in ("gt", "ge", "lt", "le")
                    if getattr(m, k, None) is not None}
            integer = "int" in str(ann).lower()
            step = 1 if integer else 0.5
            if "gt" in meta or "ge" in meta:
                low = meta.get("gt", meta.get("ge"))
                cases.append((prefix + name, low - step if "ge" in meta else low - (step if integer else 0.0)))
            elif "lt" in meta or "le" in meta:
                high = meta.get("lt", meta.get("le"))
                cases.append((prefix + name, high + step))

    walk(Problem, "")
    walk(PLATE_MODELS["quintic"], "plate.")
    return cases


RANGE_CASES = _range_cases()


def test_the_range_walk_finds_the_bounded_numbers():
    keys = {k for k, _ in RANGE_CASES}
    assert {"object.m", "object.mu", "limits.n_min", "target.theta_deg", "uncertainty.monte_carlo.runs",
            "plate.dt1", "design.margin"} <= keys and len(keys) > 40


@pytest.mark.parametrize("key, value", RANGE_CASES, ids=[k for k, _ in RANGE_CASES])
def test_every_range_error_is_in_the_tools_words(key, value, paper_dict):
    """key = value: must be <the whole allowed range> (what it is), at the key's line; never pydantic's
    'Input should be ...' (issue 18: a negative mass got pydantic's wording)."""
    *parents, last = key.split(".")
    node = paper_dict
    for k in parents:
        node = node.setdefault(k, {})
    node[last] = value
    text = yaml.safe_dump(paper_dict)
    with pytest.raises(ProblemError) as exc:
        parse_problem(text, "bad.yaml")
    msg = str(exc.value)
    assert msg.startswith(f"bad.yaml (line {_line_of_key(text, key)}): {key} = {value!r}: must be "), msg
    assert "Input should" not in msg and "\n" not in msg


def test_a_negative_mass_says_what_is_allowed_and_the_unit(paper_dict):
    _set("object.m", -0.3)(paper_dict)
    with pytest.raises(ProblemError, match=r"object\.m = -0\.3: must be greater than 0 \(mass, kg\)$"):
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")


def test_a_range_with_two_ends_names_both(paper_dict):
    _set("limits.n_min", 1.5)(paper_dict)
    with pytest.raises(ProblemError, match=r"limits\.n_min = 1\.5: must be greater than 0 and less than 1 "):
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")


def test_a_misspelt_required_key_lists_every_allowed_key_and_nothing_that_looks_hidden(paper_dict):
    """`rr:` for `r:` is two pydantic errors (unknown rr, missing r): one mistake. The list of allowed keys is
    followed by no '[and 1 more]' (read as a hidden seventh key); the closest key is suggested."""
    paper_dict["object"]["rr"] = paper_dict["object"].pop("r")
    with pytest.raises(ProblemError) as exc:
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")
    msg = str(exc.value)
    assert msg.endswith("unknown key 'object.rr' (did you mean 'r'?); allowed here: m, r, rc, I, mu, g"), msg


def test_other_errors_are_counted_as_errors_not_as_keys(paper_dict):
    paper_dict["object"]["rr"] = paper_dict["object"].pop("r")
    paper_dict["limits"]["sped"] = paper_dict["limits"].pop("speed")
    with pytest.raises(ProblemError, match=r"allowed here: m, r, rc, I, mu, g; the file has 1 more error$"):
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")


def test_a_radius_in_centimetres_stops_solve_at_once(paper_dict, tmp_path, capsys):
    """`r: 6` (6 cm written as m) used to pass with a warning and solve then ran 91 s to exit 3 (issue 18): now
    exit 2 before any NLP, one line naming the key, the value, the likely unit and how to confirm it."""
    import time

    paper_dict["object"].update(r=6.0)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(paper_dict))
    t0 = time.perf_counter()
    code = main(["solve", str(bad), "--nominal", "--no-plots", "--out", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "object.r = 6 m is outside the plausible range" in err and "if you meant 6 cm, write 0.06" in err
    assert "`confirm_unusual: [object.r]`" in err
    assert time.perf_counter() - t0 < 5.0 and not (tmp_path / "out").exists()


def test_confirm_unusual_lets_a_meant_size_through_and_names_only_checked_keys(paper_dict):
    paper_dict["object"].update(r=2.0, rc=0.5)                   # a 2 m disk, meant
    paper_dict["confirm_unusual"] = ["object.r"]
    assert parse_problem(yaml.safe_dump(paper_dict)).object.r == 2.0
    paper_dict["confirm_unusual"] = ["object.radius"]
    with pytest.raises(ProblemError, match=r"confirm_unusual names 'object\.radius', not a key whose size is "
                                           r"checked; allowed: object\.m, object\.r, "):
        parse_problem(yaml.safe_dump(paper_dict))
