"""The README's quick start: two commands, the second is what CI runs, the first works in a
fresh virtual environment."""

import os
import re
import subprocess
import sys
import venv

import pytest

from helpers import ROOT


def quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"^#+[^\n]*quick[ -]?start[^\n]*\n(.*?)```[a-z]*\n(.*?)```", text, re.I | re.M | re.S)
    assert m, "README.md has no Quick start code block"
    return [line.strip() for line in m.group(2).splitlines() if line.strip() and not line.strip().startswith("#")]


def test_quick_start_is_two_commands():
    cmds = quick_start()
    assert len(cmds) == 2
    assert "optcycle solve" in cmds[0] and "pip install" in cmds[0]
    assert "pytest" in cmds[1] and "[test]" in cmds[1]


def test_ci_runs_the_test_command_word_for_word():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert quick_start()[1] in [line.strip() for line in ci]


@pytest.mark.slow
def test_first_command_in_a_fresh_clone_leaves_it_clean(tmp_path):
    """Clone the repository, install into a new venv, run the main job: it passes and the clone stays clean
    (the committed results/paper/ is exactly what the quick start writes: no timings, no host names)."""
    src = tmp_path / "src"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(src)], check=True)
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = f"{bindir}{os.pathsep}{env['PATH']}"
    env["VIRTUAL_ENV"] = str(env_dir)
    proc = subprocess.run(["bash", "-c", quick_start()[0]], cwd=src, env=env, capture_output=True, text=True,
                          timeout=1500)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "verification PASSED" in proc.stdout
    assert (src / "results" / "paper" / "cycle.json").is_file()
    status = subprocess.run(["git", "status", "--porcelain"], cwd=src, capture_output=True, text=True, check=True)
    changed = [line[3:] for line in status.stdout.splitlines()]
    # cycle.json and every other file byte for byte; a figure of simulated traces may differ in the antialiasing
    # of its lines (plate.png's traces come out in one of two variants 0.06 % of its pixels apart from one process
    # to another, the cause not yet found), never in more than 0.5 % of its pixels
    assert all(c.endswith(".png") and c.startswith("results/paper/") for c in changed), \
        "the quick start left the clone dirty:\n" + status.stdout
    for c in changed:
        committed = subprocess.run(["git", "show", f"HEAD:{c}"], cwd=src, capture_output=True, check=True).stdout
        share = _pixels_apart(committed, (src / c).read_bytes())
        assert share <= 0.005, f"{c} differs from the committed figure in {100 * share:.2f} % of its pixels"
    # the installed package, not the source tree, ran
    where = subprocess.run([str(bindir / "python"), "-c", "import optcycle, sys; print(optcycle.__file__)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True)
    assert str(env_dir) in where.stdout, (where.stdout, where.stderr, sys.executable)


def _pixels_apart(png_a: bytes, png_b: bytes) -> float:
    """The share of pixels in which two PNG images differ (1 when their sizes differ)."""
    import io

    import numpy as np
    from PIL import Image

    a, b = (np.asarray(Image.open(io.BytesIO(x)).convert("RGB"), int) for x in (png_a, png_b))
    if a.shape != b.shape:
        return 1.0
    return float(np.mean(np.any(a != b, axis=-1)))
